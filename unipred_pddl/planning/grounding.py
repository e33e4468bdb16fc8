"""Grounding a task into a :class:`GroundTask`: integer-indexed atoms, bitset conditions, compiled axioms.

Pipeline:

1. predicates are *fluent* (in some effect), *derived* (defined by axioms) or *static*;
2. relaxed reachability (:mod:`.reachability`) finds the reachable atoms and operator instances
   by a lifted fixpoint — never by enumerating all parameter tuples;
3. every reachable operator instance, axiom instance and the goal is instantiated: quantifiers are
   expanded over the typed objects, static atoms, equalities and type tests are replaced by their
   truth value, unreachable atoms by false (they hold in no reachable state);
4. the resulting ground formulas (NNF) are compiled to ``pos``/``neg`` bit masks; every
   sub-formula that is not a conjunction of literals (a disjunction, an expanded ``exists``...)
   becomes an *auxiliary derived atom* with one zero-cost rule per disjunct (Lloyd-Topor), so
   search, heuristics and validation only ever see conjunctive masks and ground rules.

Nothing is ever multiplied out into a disjunctive normal form, neither in the lifted rules of
step 2 (nested disjunctions become auxiliary relations) nor in the ground formulas of step 4, so
grounding stays polynomial in the size of the conditions. Every step reads the clock of the
:class:`~.deadline.Deadline` it is given at a cheap stride and raises ``DeadlineExceeded``
(naming the step) once it passed.

States are Python ints: bit ``i`` is atom ``i`` of :attr:`GroundTask.atom_names`. A state always
holds its derived closure (see :mod:`.closure`).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property

from ..errors import InputError
from ..logic import (
    And,
    Atom,
    Equals,
    Exists,
    Forall,
    Formula,
    FunctionTerm,
    GroundAtom,
    Imply,
    IsOfType,
    Not,
    Object,
    Operator,
    Or,
    Task,
    Variable,
)
from .bitset import bits
from .closure import DerivedClosure, Stratum
from .deadline import CHECK_STRIDE, Deadline
from .reachability import Fixpoint, Rule, RuleBuilder

# Ground formulas (NNF): ("T",) true, ("F",) false, ("L", atom, positive), ("A", parts), ("O", parts)
GFormula = tuple
G_TRUE: GFormula = ("T",)
G_FALSE: GFormula = ("F",)


class GroundingError(InputError, ValueError):
    """The task cannot be grounded (e.g. an action cost refers to an undefined numeric value)."""


@dataclass(frozen=True, slots=True)
class CondEffect:
    pos: int
    neg: int
    add: int
    delete: int


@dataclass(frozen=True, slots=True)
class GroundOperator:
    name: str
    objects: tuple[str, ...]
    pre_pos: int
    pre_neg: int
    add: int
    delete: int
    cond_effects: tuple[CondEffect, ...]
    cost: float

    @property
    def label(self) -> str:
        return "(" + " ".join((self.name, *self.objects)) + ")"

    def applicable(self, s: int) -> bool:
        return s & self.pre_pos == self.pre_pos and not s & self.pre_neg

    def apply_basic(self, s: int) -> int:
        """Successor's basic atoms (derived bits not yet recomputed): deletes first, then adds."""
        if not self.cond_effects:
            return (s & ~self.delete) | self.add
        add, delete = self.add, self.delete
        for ce in self.cond_effects:
            if s & ce.pos == ce.pos and not s & ce.neg:
                add |= ce.add
                delete |= ce.delete
        return (s & ~delete) | add


@dataclass
class GroundStats:
    reachable_atoms: int = 0
    operators: int = 0
    axiom_rules: int = 0
    aux_atoms: int = 0
    seconds: float = 0.0


