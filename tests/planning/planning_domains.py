"""Small domains built in code for the planning tests (no PDDL reader involved)."""

from __future__ import annotations

from unipred_pddl.logic import (
    TRUE,
    And,
    Axiom,
    Domain,
    EffectClause,
    Exists,
    Forall,
    FunctionTerm,
    Not,
    Object,
    Operator,
    Predicate,
    PredicateKind,
    Problem,
    Task,
    Type,
    Variable,
)

TOY, TABLE = Type("toy"), Type("table")
T = Variable("?t", ("toy",))
X = Variable("?x", ("table",))
on = Predicate("on", (T, X), PredicateKind.BASIC)
held = Predicate("held", (T,), PredicateKind.BASIC)
hand_empty = Predicate("hand-empty", (), PredicateKind.BASIC)
wiped = Predicate("wiped", (X,), PredicateKind.BASIC)
clear = Predicate("table-clear", (X,), PredicateKind.DERIVED)
clean_ax = Axiom(clear(X), Forall((T,), Not(on(T, X))))

pick = Operator("pick", (T, X), And((on(T, X), hand_empty())),
                (EffectClause(add=(held(T),), delete=(on(T, X), hand_empty())),))
place = Operator("place", (T, X), held(T),
                 (EffectClause(add=(on(T, X), hand_empty()), delete=(held(T),)),))
wipe = Operator("wipe", (X,), And((clear(X), hand_empty(), Not(wiped(X)))),
                (EffectClause(add=(wiped(X),)),))

TABLE_CLEAN = Domain("table-clean", (":typing", ":derived-predicates"), (TOY, TABLE), (),
                     (on, held, hand_empty, wiped, clear), (), (pick, place, wipe), (clean_ax,))


def table_clean_task(n_toys: int = 2, goal: object = None) -> Task:
    toys = tuple(Object(f"toy{i}", ("toy",)) for i in range(n_toys))
    tab, shelf = Object("tab", ("table",)), Object("shelf", ("table",))
    init = frozenset({on(t, tab) for t in toys} | {hand_empty()})
    problem = Problem("clean", "table-clean", (*toys, tab, shelf), init,
                      goal if goal is not None else wiped(tab))
    return Task(TABLE_CLEAN, problem)


# ---- a line of cells with a recursive derived "reachable" and a static adjacency ---------------

CELL = Type("cell")
A, B, C = Variable("?a", ("cell",)), Variable("?b", ("cell",)), Variable("?c", ("cell",))
adj = Predicate("adj", (A, B), PredicateKind.STATIC)
open_ = Predicate("open", (A,), PredicateKind.BASIC)
reach = Predicate("reach", (A, B), PredicateKind.DERIVED)
at = Predicate("at", (A,), PredicateKind.BASIC)
lit = Predicate("lit", (A,), PredicateKind.BASIC)
reach_axioms = (
    Axiom(reach(A, B), And((adj(A, B), open_(B)))),
    Axiom(reach(A, B), Exists((C,), And((reach(A, C), adj(C, B), open_(B))))),
)
toggle = Operator("toggle", (A,), TRUE,
                  (EffectClause(add=(open_(A),), condition=Not(open_(A))),
                   EffectClause(delete=(open_(A),), condition=open_(A))),
                  cost=FunctionTerm("toggle-cost", (A,)))
jump = Operator("jump", (A, B), And((at(A), reach(A, B))),
                (EffectClause(add=(at(B),), delete=(at(A),)),), cost=5)
light_all = Operator("light-all", (A,), at(A),
                     (EffectClause(add=(lit(B),), variables=(B,), condition=reach(A, B)),), cost=1)

CELLS = Domain("cells", (":adl", ":derived-predicates", ":action-costs"), (CELL,), (),
               (adj, open_, reach, at, lit), (), (toggle, jump, light_all), reach_axioms)


def cells_task(n: int = 4, open_cells: tuple[int, ...] = (), goal: object = None) -> Task:
    cells = tuple(Object(f"c{i}", ("cell",)) for i in range(n))
    init = {adj(cells[i], cells[i + 1]) for i in range(n - 1)} | {adj(cells[i + 1], cells[i]) for i in range(n - 1)}
    init |= {open_(cells[i]) for i in open_cells} | {at(cells[0])}
    numeric = tuple((FunctionTerm("toggle-cost", (c,)), float(i + 1)) for i, c in enumerate(cells))
    problem = Problem("line", "cells", cells, frozenset(init),
                      goal if goal is not None else at(cells[-1]), numeric,
                      ("minimize", FunctionTerm("total-cost")))
    return Task(CELLS, problem)
