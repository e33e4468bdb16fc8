"""The learned planning domain from a set of predicates: operators by the intersection rule,
derived axioms, and the ``Domain`` object the planners and the PDDL writer read.

``assemble`` is what selection scores and what the model is built from: the given predicates, the
selected basic predicates (their effects from their hypotheses) and the selected derived forms
(axioms when selection is derived-aware; plain predicates changed only by operator effects in the
prior-work ablation), and the definitions of given predicates selection found (``definitions``:
a given predicate defined by a derived form becomes a ``:derived`` predicate, which no operator
changes). ``build_domain`` orders predicates and axioms by name so the same selection
always prints the same PDDL.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from unipred_pddl.data import ControllerSpec
from unipred_pddl.logic import Axiom, Domain, Operator, Predicate, PredicateKind, Type

from .derived_forms import DerivedForm
from .learned_predicate import LearnedPredicate
from .operators import AbstractDemos, learn_operators

REQUIREMENTS = (":strips", ":typing")


@dataclass
class SymbolicModel:
    """What a selected set turns into: the planning domain and how to ground its states."""

    domain: Domain
    state_predicates: tuple[str, ...]  # grounded from classifiers or definitions (not closure)
    basic: tuple[str, ...]
    derived: tuple[DerivedForm, ...]  # axioms (derived-aware) or definitions grounded as basic; then the
    # definitions of given predicates (``DerivedForm.defines``)
    derived_aware: bool


def assemble(
    name: str,
    types: Sequence[Type],
    controllers: Sequence[ControllerSpec],
    demos: AbstractDemos,
    given: Sequence[Predicate],
    basics: Sequence[LearnedPredicate],
    derived: Sequence[DerivedForm],
    derived_aware: bool = True,
    precondition_support: float = 1.0,
    definitions: Sequence[DerivedForm] = (),
    probe_evidence: int = 0,
    probe_share: float = 0.5,
) -> SymbolicModel:
    """Operators and domain of the given predicates, ``basics`` and ``derived`` (all grounded in ``demos``).

    ``definitions`` (derived-aware only) define given predicates by forms of ``basics``: such a
    predicate keeps its classifier's atoms for the preconditions read off the data, gets an axiom,
    and no effects (PDDL forbids derived predicates in effects). ``probe_evidence``, ``probe_share``:
    see ``learn_operators`` (0: the probes of the dataset, if any, are not read)."""
    forms = tuple(d if derived_aware else d.as_basic() for d in derived)
    for f in forms:
        demos.add_derived(f)
    if definitions and not derived_aware:
        raise ValueError("definitions of given predicates are axioms: they need derived_aware=True")
    defined = {f.name: f for f in definitions}
    state_preds = tuple([p.name for p in given] + [b.name for b in basics] + [f.name for f in forms])
    hyps = {b.name: b.hypothesis for b in basics}
    data = [p.name for p in given if p.kind is not PredicateKind.STATIC and p.name not in defined]
    if not derived_aware:
        data += [f.name for f in forms]
    # derived-aware: the absence of a learned predicate may be a precondition too (its negation is a
    # derived form that needs no selection); the ablation keeps prior work's positive preconditions
    negated = [b.name for b in basics] if derived_aware else []
    ops = learn_operators(controllers, demos, state_preds, hyps, data, precondition_support, negated, probe_evidence,
                          probe_share)
    axioms: list[Axiom] = [f.axiom for f in (*forms, *definitions)] if derived_aware else []
    preds = [*(defined[p.name].predicate if p.name in defined else p for p in given),
             *(b.predicate for b in basics), *(f.predicate for f in forms)]
    domain = build_domain(name, types, preds, ops, axioms)
    return SymbolicModel(domain, state_preds, tuple(b.name for b in basics), (*forms, *definitions), derived_aware)


def build_domain(name: str, types: Sequence[Type], predicates: Sequence[Predicate],
                 operators: Sequence[Operator], axioms: Sequence[Axiom]) -> Domain:
    preds = tuple(sorted({p.name: p for p in predicates}.values(), key=lambda p: p.name))
    return Domain(name, REQUIREMENTS, types=tuple(types), predicates=preds, operators=tuple(operators),
                  axioms=tuple(sorted(axioms, key=lambda a: a.predicate.name)))


def learned_domain_name(env_name: str) -> str:
    """The PDDL name of the domain learned in environment ``env_name``."""
    return (env_name.replace("_", "-") + "-learned").lower()