@dataclass
class GroundTask:
    """The compiled task shared by search, heuristics and validation."""

    task: Task
    atom_names: list[str]
    atom_index: dict[tuple[str, ...], int]  # (predicate, object names...) -> index; no aux atoms
    basic_mask: int
    derived_mask: int
    operators: tuple[GroundOperator, ...]
    closure: DerivedClosure
    init: int
    goal_pos: int
    goal_neg: int
    goal_satisfiable: bool
    uses_costs: bool
    static_atoms: frozenset[tuple[str, ...]]
    stats: GroundStats = field(default_factory=GroundStats)

    @cached_property
    def operator_index(self) -> dict[tuple[str, tuple[str, ...]], int]:
        return {(op.name, op.objects): i for i, op in enumerate(self.operators)}

    @property
    def n_atoms(self) -> int:
        return len(self.atom_names)

    def close(self, s: int) -> int:
        return self.closure.close(s)

    def successor(self, s: int, op: GroundOperator) -> int:
        """The closed successor of closed state ``s`` (strata whose inputs did not change are reused)."""
        return self.closure.close_from(s, op.apply_basic(s))

    def is_goal(self, s: int) -> bool:
        return self.goal_satisfiable and s & self.goal_pos == self.goal_pos and not s & self.goal_neg

    def true_atoms(self, s: int) -> list[str]:
        """Names of the true non-auxiliary atoms of a state (for messages and tests)."""
        return [self.atom_names[i] for i in bits(s) if not self.atom_names[i].startswith("<")]

    def state_from_atoms(self, atoms: Iterable[GroundAtom]) -> int:
        """A closed state from basic ground atoms (unreachable ones are ignored)."""
        s = 0
        for a in atoms:
            i = self.atom_index.get(a.key)
            if i is not None:
                s |= 1 << i
        return self.close(s)

    @cached_property
    def _successor_groups(self) -> tuple[list[tuple[int, list[GroundOperator]]], list[GroundOperator]]:
        usage: dict[int, int] = {}
        for op in self.operators:
            for a in bits(op.pre_pos):
                usage[a] = usage.get(a, 0) + 1
        groups: dict[int, list[GroundOperator]] = {}
        free: list[GroundOperator] = []
        for op in self.operators:
            atoms = bits(op.pre_pos)
            if not atoms:
                free.append(op)
                continue
            key = min(atoms, key=lambda a: (usage[a], a))
            groups.setdefault(key, []).append(op)
        return sorted(groups.items()), free

    def applicable(self, s: int) -> list[GroundOperator]:
        """Applicable operators in a deterministic order (grouped by a rare precondition atom)."""
        groups, free = self._successor_groups
        out = [op for op in free if not s & op.pre_neg]
        for a, ops in groups:
            if (s >> a) & 1:
                for op in ops:
                    if s & op.pre_pos == op.pre_pos and not s & op.pre_neg:
                        out.append(op)
        return out


# --------------------------------------------------------------------------- grounding


def ground(task: Task, deadline: Deadline | None = None) -> GroundTask:
    """Compile ``task``; raises ``UnstratifiableAxiomsError`` for axioms with a negative cycle and
    ``DeadlineExceeded`` once ``deadline`` passed."""
    return _Grounder(task, deadline).run()


