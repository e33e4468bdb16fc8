"""Relaxed reachability: a lifted Datalog fixpoint over the positive parts of conditions.

This is the grounding front end (the same idea as Fast Downward's translator): instead of
enumerating every typed parameter tuple of an operator, we compute which atoms and operator
instances are reachable when delete effects and negative conditions are ignored. Every
condition is put into negation normal form; each disjunct of its *top-level* disjunction
becomes a rule whose positive atoms are joined against the facts derived so far. Negative
literals over static predicates prune; other negative literals and ``forall`` parts are ignored
(they only make the rule fire more often, so the result is an over-approximation of every
reachable state, which is what makes pruning with it sound).

Disjunctions *inside* a conjunction are never multiplied out into a full disjunctive normal form
(that is exponential: ``(and (or a b) (or c d) ...)``). A product of at most ``MULTIPLY_CAP``
disjuncts is split into rules (cheap to instantiate); past that, each further disjunction becomes
an auxiliary relation over its free variables (Lloyd-Topor, the way Fast Downward's
``normalize.py`` replaces a ``forall`` by a new axiom), defined by one rule per disjunct, and the
enclosing rule joins that relation like any atom. So a condition of size n gives O(n) rules.
The rules of the auxiliary relation carry the enclosing rule's own literals and the auxiliary
atoms of the disjunctions before it as context: they bind the same variables a DNF disjunct
would, so the relation holds only the bindings the enclosing rule can use (not, say, every
object for a variable that one disjunct does not mention), and the fixpoint computes exactly
what the DNF rules computed.

Rules are evaluated one new fact at a time: a new fact is unified with every body atom of its
predicate and the rest of the body is joined against all facts known so far (hash indexes on
the bound argument positions; atoms without variables are membership checks, done first). A
derivation is found at the latest when its last body fact is processed, so the fixpoint is
complete. The fixpoint reads the clock every ``CHECK_STRIDE`` join steps and raises
``DeadlineExceeded`` once its deadline passed.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass, field
from itertools import product

from ..logic import (
    And,
    Atom,
    Equals,
    Exists,
    Forall,
    Formula,
    GroundAtom,
    Imply,
    IsOfType,
    Not,
    Or,
    Term,
    Universe,
    Variable,
    free_variables,
    substitute,
)
from .deadline import CHECK_STRIDE, Deadline

# A term in a rule: an int is a rule-variable index, a str is a constant (object name).
Spec = int | str
RelKey = Hashable

MULTIPLY_CAP = 16
"""Disjunctions inside a conjunction are multiplied out while a condition has at most this many
top-level disjuncts (a constant factor, no blow-up); beyond that they become auxiliary relations.
Small products keep the instantiation of recorded axiom bindings cheap: a disjunct whose
existential variables the fixpoint bound is instantiated once per binding, while a nested
``exists`` is expanded over every object."""


@dataclass
class Rule:
    head_rel: RelKey
    head: tuple[Spec, ...]
    variables: tuple[Variable, ...]
    domains: list[frozenset[str]]
    atoms: list[tuple[RelKey, tuple[Spec, ...]]]
    eqs: list[tuple[Spec, Spec]] = field(default_factory=list)
    neqs: list[tuple[Spec, Spec]] = field(default_factory=list)
    neg_static: list[tuple[RelKey, tuple[Spec, ...]]] = field(default_factory=list)
    literals: tuple[Formula, ...] = ()  # the disjunct, for instantiation of recorded bindings
    record: bool = False
    tag: Hashable = None
    # filled by _plan(): body atoms without variables (membership checks) and, per seed atom,
    # the join order of the atoms with variables
    ground_atoms: list[tuple[RelKey, tuple[str, ...]]] = field(default_factory=list)
    plans: list[list[tuple[int, tuple[int, ...], tuple[tuple[int, int], ...]]]] = field(default_factory=list)
    unbound: list[int] = field(default_factory=list)


# --------------------------------------------------------------------------- conjunctive forms of conditions

Literal = Formula  # Atom | Not(Atom) | Equals | Not(Equals) | IsOfType | Not(IsOfType) | opaque


@dataclass
class Conjunct:
    """One top-level disjunct of a condition: literals, fresh existential variables, and the
    disjunctions nested in it (each with its own disjuncts), which become auxiliary relations.

    A nested disjunction and a ``forall`` appear in ``literals`` as one opaque literal (the
    sub-formula, instantiated exactly when grounding); ``nested`` pairs the opaque literal of a
    disjunction with its disjuncts.
    """

    literals: list[Literal] = field(default_factory=list)
    evars: list[Variable] = field(default_factory=list)
    nested: list[tuple[Literal, list[Conjunct]]] = field(default_factory=list)


class _Fresh:
    def __init__(self) -> None:
        self.n = 0

    def var(self, v: Variable) -> Variable:
        self.n += 1
        return Variable(f"?_{v.name[1:]}_{self.n}", v.types)


def conjuncts(f: Formula, fresh: _Fresh, negate: bool = False) -> list[Conjunct]:
    """The top-level disjuncts of ``f`` in NNF (``[]``: false); at most ``MULTIPLY_CAP`` times
    the size of ``f``.

    Disjunctions are split at the top (through ``or`` and ``exists``); one inside a conjunction is
    multiplied out while the product stays within ``MULTIPLY_CAP`` disjuncts, else it stays a
    nested disjunction of its parent conjunct. A ``forall`` is one opaque literal: true for
    reachability, instantiated exactly later.
    """
    if isinstance(f, (Atom, GroundAtom, Equals, IsOfType)):
        return [Conjunct([Not(f) if negate else f])]
    if isinstance(f, Not):
        return conjuncts(f.body, fresh, not negate)
    if isinstance(f, Imply):
        return conjuncts(Or((Not(f.antecedent), f.consequent)), fresh, negate)
    conj = isinstance(f, And) != negate
    if isinstance(f, (And, Or)):
        if not conj:
            return [c for p in f.parts for c in conjuncts(p, fresh, negate)]
        outs = [Conjunct()]
        for p in f.parts:
            sub = conjuncts(p, fresh, negate)
            if len(outs) * len(sub) <= MULTIPLY_CAP:
                outs = [Conjunct(o.literals + s.literals, o.evars + s.evars, o.nested + s.nested)
                        for o in outs for s in sub]
            else:
                lit = _opaque(p, negate)
                for o in outs:
                    o.literals.append(lit)
                    o.nested.append((lit, sub))
        return outs
    if isinstance(f, (Forall, Exists)):
        existential = isinstance(f, Exists) != negate
        if not existential:
            return [Conjunct([_opaque(f, negate)])]
        new = [fresh.var(v) for v in f.variables]
        body = substitute(f.body, dict(zip(f.variables, new, strict=True)))
        return [Conjunct(c.literals, new + c.evars, c.nested) for c in conjuncts(body, fresh, negate)]
    raise TypeError(f"not a formula: {f!r}")


def _opaque(f: Formula, negate: bool) -> Literal:
    return Not(f) if negate else f


def is_opaque(lit: Literal) -> bool:
    g = lit.body if isinstance(lit, Not) else lit
    return not isinstance(g, (Atom, GroundAtom, Equals, IsOfType))


# --------------------------------------------------------------------------- rule building


class RuleBuilder:
    """Turns conditions into rules; knows which predicates are static."""

    def __init__(self, universe: Universe, static_preds: frozenset[str]) -> None:
        self.universe = universe
        self.static = static_preds
        self.fresh = _Fresh()
        self._type_objs: dict[tuple[str, ...], frozenset[str]] = {}
        self.n_aux = 0

    def objs_of(self, types: tuple[str, ...]) -> frozenset[str]:
        got = self._type_objs.get(types)
        if got is None:
            got = frozenset(o.name for o in self.universe.of_types(types))
            self._type_objs[types] = got
        return got

    def rules(
        self,
        head_rel: RelKey,
        head_terms: tuple[Term, ...],
        variables: Iterable[Variable],
        condition: Formula,
        extra_atoms: Iterable[tuple[RelKey, tuple[Variable, ...]]] = (),
        record: bool = False,
        tag: Hashable = None,
    ) -> list[Rule]:
        """Rules deriving ``head_rel(head_terms)`` from ``condition`` (and ``extra_atoms``), plus
        the rules of the auxiliary relations of its nested disjunctions."""
        out: list[Rule] = []
        variables = list(dict.fromkeys(variables))
        extra = list(extra_atoms)
        for c in conjuncts(condition, self.fresh):
            self._conjunct_rules(head_rel, head_terms, variables, c, extra, record, tag, out)
        return out

    def _conjunct_rules(
        self,
        head_rel: RelKey,
        head_terms: tuple[Term, ...],
        variables: list[Variable],
        c: Conjunct,
        extra: list[tuple[RelKey, tuple[Variable, ...]]],
        record: bool,
        tag: Hashable,
        out: list[Rule],
    ) -> None:
        vs = variables + [v for v in dict.fromkeys(c.evars) if v not in variables]
        nested_ids = {id(lit) for lit, _ in c.nested}
        plain = [lit for lit in c.literals if id(lit) not in nested_ids]
        aux_atoms: list[tuple[RelKey, tuple[Variable, ...]]] = []
        for lit, subs in c.nested:
            # aux(free vars) <- context & disjunct, for each disjunct; context = this conjunct's
            # own literals, the extra atoms and the auxiliary atoms of the disjunctions before it
            self.n_aux += 1
            aux_rel: RelKey = ("or", self.n_aux)
            aux_vars = tuple(sorted(free_variables(lit), key=lambda v: v.name))
            context = [*extra, *aux_atoms]
            for sub in subs:
                merged = Conjunct(plain + sub.literals, sub.evars, sub.nested)
                self._conjunct_rules(aux_rel, aux_vars, vs, merged, context, False, None, out)
            aux_atoms.append((aux_rel, aux_vars))
        out.append(self._rule(head_rel, head_terms, vs, c.literals, [*extra, *aux_atoms], record, tag))

    def _rule(
        self,
        head_rel: RelKey,
        head_terms: tuple[Term, ...],
        vs: list[Variable],
        lits: list[Literal],
        extra: list[tuple[RelKey, tuple[Variable, ...]]],
        record: bool,
        tag: Hashable,
    ) -> Rule:
        idx = {v: i for i, v in enumerate(vs)}
        domains = [self.objs_of(v.types) for v in vs]

        def spec(t: Term) -> Spec:
            if isinstance(t, Variable):
                if t not in idx:
                    raise ValueError(f"free variable {t.name} in a condition")
                return idx[t]
            return t.name

        rule = Rule(head_rel, tuple(spec(t) for t in head_terms), tuple(vs), domains,
                    [(rel, tuple(spec(t) for t in ts)) for rel, ts in extra],
                    literals=tuple(lits), record=record, tag=tag)
        ok = True
        for lit in lits:
            neg = isinstance(lit, Not)
            g = lit.body if isinstance(lit, Not) else lit
            if isinstance(g, (Atom, GroundAtom)):
                terms = g.terms if isinstance(g, Atom) else g.objects
                a = (g.predicate.name, tuple(spec(t) for t in terms))
                if not neg:
                    rule.atoms.append(a)
                elif g.predicate.name in self.static:
                    rule.neg_static.append(a)
            elif isinstance(g, Equals):
                (rule.neqs if neg else rule.eqs).append((spec(g.left), spec(g.right)))
            elif isinstance(g, IsOfType) and not neg:
                s = spec(g.term)
                allowed = self.objs_of((g.type_name,))
                if isinstance(s, int):
                    rule.domains[s] = rule.domains[s] & allowed
                elif s not in allowed:
                    ok = False
        if not ok:  # a type test on a constant that fails: the rule never fires
            rule.atoms.append((("never",), ()))
        _plan(rule)
        return rule


def _plan(rule: Rule) -> None:
    """Join orders: atoms without variables are membership checks (done first, whatever the
    seed); for each seed atom, the atoms with variables follow greedily by number of bound
    variables. Linear in the number of variable-free atoms (a propositional rule of n atoms costs
    O(n), not O(n^3))."""
    var_atoms = [i for i, (_, specs) in enumerate(rule.atoms) if any(isinstance(s, int) for s in specs)]
    with_vars = set(var_atoms)
    rule.ground_atoms = [(rel, tuple(str(s) for s in specs)) for i, (rel, specs) in enumerate(rule.atoms)
                         if i not in with_vars]
    shared: list[tuple[int, tuple[int, ...], tuple[tuple[int, int], ...]]] | None = None
    for seed in range(len(rule.atoms)):
        seed_specs = rule.atoms[seed][1]
        seed_has_vars = any(isinstance(s, int) for s in seed_specs)
        if not seed_has_vars and shared is not None:
            rule.plans.append(shared)  # every variable-free seed binds nothing: one order serves all
            continue
        bound = {s for s in seed_specs if isinstance(s, int)}
        rest = [i for i in var_atoms if i != seed]
        order = []
        while rest:
            best = max(rest, key=lambda i: (sum(1 for s in rule.atoms[i][1]
                                                if not isinstance(s, int) or s in bound), -i))
            rest.remove(best)
            specs = rule.atoms[best][1]
            bpos = tuple(p for p, s in enumerate(specs) if not isinstance(s, int) or s in bound)
            free: list[tuple[int, int]] = []
            seen_here: set[int] = set()
            for p, s in enumerate(specs):
                if isinstance(s, int) and s not in bound and s not in seen_here:
                    free.append((p, s))
                    seen_here.add(s)
            # repeated free variable inside one atom: check equality after binding
            order.append((best, bpos, tuple(free)))
            bound |= {s for s in specs if isinstance(s, int)}
        if not seed_has_vars:
            shared = order
        rule.plans.append(order)
    bound_all = {s for _, specs in rule.atoms for s in specs if isinstance(s, int)}
    rule.unbound = [i for i in range(len(rule.variables)) if i not in bound_all]


# --------------------------------------------------------------------------- fixpoint


class Fixpoint:
    """Facts per relation, hash indexes, and the worklist evaluation of rules."""

    def __init__(self, rules: list[Rule],
                 projections: dict[RelKey, list[tuple[RelKey, tuple[Spec, ...]]]] | None = None,
                 deadline: Deadline | None = None) -> None:
        self.rules = rules
        self.deadline = deadline if deadline is not None else Deadline.unlimited()
        self.steps = 0  # join steps, for the deadline stride
        # rel -> heads derived from each of its facts alone (e.g. an operator's plain add effects)
        self.projections = projections or {}
        self.facts: dict[RelKey, set[tuple[str, ...]]] = {}  # processed facts (what joins see)
        self.known: dict[RelKey, set[tuple[str, ...]]] = {}  # processed or queued
        self.indexes: dict[RelKey, list[tuple[tuple[int, ...], dict[tuple[str, ...], list]]]] = {}
        self.index_by: dict[tuple[RelKey, tuple[int, ...]], dict[tuple[str, ...], list]] = {}
        self.watch: dict[RelKey, list[tuple[Rule, int]]] = {}
        self.recorded: dict[Hashable, list[tuple[Rule, tuple[str, ...]]]] = {}
        self.queue: list[tuple[RelKey, tuple[str, ...]]] = []
        for r in rules:
            for i, (rel, _) in enumerate(r.atoms):
                self.watch.setdefault(rel, []).append((r, i))

    def add(self, rel: RelKey, tup: tuple[str, ...]) -> None:
        k = self.known.get(rel)
        if k is None:
            k = self.known[rel] = set()
        if tup in k:
            return
        k.add(tup)
        self.queue.append((rel, tup))

    def _process(self, rel: RelKey, tup: tuple[str, ...]) -> None:
        """Make a queued fact visible to joins (each derivation is then found exactly once:
        when the last of its body facts is processed)."""
        s = self.facts.get(rel)
        if s is None:
            s = self.facts[rel] = set()
        s.add(tup)
        for bpos, d in self.indexes.get(rel, ()):
            key = tuple(tup[p] for p in bpos)
            lst = d.get(key)
            if lst is None:
                d[key] = [tup]
            else:
                lst.append(tup)

    def _index(self, rel: RelKey, bpos: tuple[int, ...]) -> dict[tuple[str, ...], list]:
        got = self.index_by.get((rel, bpos))
        if got is None:
            got = {}
            for tup in self.facts.get(rel, ()):
                got.setdefault(tuple(tup[p] for p in bpos), []).append(tup)
            self.index_by[(rel, bpos)] = got
            self.indexes.setdefault(rel, []).append((bpos, got))
        return got

    def run(self, initial: Iterable[tuple[RelKey, tuple[str, ...]]]) -> None:
        for rel, tup in initial:
            self.add(rel, tup)
        for r in self.rules:
            if not r.atoms:
                self._finish(r, [None] * len(r.variables))
        q = self.queue
        facts = self.facts
        while q:
            self._tick()
            rel, tup = q.pop()
            self._process(rel, tup)
            for hrel, specs in self.projections.get(rel, ()):
                self.add(hrel, tuple(tup[x] if isinstance(x, int) else x for x in specs))
            for rule, pos in self.watch.get(rel, ()):
                b: list[str | None] = [None] * len(rule.variables)
                if self._unify(rule, rule.atoms[pos][1], tup, b) and \
                        all(t in facts.get(r, ()) for r, t in rule.ground_atoms):
                    self._join(rule, rule.plans[pos], 0, b)

    def _tick(self) -> None:
        self.steps += 1
        if not self.steps & (CHECK_STRIDE - 1):
            self.deadline.check("grounding (reachability)")

    @staticmethod
    def _unify(rule: Rule, specs: tuple[Spec, ...], tup: tuple[str, ...], b: list[str | None]) -> bool:
        for s, o in zip(specs, tup, strict=True):
            if isinstance(s, int):
                cur = b[s]
                if cur is None:
                    if o not in rule.domains[s]:
                        return False
                    b[s] = o
                elif cur != o:
                    return False
            elif s != o:
                return False
        return True

    def _join(self, rule: Rule, order: list, k: int, b: list[str | None]) -> None:
        if k == len(order):
            self._finish(rule, b)
            return
        ai, bpos, free = order[k]
        rel, specs = rule.atoms[ai]
        key = tuple(s if isinstance(s, str) else b[s] for s in (specs[p] for p in bpos))
        if not free:
            if key in self.facts.get(rel, ()):
                self._join(rule, order, k + 1, b)
            return
        cands = self._index(rel, bpos).get(key)
        if not cands:
            return
        domains = rule.domains
        for tup in cands:
            self._tick()
            ok = True
            for p, v in free:
                o = tup[p]
                if o not in domains[v]:
                    ok = False
                    break
                b[v] = o
            if ok and len(free) < len(specs) - len(bpos):
                # a variable repeated within this atom: every occurrence must agree
                ok = all(tup[p] == b[s] for p, s in enumerate(specs) if isinstance(s, int))
            if ok:
                self._join(rule, order, k + 1, b)
            for _, v in free:
                b[v] = None

    def _finish(self, rule: Rule, b: list[str | None]) -> None:
        b = list(b)
        # equalities may bind variables
        pending = list(rule.eqs)
        changed = True
        while changed and pending:
            changed = False
            rest = []
            for x, y in pending:
                vx = x if isinstance(x, str) else b[x]
                vy = y if isinstance(y, str) else b[y]
                if vx is not None and vy is not None:
                    if vx != vy:
                        return
                elif vx is not None and isinstance(y, int):  # vy is None: y is an unbound variable
                    if vx not in rule.domains[y]:
                        return
                    b[y] = vx
                    changed = True
                elif vy is not None and isinstance(x, int):
                    if vy not in rule.domains[x]:
                        return
                    b[x] = vy
                    changed = True
                else:
                    rest.append((x, y))
            pending = rest
        free = [i for i in range(len(b)) if b[i] is None]
        if free:
            for combo in product(*(sorted(rule.domains[i]) for i in free)):
                self._tick()
                for i, o in zip(free, combo, strict=True):
                    b[i] = o
                self._emit(rule, b, pending)
        else:
            self._emit(rule, b, pending)

    def _emit(self, rule: Rule, b: list, eqs: list[tuple[Spec, Spec]]) -> None:
        def val(s: Spec) -> str:
            return s if isinstance(s, str) else b[s]

        for x, y in eqs:
            if val(x) != val(y):
                return
        for x, y in rule.neqs:
            if val(x) == val(y):
                return
        for rel, specs in rule.neg_static:
            if tuple(val(s) for s in specs) in self.known.get(rel, ()):
                return
        if rule.record:
            self.recorded.setdefault(rule.tag, []).append((rule, tuple(b)))
        self.add(rule.head_rel, tuple(val(s) for s in rule.head))
