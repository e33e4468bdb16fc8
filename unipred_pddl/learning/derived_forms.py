"""Derived forms of a basic predicate: the candidates Algorithm 1 adds once the basic one is selected.

For a basic ``P(x0, ..., xn-1)`` the forms are (paper, "Derived-aware Predicate Selection"):

- ``not-P(x...)``               := ¬P(x...)
- ``every-<type of xi>-P(x≠i)``      := ∀xi. P(x...)
- ``not-any-<type of xi>-P(x≠i)``    := ∀xi. ¬P(x...)
- ``some-<type of xi>-P(x≠i)``       := ∃xi. P(x...)
- ``not-every-<type of xi>-P(x≠i)``  := ∃xi. ¬P(x...)

one quantifier over one argument at a time (the Table Clean "no toy on the table" concept is
``not-any-toy-on(?tab)``; names: ``learning.naming``). Quantifiers range over every object of the argument's type, as
PDDL does, so the atoms computed here agree with the planners' closure of the exported axioms.

A form may also *define a given predicate* (``DerivedForm.defining``): the same body under the given
predicate's name and parameters, e.g. a given 0-ary ``all-lit`` := ∀l. lit(l) when the given
classifier and the form agree on the demonstrations (selection decides, ``SelectionConfig.define_given``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from unipred_pddl.logic import (
    Atom,
    Axiom,
    Exists,
    Forall,
    Formula,
    GroundAtom,
    Not,
    Predicate,
    PredicateKind,
    Universe,
    Variable,
    derived_closure,
)

from .naming import derived_name

FORMS = ("not", "forall", "forall-not", "exists", "exists-not")


@dataclass(frozen=True, slots=True)
class DerivedForm:
    """A derived candidate: its predicate (kind ``DERIVED``), defining axiom and where it came from."""

    predicate: Predicate
    axiom: Axiom
    base: Predicate
    form: str  # one of FORMS
    argument: int | None = None  # the quantified argument (None for "not")
    defines: str | None = None  # the given predicate this form defines (its predicate has that name)

    @property
    def name(self) -> str:
        return self.predicate.name

    def atoms(self, base_atoms: Iterable[GroundAtom], universe: Universe) -> frozenset[GroundAtom]:
        """The form's true atoms in a state whose atoms of ``base`` are ``base_atoms``."""
        mine = [a for a in base_atoms if a.predicate.name == self.base.name]
        closed = derived_closure(mine, [self.axiom], universe)
        return frozenset(a for a in closed if a.predicate.name == self.predicate.name)

    def as_basic(self) -> DerivedForm:
        """The same definition under a ``BASIC``-kind predicate: the ablation treats a derived
        candidate like a basic one (grounded from its definition, changed only by effects)."""
        pred = self.predicate.with_kind(PredicateKind.BASIC)
        return DerivedForm(pred, Axiom(Atom(pred, self.axiom.head.terms), self.axiom.body), self.base,
                           self.form, self.argument, self.defines)

    def defining(self, given: Predicate) -> DerivedForm:
        """This form's definition as that of the given predicate ``given``: the head is ``given``
        (kind ``DERIVED``) over its own parameters, matched by position to the form's (the types
        must be the same), so the given goal atoms become derived atoms the planners close over."""
        head = self.predicate.parameters
        if tuple(v.types for v in given.parameters) != tuple(v.types for v in head):
            raise ValueError(f"{self.name} cannot define {given.name}: parameter types "
                             f"{[v.types for v in head]} differ from {[v.types for v in given.parameters]}")
        pred = given.with_kind(PredicateKind.DERIVED)
        params = list(given.parameters)
        if self.argument is None:
            body: Formula = Not(Atom(self.base, tuple(params)))
        else:
            taken = {v.name for v in params}
            bound = self.base.parameters[self.argument]
            name, k = bound.name, 0
            while name in taken:  # named apart from the given predicate's parameters
                k += 1
                name = f"?q{k}"
            var = Variable(name, bound.types)
            terms = tuple([*params[:self.argument], var, *params[self.argument:]])
            quant, _, neg = self.form.partition("-")
            inner: Formula = Not(Atom(self.base, terms)) if neg else Atom(self.base, terms)
            body = Forall((var,), inner) if quant == "forall" else Exists((var,), inner)
        return DerivedForm(pred, Axiom(Atom(pred, given.parameters), body), self.base, self.form, self.argument,
                           given.name)

    def to_json(self) -> dict:
        out = {"name": self.name, "base": self.base.name, "form": self.form, "argument": self.argument}
        if self.defines is not None:
            out["defines"] = self.defines
        return out


def form_name(base: Predicate, form: str, argument: int | None) -> str:
    return derived_name(base.name, form, argument, tuple("-or-".join(v.types) for v in base.parameters))


def derived_form(base: Predicate, form: str, argument: int | None = None) -> DerivedForm:
    """One derived form of ``base`` (``argument`` is required for the quantified forms)."""
    if form not in FORMS:
        raise ValueError(f"unknown derived form {form!r}; expected one of {', '.join(FORMS)}")
    params = base.parameters
    body_atom = Atom(base, params)
    if form == "not":
        pred = Predicate(form_name(base, form, None), params, PredicateKind.DERIVED)
        return DerivedForm(pred, Axiom(Atom(pred, params), Not(body_atom)), base, form, None)
    if argument is None or not 0 <= argument < base.arity:
        raise ValueError(f"{base.name}: form {form} needs an argument position in 0..{base.arity - 1}")
    quant, _, neg = form.partition("-")
    bound = params[argument]
    head_vars = tuple(v for i, v in enumerate(params) if i != argument)
    inner: Formula = Not(body_atom) if neg else body_atom
    body: Formula = Forall((bound,), inner) if quant == "forall" else Exists((bound,), inner)
    pred = Predicate(form_name(base, form, argument), head_vars, PredicateKind.DERIVED)
    return DerivedForm(pred, Axiom(Atom(pred, head_vars), body), base, form, argument)


def derived_forms(base: Predicate) -> tuple[DerivedForm, ...]:
    """Every derived form of ``base``: its negation, then ∀/∃ (without and with inner ¬) per argument."""
    out = [derived_form(base, "not")]
    for i in range(base.arity):
        for form in ("forall", "forall-not", "exists", "exists-not"):
            out.append(derived_form(base, form, i))
    return tuple(out)


def form_from_json(d: dict, bases: Sequence[Predicate]) -> DerivedForm:
    by_name = {p.name: p for p in bases}
    if d["base"] not in by_name:
        raise ValueError(f"derived form {d['name']}: unknown base predicate {d['base']!r}")
    form = derived_form(by_name[d["base"]], d["form"], d.get("argument"))
    defines = d.get("defines")
    if defines is None:
        return form
    if defines not in by_name:
        raise ValueError(f"derived form {d['name']}: unknown given predicate {defines!r} it defines")
    return form.defining(by_name[defines])