class _Grounder:
    def __init__(self, task: Task, deadline: Deadline | None = None) -> None:
        self.task = task
        self.deadline = deadline if deadline is not None else Deadline.unlimited()
        self.steps = 0  # instantiation steps, for the deadline stride
        self.domain = task.domain
        self.universe = task.universe
        self.hierarchy = task.domain.hierarchy
        self.objects = {o.name: o for o in task.objects}
        self.derived = frozenset(ax.predicate.name for ax in self.domain.axioms)
        fluent: set[str] = set()
        for op in self.domain.operators:
            for e in op.effects:
                fluent.update(a.predicate.name for a in (*e.add, *e.delete))
        self.fluent = frozenset(fluent - self.derived)
        self.static = frozenset(p.name for p in self.domain.predicates) - self.fluent - self.derived
        self.static_facts: set[tuple[str, ...]] = set()
        self.atom_index: dict[tuple[str, ...], int] = {}
        self.atom_names: list[str] = []

    # ---------------------------------------------------------------- driver
    def run(self) -> GroundTask:
        t0 = time.perf_counter()
        strata_preds = self.domain.strata  # raises UnstratifiableAxiomsError first
        self.stratum_of = {p.name: i for i, st in enumerate(strata_preds) for p in st}
        self.n_strata = len(strata_preds) + 1  # the last one holds aux atoms of operators and goal
        fp = self._reachability()
        # atoms: basic first (sorted), then derived (sorted), then auxiliary ones
        basic = sorted((rel, *t) for rel, ts in fp.facts.items()
                       if isinstance(rel, str) and rel in self.fluent for t in ts)
        derived = sorted((rel, *t) for rel, ts in fp.facts.items()
                         if isinstance(rel, str) and rel in self.derived for t in ts)
        for key in basic + derived:
            self.atom_index[key] = len(self.atom_names)
            self.atom_names.append("(" + " ".join(key) + ")")
        basic_mask = (1 << len(basic)) - 1
        self.strata = [Stratum() for _ in range(self.n_strata)]
        for key in derived:
            self.strata[self.stratum_of[key[0]]].atoms.add(self.atom_index[key])
        self.aux_cache: dict[tuple[int, GFormula], int] = {}
        n_rules = self._ground_axioms(fp)
        operators = self._ground_operators(fp)
        goal = self.instantiate(self.task.goal, {})
        goal_masks = self.compile(goal, self.n_strata - 1)
        for st in self.strata:
            self.deadline.check("grounding (axiom compilation)")
            st.finalize()
        self.deadline.check("grounding (axiom compilation)")
        derived_mask = ((1 << len(self.atom_names)) - 1) & ~basic_mask
        closure = DerivedClosure(self.strata, basic_mask)
        init = 0
        for a in self.task.init:
            i = self.atom_index.get(a.key)
            if i is not None and a.predicate.name in self.fluent:
                init |= 1 << i
        init = closure.close(init)
        stats = GroundStats(
            reachable_atoms=len(basic) + len(derived), operators=len(operators),
            axiom_rules=sum(len(st.rules) for st in self.strata) - n_rules * 0,
            aux_atoms=len(self.atom_names) - len(basic) - len(derived),
            seconds=time.perf_counter() - t0,
        )
        return GroundTask(
            task=self.task, atom_names=self.atom_names, atom_index=self.atom_index,
            basic_mask=basic_mask, derived_mask=derived_mask, operators=tuple(operators),
            closure=closure, init=init,
            goal_pos=goal_masks[0] if goal_masks else 0, goal_neg=goal_masks[1] if goal_masks else 0,
            goal_satisfiable=goal_masks is not None, uses_costs=self.domain.uses_action_costs,
            static_atoms=frozenset(self.static_facts), stats=stats,
        )

    # ---------------------------------------------------------------- reachability
    def _reachability(self) -> Fixpoint:
        rb = RuleBuilder(self.universe, self.static)
        rules: list[Rule] = []
        projections: dict[object, list[tuple[object, tuple[int | str, ...]]]] = {}
        for i, op in enumerate(self.domain.operators):
            rules += rb.rules(("op", i), op.parameters, op.parameters, op.precondition)
            for e in op.effects:
                for a in e.add:
                    if a.predicate.name in self.derived:
                        continue
                    sp = _specs(_terms(a), op.parameters) if e.is_unconditional else None
                    if sp is not None:  # a plain add effect: a projection of the operator fact
                        projections.setdefault(("op", i), []).append((a.predicate.name, sp))
                        continue
                    rules += rb.rules(a.predicate.name, _terms(a), (*op.parameters, *e.variables), e.condition,
                                      extra_atoms=[(("op", i), op.parameters)])
        for k, ax in enumerate(self.domain.axioms):
            rules += rb.rules(ax.predicate.name, ax.head_variables,
                              (*ax.head_variables, *ax.free_body_variables), ax.body,
                              record=True, tag=("ax", k))
        initial = []
        for fact in self.task.init:
            name = fact.predicate.name
            if name in self.derived:
                continue
            tup = tuple(o.name for o in fact.objects)
            if name in self.static:
                self.static_facts.add((name, *tup))
            initial.append((name, tup))
        fp = Fixpoint(rules, projections, self.deadline)
        fp.run(sorted(initial))
        return fp

    def _tick(self, phase: str) -> None:
        self.steps += 1
        if not self.steps & (CHECK_STRIDE - 1):
            self.deadline.check(phase)

    # ---------------------------------------------------------------- instantiation
    def instantiate(self, f: Formula, env: dict[Variable, Object], negate: bool = False) -> GFormula:
        """Ground NNF of ``f`` under ``env``, simplified with static facts and reachability."""
        if isinstance(f, (Atom, GroundAtom)):
            terms = f.terms if isinstance(f, Atom) else f.objects
            key = (f.predicate.name, *(env[t].name if isinstance(t, Variable) else t.name for t in terms))
            name = f.predicate.name
            if name in self.static:
                truth = key in self.static_facts
                return G_TRUE if truth != negate else G_FALSE
            i = self.atom_index.get(key)
            if i is None:  # unreachable: false in every reachable state
                return G_TRUE if negate else G_FALSE
            return ("L", i, not negate)
        if isinstance(f, Equals):
            lv = env[f.left] if isinstance(f.left, Variable) else f.left
            rv = env[f.right] if isinstance(f.right, Variable) else f.right
            return G_TRUE if (lv.name == rv.name) != negate else G_FALSE
        if isinstance(f, IsOfType):
            o = env[f.term] if isinstance(f.term, Variable) else f.term
            o = self.objects.get(o.name, o)
            truth = self.hierarchy.object_has_type(o, (f.type_name,))
            return G_TRUE if truth != negate else G_FALSE
        if isinstance(f, Not):
            return self.instantiate(f.body, env, not negate)
        if isinstance(f, Imply):
            return self.instantiate(Or((Not(f.antecedent), f.consequent)), env, negate)
        if isinstance(f, (And, Or)):
            conj = isinstance(f, And) != negate
            parts = []
            for p in f.parts:
                g = self.instantiate(p, env, negate)
                if (conj and g is G_FALSE) or (not conj and g is G_TRUE):
                    return g
                parts.append(g)
            return g_and(parts) if conj else g_or(parts)
        if isinstance(f, (Forall, Exists)):
            conj = isinstance(f, Forall) != negate
            parts = []
            saved = {v: env[v] for v in f.variables if v in env}
            try:
                for b in self.universe.bindings(f.variables):
                    self._tick("grounding (quantifier expansion)")
                    env.update(b)
                    g = self.instantiate(f.body, env, negate)
                    if (conj and g is G_FALSE) or (not conj and g is G_TRUE):
                        return g
                    parts.append(g)
            finally:
                for v in f.variables:
                    env.pop(v, None)
                env.update(saved)
            return g_and(parts) if conj else g_or(parts)
        raise TypeError(f"not a formula: {f!r}")

    # ---------------------------------------------------------------- compilation to masks
    def compile(self, g: GFormula, stratum: int) -> tuple[int, int] | None:
        """``(pos, neg)`` masks of a ground formula, with aux atoms for disjunctions; None if false."""
        tag = g[0]
        if tag == "T":
            return 0, 0
        if tag == "F":
            return None
        if tag == "L":
            return (1 << g[1], 0) if g[2] else (0, 1 << g[1])
        if tag == "O":
            return 1 << self._aux(g, stratum), 0
        pos = neg = 0
        for p in g[1]:
            if p[0] == "L":
                if p[2]:
                    pos |= 1 << p[1]
                else:
                    neg |= 1 << p[1]
            else:  # a disjunction
                pos |= 1 << self._aux(p, stratum)
        if pos & neg:
            return None
        return pos, neg

    def _aux(self, g: GFormula, stratum: int) -> int:
        key = (stratum, g)
        got = self.aux_cache.get(key)
        if got is not None:
            return got
        i = len(self.atom_names)
        self.atom_names.append(f"<aux{i}>")
        self.aux_cache[key] = i
        st = self.strata[stratum]
        st.atoms.add(i)
        for part in g[1]:
            m = self.compile(part, stratum)
            if m is not None:
                st.rules.append((i, m[0], m[1]))
        return i

    # ---------------------------------------------------------------- axioms
    def _ground_axioms(self, fp: Fixpoint) -> int:
        n = 0
        seen: set[tuple[int, int, int]] = set()
        rule_pos = {id(r): j for j, r in enumerate(fp.rules)}
        for k, ax in enumerate(self.domain.axioms):
            # sorted: rule order (and so aux numbering and heuristic tie-breaking) must not
            # depend on the order in which the fixpoint happened to derive the bindings
            recorded = sorted(fp.recorded.get(("ax", k), []), key=lambda rb: (rule_pos[id(rb[0])], rb[1]))
            stratum = self.stratum_of[ax.predicate.name]
            done: set[tuple[int, tuple[str, ...]]] = set()
            for rule, b in recorded:
                self._tick("grounding (axiom instantiation)")
                sig = (id(rule), b)
                if sig in done:
                    continue
                done.add(sig)
                env = {v: self.objects[o] for v, o in zip(rule.variables, b, strict=True)}
                head_key = (ax.predicate.name, *(env[v].name for v in ax.head_variables))
                h = self.atom_index[head_key]
                body = g_and([self.instantiate(lit, env) for lit in rule.literals])
                m = self.compile(body, stratum)
                if m is None:
                    continue
                r = (h, m[0], m[1])
                if r not in seen:
                    seen.add(r)
                    self.strata[stratum].rules.append(r)
                    n += 1
        return n

    # ---------------------------------------------------------------- operators
    def _ground_operators(self, fp: Fixpoint) -> list[GroundOperator]:
        out: list[GroundOperator] = []
        last = self.n_strata - 1
        numeric = {(ft.name, tuple(t.name for t in ft.terms)): v
                   for ft, v in self.task.problem.numeric_values.items()}
        uses_costs = self.domain.uses_action_costs
        for i, op in enumerate(self.domain.operators):
            flat = _flat_literals(op.precondition, op.parameters)
            simple = _simple_effects(op)
            for b in sorted(fp.facts.get(("op", i), ())):
                self._tick("grounding (operator instantiation)")
                env = {v: self.objects[o] for v, o in zip(op.parameters, b, strict=True)}
                pre = self._flat_masks(flat, b) if flat is not None else \
                    self.compile(self.instantiate(op.precondition, env), last)
                if pre is None:
                    continue
                if simple is not None:
                    add, delete = self._simple_masks(simple, b)
                    cost = self._cost(op.cost, env, numeric, uses_costs, op.name, b)
                    out.append(GroundOperator(op.name, b, pre[0], pre[1], add, delete, (), cost))
                    continue
                add = delete = 0
                conds: list[CondEffect] = []
                for e in op.effects:
                    for eb in self.universe.bindings(e.variables) if e.variables else [{}]:
                        self._tick("grounding (operator instantiation)")
                        env2 = {**env, **eb}
                        cond = self.instantiate(e.condition, env2) if e.condition != And(()) else G_TRUE
                        cm = self.compile(cond, last)
                        if cm is None:
                            continue
                        a_mask = d_mask = 0
                        for a in e.add:
                            key = _key(a, env2)
                            j = self.atom_index.get(key)
                            if j is None:
                                raise RuntimeError(f"grounding bug: reachable add effect {key} has no index")
                            a_mask |= 1 << j
                        for a in e.delete:
                            j = self.atom_index.get(_key(a, env2))
                            if j is not None:
                                d_mask |= 1 << j
                        if cm == (0, 0):
                            add |= a_mask
                            delete |= d_mask
                        elif a_mask or d_mask:
                            conds.append(CondEffect(cm[0], cm[1], a_mask, d_mask))
                cost = self._cost(op.cost, env, numeric, uses_costs, op.name, b)
                out.append(GroundOperator(op.name, b, pre[0], pre[1], add, delete, tuple(conds), cost))
        return out

    def _flat_masks(self, flat: list[tuple], b: tuple[str, ...]) -> tuple[int, int] | None:
        """Masks of a precompiled conjunction of literals under parameter tuple ``b``."""
        pos = neg = 0
        static, index, facts = self.static, self.atom_index, self.static_facts
        for kind, negated, name, specs in flat:
            vals = tuple(b[x] if isinstance(x, int) else x for x in specs)
            if kind == "eq":
                if (vals[0] == vals[1]) == negated:
                    return None
                continue
            key = (name, *vals)
            if name in static:
                if (key in facts) == negated:
                    return None
                continue
            j = index.get(key)
            if j is None:
                if not negated:
                    return None
                continue
            if negated:
                neg |= 1 << j
            else:
                pos |= 1 << j
        if pos & neg:
            return None
        return pos, neg

    def _simple_masks(self, simple: tuple[list, list], b: tuple[str, ...]) -> tuple[int, int]:
        add = delete = 0
        index = self.atom_index
        for name, specs in simple[0]:
            key = (name, *(b[x] if isinstance(x, int) else x for x in specs))
            j = index.get(key)
            if j is None:
                raise RuntimeError(f"grounding bug: reachable add effect {key} has no index")
            add |= 1 << j
        for name, specs in simple[1]:
            j = index.get((name, *(b[x] if isinstance(x, int) else x for x in specs)))
            if j is not None:
                delete |= 1 << j
        return add, delete

    @staticmethod
    def _cost(cost: object, env: dict[Variable, Object], numeric: dict, uses_costs: bool,
              name: str, b: tuple[str, ...]) -> float:
        if not uses_costs:
            return 1
        if cost is None:
            return 0
        if isinstance(cost, FunctionTerm):
            key = (cost.name, tuple(env[t].name if isinstance(t, Variable) else t.name for t in cost.terms))
            if key not in numeric:
                raise GroundingError(
                    f"action ({name} {' '.join(b)}) costs ({' '.join((key[0], *key[1]))}), "
                    "which the problem's :init does not define")
            v = numeric[key]
        else:
            v = cost
        return int(v) if float(v).is_integer() else float(v)


