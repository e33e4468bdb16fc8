"""Derived predicates: axioms, stratification and a reference (lifted) derived closure.

The closure is *recomputed from the basic atoms* in every state: derived atoms of an input
state are discarded first, so a derived atom that stops holding disappears (the released
UniPred code only ever adds derived atoms, which leaves stale ones behind).

Stratification follows the standard rule for stratified Datalog with negation: a derived
predicate lives in a stratum at least as high as every derived predicate it uses positively
and strictly higher than every one it uses negatively (under ``not``, in an ``imply``
antecedent, or inside a ``forall`` body after NNF — quantifiers keep polarity).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import cast

from ..errors import InputError
from .formulas import Exists, Formula, Universe, atoms_with_polarity, evaluate, free_variables
from .predicates import Atom, GroundAtom, Predicate
from .terms import Variable

Source = tuple[str, int, int]
"""Where an axiom was written: file, 1-based line and column."""


class UnstratifiableAxiomsError(InputError, ValueError):
    """Axioms whose derived predicates depend negatively on themselves through a cycle (bad input
    when the axioms come from a user's domain file).

    ``cycle`` names the predicates around the cycle (first = last); ``axiom`` is an axiom on it
    whose body uses the next predicate negatively, and ``source`` where that axiom was written,
    when the caller of ``stratify`` knew (the PDDL reader passes its positions). ``reason`` is the
    message without the location."""

    def __init__(self, cycle: list[str], axiom: Axiom | None = None, source: Source | None = None) -> None:
        self.cycle, self.axiom, self.source = cycle, axiom, source
        self.reason = ("the axioms are not stratifiable: " + " -> ".join(cycle)
                       + " (a derived predicate depends on its own negation"
                       + (f"; this axiom of '{cycle[0]}' uses '{cycle[1]}' negatively" if axiom and len(cycle) > 1
                          else "") + ")")
        where = f"{source[0]}:{source[1]}:{source[2]}: error: " if source else ""
        super().__init__(where + self.reason)

    def __reduce__(self) -> tuple[type, tuple[list[str], Axiom | None, Source | None]]:
        return (type(self), (self.cycle, self.axiom, self.source))


@dataclass(frozen=True, slots=True)
class Axiom:
    """``head`` holds whenever ``body`` holds; body variables not in the head are existential."""

    head: Atom
    body: Formula

    def __post_init__(self) -> None:
        if isinstance(self.head, GroundAtom) and not self.head.objects:
            object.__setattr__(self, "head", Atom(self.head.predicate, ()))
        if not all(isinstance(t, Variable) for t in self.head.terms):
            raise ValueError(f"axiom head {self.head} must have only variables as arguments")
        if len(set(self.head.terms)) != len(self.head.terms):
            raise ValueError(f"axiom head {self.head} repeats a variable")

    @property
    def predicate(self) -> Predicate:
        return self.head.predicate

    @property
    def head_variables(self) -> tuple[Variable, ...]:
        # __post_init__ rejects a head with a non-variable term
        return cast("tuple[Variable, ...]", self.head.terms)

    @property
    def free_body_variables(self) -> tuple[Variable, ...]:
        """Body variables that the head does not bind, in a stable order."""
        head = set(self.head.terms)
        return tuple(sorted((v for v in free_variables(self.body) if v not in head), key=lambda v: v.name))


def stratify(axioms: Iterable[Axiom], sources: Mapping[Axiom, Source] | None = None) -> list[list[Predicate]]:
    """Derived predicates grouped into strata, lowest first. Raises ``UnstratifiableAxiomsError``
    on a negative cycle, naming the cycle and an axiom on it; ``sources`` (a side table, so that
    axioms keep their plain equality) says where each axiom was written, for the message."""
    axioms = list(axioms)
    derived = {ax.predicate for ax in axioms}
    # edges[p] = {(q, strict)}: p's stratum >= q's (+1 if strict)
    edges: dict[Predicate, set[tuple[Predicate, bool]]] = {p: set() for p in derived}
    for ax in axioms:
        for atom, positive in atoms_with_polarity(ax.body):
            if atom.predicate in derived:
                edges[ax.predicate].add((atom.predicate, not positive))
    level = {p: 0 for p in derived}
    n = len(derived)
    # Bellman-Ford style longest path; a level above n means a cycle through a strict edge.
    for _ in range(n + 1):
        changed = False
        for p, deps in edges.items():
            for q, strict in deps:
                need = level[q] + (1 if strict else 0)
                if need > level[p]:
                    level[p] = need
                    changed = True
        if not changed:
            break
    else:
        raise _unstratifiable(axioms, edges, sources or {})
    if any(v > n for v in level.values()):
        raise _unstratifiable(axioms, edges, sources or {})
    strata: dict[int, list[Predicate]] = {}
    for p in sorted(derived, key=lambda p: p.name):
        strata.setdefault(level[p], []).append(p)
    return [strata[k] for k in sorted(strata)]


def _unstratifiable(axioms: list[Axiom], edges: dict[Predicate, set[tuple[Predicate, bool]]],
                    sources: Mapping[Axiom, Source]) -> UnstratifiableAxiomsError:
    """The error for a negative cycle: its predicates and the first axiom (with a known source, if
    any has one) whose head starts the cycle and whose body uses the next predicate negatively."""
    cycle = _negative_cycle(edges)
    on_cycle = [ax for ax in axioms if len(cycle) > 1 and ax.predicate.name == cycle[0]
                and any(not positive and atom.predicate.name == cycle[1]
                        for atom, positive in atoms_with_polarity(ax.body))]
    located = [ax for ax in on_cycle if ax in sources]
    if not (located or on_cycle):
        return UnstratifiableAxiomsError(cycle)
    axiom = (located or on_cycle)[0]
    return UnstratifiableAxiomsError(cycle, axiom, sources.get(axiom))


def _negative_cycle(edges: dict[Predicate, set[tuple[Predicate, bool]]]) -> list[str]:
    """A dependency cycle that contains a negative edge, as predicate names."""
    for start, deps in edges.items():
        for q, strict in deps:
            if not strict:
                continue
            # find a path q ->* start
            stack: list[tuple[Predicate, list[Predicate]]] = [(q, [q])]
            seen: set[Predicate] = set()
            while stack:
                node, path = stack.pop()
                if node == start:
                    return [start.name, *(p.name for p in path)]
                if node in seen:
                    continue
                seen.add(node)
                for nxt, _ in edges.get(node, ()):
                    stack.append((nxt, [*path, nxt]))
    return ["?"]


def derived_closure(
    basic_atoms: Iterable[GroundAtom],
    axioms: Iterable[Axiom],
    universe: Universe,
) -> frozenset[GroundAtom]:
    """Basic atoms plus every derived atom they imply (reference implementation, lifted).

    Derived atoms already present in ``basic_atoms`` are dropped first. The planners use the
    compiled, grounded equivalent; this one is simple enough to serve as a test oracle and
    for small abstract states in learning.
    """
    axioms = list(axioms)
    derived_preds = {ax.predicate for ax in axioms}
    state = {a for a in basic_atoms if a.predicate not in derived_preds}
    by_pred: dict[Predicate, list[Axiom]] = {}
    for ax in axioms:
        by_pred.setdefault(ax.predicate, []).append(ax)
    for stratum in stratify(axioms):
        changed = True
        while changed:
            changed = False
            for pred in stratum:
                for ax in by_pred[pred]:
                    for binding in universe.bindings(ax.head_variables):
                        head = ax.head.ground(binding)
                        if head in state:
                            continue
                        body_vars = ax.free_body_variables
                        body: Formula = Exists(body_vars, ax.body) if body_vars else ax.body
                        if evaluate(body, state, universe, binding):
                            state.add(head)
                            changed = True
    return frozenset(state)
