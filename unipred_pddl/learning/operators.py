"""Abstract demonstrations and operators by the intersection rule.

``AbstractDemos`` grounds every demonstration state once per predicate (classifiers for basic
and given predicates, the defining formula for derived candidates), so selection can form the
abstract state of any predicate set by a union instead of re-running classifiers.

``learn_operators`` builds one operator per controller (paper, "Operator, Sampler, and Skill
Learning"): parameters are the controller's typed arguments; the precondition is the intersection,
over every demonstrated execution of the controller, of the atoms that held before it, lifted over
the controller's arguments (atoms over other objects are dropped, as in Chitnis et al. 2021);
effects of a basic predicate come from its effect hypothesis (Δ^ψ with the argument mapping); an
exclusive add (``effects``) becomes the add plus the clause ``forall ?o - T: delete ψ(..., ?o, ...)``
over its free parameter (deletes apply before adds, so the added atom ends up true).
Predicates without a hypothesis (the given goal predicates; derived candidates in the
``derived_aware=False`` ablation, which treats them like basic ones) get the STRIPS effects that
hold in *every* execution: the intersection of the lifted add and delete sets. Derived predicates
in the derived-aware mode never get effects: the planners recompute them by closure.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from typing import Any

from unipred_pddl.data import ControllerSpec, Dataset, State
from unipred_pddl.logic import (
    Atom,
    EffectClause,
    GroundAtom,
    Not,
    Object,
    Operator,
    Predicate,
    TypeHierarchy,
    Universe,
    Variable,
    conjunction,
)

from .derived_forms import DerivedForm
from .effects import EffectHypothesis, EffectKind

StateGrounder = Callable[[Sequence[State]], list[frozenset[GroundAtom]]]
"""Ground one predicate in a batch of states: the true atoms per state."""


def classifier_grounder(pred: Predicate, holds: Callable[[State, tuple[Object, ...]], bool]) -> StateGrounder:
    """A ``StateGrounder`` from a per-tuple classifier (e.g. an env's given classifiers): every typed
    tuple of distinct objects, as ``envs2d.base.ground_atoms`` does."""

    def run(states: Sequence[State]) -> list[frozenset[GroundAtom]]:
        out = []
        for s in states:
            pools = [[o for o in s.objects if any(t in o.types for t in v.types)] for v in pred.parameters]
            got = []
            for combo in product(*pools):
                if len(set(combo)) == len(combo) and holds(s, combo):
                    got.append(GroundAtom(pred, combo))
            out.append(frozenset(got))
        return out

    return run


@dataclass(frozen=True)
class DemoTask:
    """One demonstration as a planning task: objects, ground controller steps, goal atoms."""

    objects: tuple[Object, ...]
    steps: tuple[tuple[str, tuple[str, ...]], ...]
    goal: tuple[GroundAtom, ...]


class AbstractDemos:
    """Per predicate, the true atoms of every demonstration state (``atoms[name][traj][t]``), and
    of the two states of every probe of the dataset (``probe_atoms[name][k]``, ``Dataset.probes``)."""

    def __init__(self, dataset: Dataset, hierarchy: TypeHierarchy, goal_predicates: Sequence[Predicate]) -> None:
        self.dataset = dataset
        self.hierarchy = hierarchy
        self.predicates: dict[str, Predicate] = {}
        self.atoms: dict[str, list[list[frozenset[GroundAtom]]]] = {}
        self.probe_atoms: dict[str, list[list[frozenset[GroundAtom]]]] = {}
        self.probes: list[tuple[str, tuple[str, ...]]] = []  # the tried ground controller of each probe
        self.probes_of: dict[str, list[int]] = {}  # the probes of each controller
        self.probe_universes: list[Universe] = []
        self._probe_keys: dict[tuple[str, int, int], frozenset[tuple[str, ...]]] = {}
        # what ``learn_operators`` read off the demonstrations per predicate, with the atoms it read
        # (``_lifted_steps``)
        self._lifted: dict[tuple[Any, ...], tuple[object, dict[str, _LiftedSteps]]] = {}
        self._steps: dict[tuple[Any, ...], dict[str, int]] = {}  # ``_step_counts``
        by_name = {p.name: p for p in goal_predicates}
        self.tasks: list[DemoTask] = []
        self.universes: list[Universe] = []
        for i, tr in enumerate(dataset.trajectories):
            objs = {o.name: o for o in tr.objects}
            goal = []
            for g in tr.goal:
                if g[0] not in by_name:
                    raise ValueError(f"trajectory {i}: goal atom {g} uses {g[0]!r}, which is not a given "
                                     f"goal predicate ({', '.join(sorted(by_name)) or 'none'})")
                goal.append(GroundAtom(by_name[g[0]], tuple(objs[n] for n in g[1:])))
            self.tasks.append(DemoTask(tr.objects, tuple((a.controller, a.objects) for a in tr.actions),
                                       tuple(goal)))
            self.universes.append(Universe(tr.objects, hierarchy))
        for k, pr in enumerate(dataset.probes):
            self.probes.append((pr.actions[0].controller, pr.actions[0].objects))
            self.probes_of.setdefault(pr.actions[0].controller, []).append(k)
            self.probe_universes.append(Universe(pr.objects, hierarchy))

    def __len__(self) -> int:
        return len(self.tasks)

    def has(self, name: str) -> bool:
        return name in self.atoms

    def add_grounded(self, pred: Predicate, grounder: StateGrounder) -> None:
        if pred.name in self.atoms:
            return
        self.predicates[pred.name] = pred
        self.atoms[pred.name] = [grounder(list(tr.states)) for tr in self.dataset.trajectories]
        if self.dataset.probes:
            flat = grounder([s for pr in self.dataset.probes for s in pr.states])
            self.probe_atoms[pred.name] = [flat[2 * k:2 * k + 2] for k in range(len(self.dataset.probes))]

    def add_derived(self, form: DerivedForm) -> None:
        if self.predicates.get(form.name) == form.predicate:
            return
        if form.base.name not in self.atoms:
            raise KeyError(f"derived form {form.name}: its base {form.base.name} is not grounded")
        base = self.atoms[form.base.name]
        self.predicates[form.name] = form.predicate
        self.atoms[form.name] = [[form.atoms(s, u) for s in traj]
                                 for traj, u in zip(base, self.universes, strict=True)]
        if form.base.name in self.probe_atoms:
            self._probe_keys = {key: v for key, v in self._probe_keys.items() if key[0] != form.name}
            self.probe_atoms[form.name] = [[form.atoms(s, u) for s in pair] for pair, u in
                                           zip(self.probe_atoms[form.base.name], self.probe_universes, strict=True)]

    def state(self, traj: int, t: int, names: Iterable[str]) -> frozenset[GroundAtom]:
        out: set[GroundAtom] = set()
        for n in names:
            out |= self.atoms[n][traj][t]
        return frozenset(out)

    def probe_holds(self, name: str, k: int, t: int, objects: tuple[str, ...]) -> bool:
        """Whether ``name(objects)`` is true before (``t = 0``) or after (``t = 1``) probe ``k``."""
        key = (name, k, t)
        got = self._probe_keys.get(key)
        if got is None:
            got = self._probe_keys[key] = frozenset(a.key[1:] for a in self.probe_atoms[name][k][t])
        return objects in got


def controller_variables(c: ControllerSpec) -> tuple[Variable, ...]:
    """The operator parameters of a controller: its argument names (made unique) and types."""
    out: list[Variable] = []
    seen: set[str] = set()
    for i, (n, t) in enumerate(zip(c.arg_names, c.arg_types, strict=True)):
        name = n if n.startswith("?") else "?" + n
        if name in seen:
            name = f"{name}{i}"
        seen.add(name)
        out.append(Variable(name, (t,)))
    return tuple(out)


def _lift(atoms: Iterable[GroundAtom], binding: Mapping[str, Variable]) -> frozenset[Atom]:
    out = []
    for a in atoms:
        if all(o.name in binding for o in a.objects):
            out.append(Atom(a.predicate, tuple(binding[o.name] for o in a.objects)))
    return frozenset(out)


def _atom_key(a: Atom) -> tuple[str, ...]:
    return (a.predicate.name, *(t.name for t in a.terms))


@dataclass
class _LiftedSteps:
    """One predicate's atoms over the demonstrated steps of one controller, lifted over its
    arguments: their intersection over the steps and how many steps each holds before; for a
    negated predicate the same of the atoms absent before; for one whose effects are read off the
    data, the intersections of the lifted adds and deletes. Atoms of different predicates never
    meet, so the intersection rule over a predicate set is the union of these per predicate."""

    common: frozenset[Atom] | None = None
    seen: dict[Atom, int] = field(default_factory=dict)
    absent: frozenset[Atom] | None = None
    absent_seen: dict[Atom, int] = field(default_factory=dict)
    adds: frozenset[Atom] | None = None
    dels: frozenset[Atom] | None = None


def _demonstrated_steps(demos: AbstractDemos, params: Mapping[str, tuple[Variable, ...]]
                        ) -> Iterator[tuple[int, int, str, dict[str, Variable]]]:
    """(demonstration, step, controller, binding of its objects to the operator's parameters) of
    every step an operator learns from: a known controller on distinct objects."""
    for i, task in enumerate(demos.tasks):
        for t, (cname, objs) in enumerate(task.steps):
            if cname in params and len(set(objs)) == len(objs):
                yield i, t, cname, dict(zip(objs, params[cname], strict=True))


def _step_counts(demos: AbstractDemos, params: Mapping[str, tuple[Variable, ...]]) -> dict[str, int]:
    """How many demonstrated steps each controller's operator learns from (once per demonstrations)."""
    key = tuple(sorted(params.items()))
    got = demos._steps.get(key)
    if got is None:
        got = demos._steps[key] = {c: 0 for c in params}
        for _, _, cname, _ in _demonstrated_steps(demos, params):
            got[cname] += 1
    return got


def _lifted_steps(demos: AbstractDemos, params: Mapping[str, tuple[Variable, ...]], name: str,
                  negated: bool, data: bool) -> dict[str, _LiftedSteps]:
    """Per controller, ``_LiftedSteps`` of predicate ``name``; computed once per demonstrations,
    predicate and reading, so hill climbing lifts each predicate once instead of once per scored
    candidate set."""
    key = (name, negated, data, tuple(sorted(params.items())))
    atoms = demos.atoms[name]
    got = demos._lifted.get(key)
    if got is not None and got[0] is atoms:  # the same atoms (a predicate's atoms may be replaced)
        return got[1]
    out = {c: _LiftedSteps() for c in params}
    candidates = ({c: _lifted_candidates([demos.predicates[name]], vs, demos.hierarchy) for c, vs in params.items()}
                  if negated else {})
    for i, t, cname, binding in _demonstrated_steps(demos, params):
        rec = out[cname]
        lifted = _lift(atoms[i][t], binding)
        rec.common = lifted if rec.common is None else rec.common & lifted
        for a in lifted:
            rec.seen[a] = rec.seen.get(a, 0) + 1
        if negated:
            missing = candidates[cname] - lifted
            rec.absent = missing if rec.absent is None else rec.absent & missing
            for a in missing:
                rec.absent_seen[a] = rec.absent_seen.get(a, 0) + 1
        if data:
            was, now = atoms[i][t], atoms[i][t + 1]
            # a change on an atom outside the controller's arguments cannot be an effect: it
            # makes the lifted set smaller, so the intersection drops it
            la, ld = _lift(now - was, binding), _lift(was - now, binding)
            rec.adds = la if rec.adds is None else rec.adds & la
            rec.dels = ld if rec.dels is None else rec.dels & ld
    demos._lifted[key] = (atoms, out)
    return out


def learn_operators(
    controllers: Sequence[ControllerSpec],
    demos: AbstractDemos,
    predicates: Sequence[str],
    hypotheses: Mapping[str, EffectHypothesis],
    data_effects: Sequence[str] = (),
    precondition_support: float = 1.0,
    negated: Sequence[str] = (),
    probe_evidence: int = 0,
    probe_share: float = 0.5,
) -> tuple[Operator, ...]:
    """One operator per demonstrated controller over ``predicates`` (names grounded in ``demos``).

    Preconditions: the lifted atoms true before at least ``precondition_support`` of the
    controller's demonstrated steps (1.0: the intersection rule). Below 1, one misgrounded state
    of a learned classifier among hundreds no longer drops a precondition every other step shows
    (Satellites' "sees the calibration target" before calibrate). For the predicates ``negated``
    the same rule also reads absence: ``(not ψ(args))`` is a precondition when ψ(args) over the
    controller's arguments was false before that share of its steps ("the hand holds nothing"
    before a pick, where the positive atoms only say "no toy is held").

    ``hypotheses`` gives the effects of the basic predicates; ``data_effects`` names the predicates
    whose effects are read off the data (consistent lifted adds/deletes). Every other predicate
    (derived ones, static ones) only appears in preconditions.

    Probes (``demos.probes``; used when ``probe_evidence`` > 0): a try of the controller *worked*
    when the operator's lifted effects all hold after it and at least one of them changed (every
    add true after, every delete false after, one add false or one delete true before). A
    precondition false (an absence: true) before at least ``probe_evidence`` of the tries that
    worked, and before at least ``probe_share`` of them, is dropped as unneeded. Successful
    demonstrations alone cannot tell "true before every demonstrated use" from "needed"; tries
    that worked without it can. The share is there because a learned classifier misreads the
    states tries reach far more often than the demonstrated ones: Satellites' "sees" read false
    before 14 to 23 % of the tries of a shot that worked (validation seed 7), which physics allows
    only when the target is seen, while "holds something" before Table Clean's ``push-box`` was
    false before 60 % of them. What "worked" means is the simulator's: a precondition that only
    makes success likelier (no item in a region before sliding its divider, which physics allows
    with items present when they are not in the way) goes too.
    """
    names = sorted(set(predicates))
    data_names = set(data_effects) & set(names)
    neg_names = set(negated) & set(names)
    params = {c.name: controller_variables(c) for c in controllers}
    steps = _step_counts(demos, params)
    per_name = [_lifted_steps(demos, params, n, n in neg_names, n in data_names) for n in names]

    def union(field_of: Callable[[_LiftedSteps], frozenset[Atom] | None], cname: str) -> frozenset[Atom]:
        return frozenset().union(*(field_of(p[cname]) or () for p in per_name))

    pre: dict[str, frozenset[Atom] | None] = {}
    absent: dict[str, frozenset[Atom]] = {}
    seen: dict[str, dict[Atom, int]] = {}
    absent_seen: dict[str, dict[Atom, int]] = {}
    adds: dict[str, frozenset[Atom]] = {}
    dels: dict[str, frozenset[Atom]] = {}
    for cname in params:
        pre[cname] = union(lambda r: r.common, cname) if steps[cname] else None
        absent[cname] = union(lambda r: r.absent, cname)
        adds[cname] = union(lambda r: r.adds, cname)
        dels[cname] = union(lambda r: r.dels, cname)
        if precondition_support < 1.0:
            seen[cname] = {a: k for p in per_name for a, k in p[cname].seen.items()}
            absent_seen[cname] = {a: k for p in per_name for a, k in p[cname].absent_seen.items()}
    ops = []
    for c in controllers:
        demonstrated = pre[c.name]
        if demonstrated is None:
            continue  # never demonstrated: nothing to learn it from
        vs = params[c.name]
        add: set[Atom] = set(adds[c.name])
        delete: set[Atom] = set(dels[c.name])
        exclusive: list[EffectClause] = []
        for pname in names:
            h = hypotheses.get(pname)
            if h is None:
                continue
            e = h.effect_of(c.name)
            if e is None:
                continue
            pred = demos.predicates[pname]
            terms = tuple(vs[j] for j in e.arg_map)
            (add if e.kind is EffectKind.ADD else delete).add(Atom(pred, terms))
            if e.exclusive is not None:
                exclusive.append(exclusive_delete(pred, terms, e.exclusive, h.types[e.exclusive], vs))
        never = absent[c.name]
        if precondition_support < 1.0:
            need = precondition_support * steps[c.name] - 1e-9
            demonstrated = frozenset(a for a, k in seen[c.name].items() if k >= need)
            never = frozenset(a for a, k in absent_seen[c.name].items() if k >= need)
        if probe_evidence > 0 and demos.probes and (add or delete):
            unneeded = _unneeded_by_probes(demos, c.name, vs, frozenset(add), frozenset(delete),
                                           demonstrated, never, probe_evidence, probe_share)
            demonstrated, never = demonstrated - unneeded, never - unneeded
        required: list[Atom | Not] = [*sorted(demonstrated, key=_atom_key),
                                      *(Not(a) for a in sorted(never, key=_atom_key))]
        precondition = conjunction(required)
        effect = EffectClause(tuple(sorted(add, key=_atom_key)), tuple(sorted(delete, key=_atom_key)))
        clauses = ((effect,) if (add or delete) else ()) + tuple(
            sorted(exclusive, key=lambda x: _atom_key(x.delete[0])))
        ops.append(Operator(c.name, vs, precondition, clauses))
    return tuple(ops)


def _unneeded_by_probes(demos: AbstractDemos, cname: str, params: Sequence[Variable],
                        add: frozenset[Atom], delete: frozenset[Atom], present: frozenset[Atom],
                        absent: frozenset[Atom], evidence: int, share: float) -> frozenset[Atom]:
    """The preconditions (``present``: atoms; ``absent``: atoms whose absence is required) that
    were false before at least ``evidence`` probes of ``cname`` which had the operator's effects,
    and before at least ``share`` of those (see ``learn_operators``)."""
    against: dict[Atom, int] = {}
    worked = 0
    for k in demos.probes_of.get(cname, ()):
        objs = demos.probes[k][1]
        if len(set(objs)) != len(objs):
            continue
        obj = {v.name: o for v, o in zip(params, objs, strict=True)}

        def holds(a: Atom, t: int, k: int = k, obj: dict[str, str] = obj) -> bool:
            return demos.probe_holds(a.predicate.name, k, t, tuple(obj[x.name] for x in a.terms))

        changed = any(not holds(a, 0) for a in add) or any(holds(a, 0) for a in delete)
        if not changed or not all(holds(a, 1) for a in add) or any(holds(a, 1) for a in delete):
            continue  # the try did not show the operator's effects
        worked += 1
        for a in present:
            if not holds(a, 0):
                against[a] = against.get(a, 0) + 1
        for a in absent:
            if holds(a, 0):
                against[a] = against.get(a, 0) + 1
    return frozenset(a for a, n in against.items() if n >= evidence and n >= share * worked)


def _lifted_candidates(preds: Sequence[Predicate], params: Sequence[Variable],
                       hierarchy: TypeHierarchy) -> frozenset[Atom]:
    """Every atom of ``preds`` over distinct operator parameters of fitting types."""
    out: list[Atom] = []
    for p in preds:
        pools = [[v for v in params if any(hierarchy.is_subtype(v.types[0], t) for t in pv.types)]
                 for pv in p.parameters]
        for combo in product(*pools):
            if len(set(combo)) == len(combo):
                out.append(Atom(p, tuple(combo)))
    return frozenset(out)


def exclusive_delete(pred: Predicate, terms: Sequence[Variable], free: int, free_type: str,
                     taken: Sequence[Variable]) -> EffectClause:
    """``forall ?o - free_type: delete pred(terms with ?o at position free)`` (the delete half of an
    exclusive add); ``?o`` is named apart from the operator's parameters ``taken``."""
    names = {v.name for v in taken}
    name, k = "?o", 0
    while name in names:
        k += 1
        name = f"?o{k}"
    o = Variable(name, (free_type,))
    return EffectClause((), (Atom(pred, tuple(o if i == free else t for i, t in enumerate(terms))),), variables=(o,))