def _specs(terms: tuple, params: tuple[Variable, ...]) -> tuple[int | str, ...] | None:
    out: list[int | str] = []
    for t in terms:
        if isinstance(t, Variable):
            if t not in params:
                return None
            out.append(params.index(t))
        else:
            out.append(t.name)
    return tuple(out)


def _flat_literals(f: Formula, params: tuple[Variable, ...]) -> list[tuple] | None:
    """A conjunction of (negated) atoms and equalities over the parameters, precompiled as
    ``(kind, negated, predicate, specs)``; None when ``f`` is anything else."""
    parts = f.parts if isinstance(f, And) else (f,)
    out: list[tuple] = []
    for p in parts:
        negated = isinstance(p, Not)
        g = p.body if isinstance(p, Not) else p
        if isinstance(g, (Atom, GroundAtom)):
            sp = _specs(_terms(g), params)
            if sp is None:
                return None
            out.append(("atom", negated, g.predicate.name, sp))
        elif isinstance(g, Equals):
            sp = _specs((g.left, g.right), params)
            if sp is None:
                return None
            out.append(("eq", negated, "=", sp))
        else:
            return None
    return out


def _simple_effects(op: Operator) -> tuple[list, list] | None:
    """Unconditional, quantifier-free effects as (add specs, delete specs); None otherwise."""
    adds: list = []
    dels: list = []
    params = op.parameters
    for e in op.effects:
        if not e.is_unconditional:
            return None
        for a in e.add:
            sp = _specs(_terms(a), params)
            if sp is None:
                return None
            adds.append((a.predicate.name, sp))
        for a in e.delete:
            sp = _specs(_terms(a), params)
            if sp is None:
                return None
            dels.append((a.predicate.name, sp))
    return adds, dels


