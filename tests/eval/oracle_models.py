"""Learned models written by hand from an env's oracle PDDL (tests only): the oracle's operators and
derived predicates, its dynamic predicates as the "learned" basics with the oracle classifiers,
optionally with one precondition literal dropped, for checks of the model-check metrics."""

from __future__ import annotations

from dataclasses import replace

from envs2d import Env
from unipred_pddl.learning.effects import EffectHypothesis
from unipred_pddl.learning.learned_predicate import LearnedPredicate
from unipred_pddl.learning.model import LearnedModel
from unipred_pddl.logic import And, Domain, Formula, PredicateKind
from unipred_pddl.pddl_io import read_domain


def drop_precondition(domain: Domain, operator: str, predicate: str) -> Domain:
    """``domain`` with every literal of ``predicate`` removed from ``operator``'s precondition."""

    def keep(f: Formula) -> bool:
        from unipred_pddl.logic import predicates_in

        return predicate not in {p.name for p in predicates_in(f)}

    ops = []
    for op in domain.operators:
        if op.name == operator:
            pre = op.precondition
            parts = pre.parts if isinstance(pre, And) else (pre,)
            kept = tuple(p for p in parts if keep(p))
            assert len(kept) < len(parts), f"{operator} has no precondition on {predicate}"
            op = replace(op, precondition=And(kept))
        ops.append(op)
    return replace(domain, operators=tuple(ops))


def oracle_model(env: Env, domain: Domain | None = None) -> LearnedModel:
    """A ``LearnedModel`` equal to the oracle of ``env`` (or with ``domain`` in place of the oracle
    domain, e.g. ``drop_precondition(...)`` of it)."""
    oracle = env.oracle()
    dom = domain if domain is not None else read_domain(oracle.domain_path)
    given_names = {p.name for p in env.given_predicates}
    given = tuple(dom.predicate(n) for n in given_names)
    basics = [LearnedPredicate(p, EffectHypothesis(tuple(t for v in p.parameters for t in v.types[:1]), ()),
                               oracle.classifiers[p.name], 0.0)
              for p in dom.predicates if p.kind is not PredicateKind.DERIVED and p.name not in given_names]
    return LearnedModel(env.name, tuple(env.types), tuple(env.controllers), given, basics, (), True, dom, {},
                        dict(env.classifiers()))