def _terms(a: Atom | GroundAtom) -> tuple:
    return a.terms if isinstance(a, Atom) else a.objects


def _key(a: Atom | GroundAtom, env: dict[Variable, Object]) -> tuple[str, ...]:
    return (a.predicate.name, *(env[t].name if isinstance(t, Variable) else t.name for t in _terms(a)))


def g_and(parts: list[GFormula]) -> GFormula:
    flat: list[GFormula] = []
    seen: set[GFormula] = set()
    for p in parts:
        if p[0] == "F":
            return G_FALSE
        if p[0] == "T":
            continue
        for q in (p[1] if p[0] == "A" else (p,)):
            if q not in seen:
                seen.add(q)
                flat.append(q)
    lits = {(q[1], q[2]) for q in flat if q[0] == "L"}
    if any((a, not pol) in lits for a, pol in lits):
        return G_FALSE
    if not flat:
        return G_TRUE
    return flat[0] if len(flat) == 1 else ("A", tuple(flat))


def g_or(parts: list[GFormula]) -> GFormula:
    flat: list[GFormula] = []
    seen: set[GFormula] = set()
    for p in parts:
        if p[0] == "T":
            return G_TRUE
        if p[0] == "F":
            continue
        for q in (p[1] if p[0] == "O" else (p,)):
            if q not in seen:
                seen.add(q)
                flat.append(q)
    lits = {(q[1], q[2]) for q in flat if q[0] == "L"}
    if any((a, not pol) in lits for a, pol in lits):
        return G_TRUE
    if not flat:
        return G_FALSE
    return flat[0] if len(flat) == 1 else ("O", tuple(flat))
