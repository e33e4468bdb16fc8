"""unified-planning bridge: a core ``Task`` as a UP ``Problem``, solved by any installed engine.

unified-planning 1.3.0 has no derived predicates, so derived atoms are inlined into
preconditions, effect conditions and goals (``logic.inline``); recursive axioms cannot be
inlined and raise a clear error. UP is imported only when this module is used (its import
alone costs about a second).

Engines: an engine that lacks a feature of the translated problem (pyperplan has no quantified
or negative conditions) gets the problem after UP's own compilers removed it
(:func:`compile_for_engine`, a fixed order, only the compilations needed), and its plan is mapped
back through the compilers to the original actions. What no compiler removes (action costs for
pyperplan) gives status ``unsupported`` naming the features the engine lacks.

Deadlines: UP's ``solve(timeout=)`` is advisory (an engine may ignore it, and translating the
task to UP is not covered), and a Python thread cannot be stopped. So
:func:`solve_with_up_bounded` runs translation and engine in a forked child process in its own
process group, waits for its answer until the deadline, and kills the group (the engine's own
subprocesses included) if it is not done.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
import traceback
from typing import Any

from ..errors import InputError, ToolMissingError
from ..logic import (
    OBJECT_TYPE,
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
    Or,
    PredicateKind,
    Task,
    Variable,
)
from ..logic.inline import inline_derived
from .deadline import Deadline
from .fd import ExternalPlanResult


class UnsupportedForUP(InputError, ValueError):
    """The task uses something unified-planning cannot represent (choose another planner)."""


class UPTranslation:
    """Builds the UP problem and keeps the maps back to our names."""

    def __init__(self, task: Task) -> None:
        import unified_planning.model as upm
        from unified_planning.shortcuts import BoolType, IntType, RealType, UserType

        self.task = task
        self.upm = upm
        domain = task.domain
        self.problem = upm.Problem(task.problem.name)
        used_types = self._used_type_names()
        self.types: dict[str, Any] = {}
        for t in domain.types:
            if len(t.parents) > 1:
                raise UnsupportedForUP(f"type {t.name} has several parents (either); UP types have one")
        order = self._types_topological()
        for name in order:
            if name == OBJECT_TYPE:
                continue
            t = domain.hierarchy.types[name]
            parent = t.parents[0] if t.parents else OBJECT_TYPE
            father = self.types.get(parent) if parent != OBJECT_TYPE or OBJECT_TYPE in used_types else None
            if parent == OBJECT_TYPE and OBJECT_TYPE in used_types:
                father = self._root()
            self.types[name] = UserType(name, father)
        self.fluents: dict[str, Any] = {}
        for p in domain.predicates:
            if p.kind is PredicateKind.DERIVED:
                continue
            self.fluents[p.name] = upm.Fluent(
                p.name, BoolType(), self._params(p.parameters)
            )
            self.problem.add_fluent(self.fluents[p.name], default_initial_value=False)
        numeric_type = RealType() if any(not float(v).is_integer() for _, v in task.problem.numeric_init) \
            else IntType()
        for fn in domain.functions:
            if fn.name == "total-cost":
                continue
            self.fluents[fn.name] = upm.Fluent(
                fn.name, numeric_type, self._params(fn.parameters)
            )
            self.problem.add_fluent(self.fluents[fn.name], default_initial_value=0)
        self.objects: dict[str, Any] = {}
        for o in task.objects:
            self.objects[o.name] = upm.Object(o.name, self._type1(o.types))
            self.problem.add_object(self.objects[o.name])
        self.actions: dict[str, Any] = {}
        costs: dict[Any, Any] = {}
        for op in domain.operators:
            act = upm.InstantaneousAction(op.name, **{p.name: p.type for p in self._params(op.parameters)})
            scope = {v: act.parameter(self._pname(v)) for v in op.parameters}
            pre = self._inlined(op.precondition)
            if pre != And(()):
                act.add_precondition(self._expr(pre, scope))
            for eff in op.effects:
                evars = {v: upm.Variable(self._pname(v) + "_e", self._type1(v.types)) for v in eff.variables}
                escope = {**scope, **evars}
                cond = self._expr(self._inlined(eff.condition), escope) if eff.condition != And(()) else True
                for a in eff.delete:
                    if a not in eff.add:
                        act.add_effect(self._atom(a, escope), False, cond, forall=list(evars.values()))
                for a in eff.add:
                    act.add_effect(self._atom(a, escope), True, cond, forall=list(evars.values()))
            self.problem.add_action(act)
            self.actions[op.name] = act
            if op.cost is not None:
                costs[act] = self._cost(op.cost, scope)
        for atom in task.problem.init:
            if atom.predicate.name in self.fluents:
                self.problem.set_initial_value(self._atom(atom, {}), True)
        for ft, value in task.problem.numeric_init:
            if ft.name in self.fluents:
                self.problem.set_initial_value(self._function(ft, {}), value)
        self.problem.add_goal(self._expr(self._inlined(task.problem.goal), {}))
        if costs:
            from unified_planning.shortcuts import Int

            for a in self.problem.actions:
                costs.setdefault(a, Int(0))
            self.problem.add_quality_metric(upm.metrics.MinimizeActionCosts(costs))

    # --- helpers -------------------------------------------------------------------------
    def _root(self) -> Any:
        from unified_planning.shortcuts import UserType

        if OBJECT_TYPE not in self.types:
            self.types[OBJECT_TYPE] = UserType("object")
        return self.types[OBJECT_TYPE]

    def _used_type_names(self) -> set[str]:
        d = self.task.domain
        names: set[str] = set()
        for p in d.predicates:
            for v in p.parameters:
                names.update(v.types)
        for op in d.operators:
            for v in op.parameters:
                names.update(v.types)
        for o in self.task.objects:
            names.update(o.types)
        return names

    def _types_topological(self) -> list[str]:
        h = self.task.domain.hierarchy
        return sorted(h.types, key=lambda n: (len(h.ancestors(n)), n))

    def _type1(self, types: tuple[str, ...]) -> Any:
        if len(types) != 1:
            raise UnsupportedForUP(f"(either {' '.join(types)}) has no UP equivalent")
        name = types[0]
        if name == OBJECT_TYPE:
            return self._root()
        if name not in self.types:
            from unified_planning.shortcuts import UserType

            self.types[name] = UserType(name)
        return self.types[name]

    def _params(self, variables: tuple[Variable, ...]) -> list[Any]:
        return [self.upm.Parameter(self._pname(v), self._type1(v.types)) for v in variables]

    @staticmethod
    def _pname(v: Variable) -> str:
        return v.name.lstrip("?").replace("-", "_")

    def _inlined(self, f: Formula) -> Formula:
        return inline_derived(f, self.task.domain.axioms) if self.task.domain.axioms else f

    def _term(self, t: Any, scope: dict[Variable, Any]) -> Any:
        if isinstance(t, Variable):
            return scope[t]
        return self.objects[t.name]

    def _atom(self, a: Atom | GroundAtom, scope: dict[Variable, Any]) -> Any:
        terms = a.terms if isinstance(a, Atom) else a.objects
        fl = self.fluents[a.predicate.name]
        return fl(*(self._term(t, scope) for t in terms)) if terms else fl()

    def _function(self, ft: FunctionTerm, scope: dict[Variable, Any]) -> Any:
        fl = self.fluents[ft.name]
        return fl(*(self._term(t, scope) for t in ft.terms)) if ft.terms else fl()

    def _cost(self, cost: Any, scope: dict[Variable, Any]) -> Any:
        from unified_planning.shortcuts import Int, Real

        if isinstance(cost, FunctionTerm):
            return self._function(cost, scope)
        return Int(int(cost)) if float(cost).is_integer() else Real(cost)

    def _expr(self, f: Formula, scope: dict[Variable, Any]) -> Any:
        from unified_planning import shortcuts as s

        if isinstance(f, (Atom, GroundAtom)):
            return self._atom(f, scope)
        if isinstance(f, Equals):
            return s.Equals(self._term(f.left, scope), self._term(f.right, scope))
        if isinstance(f, IsOfType):
            raise UnsupportedForUP(f"type test ({f.type_name} ...) has no UP equivalent")
        if isinstance(f, Not):
            return s.Not(self._expr(f.body, scope))
        if isinstance(f, And):
            return s.And(*(self._expr(p, scope) for p in f.parts)) if f.parts else s.TRUE()
        if isinstance(f, Or):
            return s.Or(*(self._expr(p, scope) for p in f.parts)) if f.parts else s.FALSE()
        if isinstance(f, Imply):
            return s.Implies(self._expr(f.antecedent, scope), self._expr(f.consequent, scope))
        if isinstance(f, (Forall, Exists)):
            new = {v: self.upm.Variable(self._pname(v) + f"_q{len(scope)}", self._type1(v.types))
                   for v in f.variables}
            body = self._expr(f.body, {**scope, **new})
            q = s.Forall if isinstance(f, Forall) else s.Exists
            return q(body, *new.values())
        raise TypeError(f"not a formula: {f!r}")

    def plan_back(self, up_plan: Any) -> tuple[tuple[str, tuple[str, ...]], ...]:
        names = {id(a): name for name, a in self.actions.items()}
        steps = []
        for ai in up_plan.actions:
            steps.append((names.get(id(ai.action), ai.action.name),
                          tuple(p.object().name for p in ai.actual_parameters)))
        return tuple(steps)


def to_up_problem(task: Task) -> Any:
    return UPTranslation(task).problem


class UnifiedPlanningNotFound(ToolMissingError, RuntimeError):
    """The ``unified-planning`` package is not installed (or cannot be imported)."""


class UnknownEngineError(InputError, ValueError):
    """``up:<engine>`` names no installed one-shot planner engine of unified-planning."""


def installed_engines() -> list[str]:
    from unified_planning.shortcuts import get_environment

    return list(get_environment().factory.engines)


def oneshot_planners() -> list[str]:
    """Names of the installed unified-planning engines that can be used as ``up:<name>``."""
    try:
        from unified_planning.shortcuts import get_environment
    except ImportError as e:
        raise UnifiedPlanningNotFound(f"unified-planning cannot be imported ({e}): install it to use up:<engine>") \
            from None
    factory = get_environment().factory
    names = []
    for name in factory.engines:
        try:
            if factory.engine(name).is_oneshot_planner():
                names.append(name)
        except Exception:  # an engine plug-in that fails to load is not one we can offer
            continue
    return names


def check_engine(engine: str) -> None:
    """Raise ``UnknownEngineError`` listing the installed one-shot planners unless ``engine`` is one."""
    names = oneshot_planners()
    if engine in names:
        return
    listed = ", ".join(f"up:{n}" for n in names) if names else "none installed"
    what = "--planner up: needs an engine name" if not engine else f"unknown unified-planning engine {engine!r}"
    raise UnknownEngineError(f"{what}; installed one-shot planners: {listed}")


def solve_with_up_bounded(task: Task, engine: str, deadline: Deadline) -> ExternalPlanResult:
    """:func:`solve_with_up` in a forked child process that is killed at ``deadline``.

    Tasks UP cannot represent give status ``unsupported``; an exception in the child gives
    ``error`` with its last line.
    """
    import multiprocessing

    from ..logic.inline import RecursiveAxiomsError

    start = time.perf_counter()
    planner = f"up:{engine}"
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)

    def child() -> None:
        os.setsid()  # own process group: the kill below also reaches the engine's subprocesses
        try:
            remaining = deadline.remaining()
            send.send(("ok", solve_with_up(task, engine, timeout=remaining)))
        except (UnsupportedForUP, RecursiveAxiomsError) as e:  # the task is out of UP's reach
            send.send(("unsupported", str(e)))
        except BaseException as e:
            send.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"))

    proc = ctx.Process(target=child, daemon=True)
    proc.start()
    send.close()
    try:
        got = receive.poll(deadline.remaining())
        answer = receive.recv() if got else None
    except EOFError:  # the child died without an answer
        answer = ("error", f"the unified-planning child process exited with code {proc.exitcode}")
    finally:
        if proc.is_alive() and proc.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        proc.join()
        receive.close()
    seconds = time.perf_counter() - start
    if answer is None:
        return ExternalPlanResult("timeout", seconds=seconds, planner=planner,
                                  message=str(deadline.exceeded(f"{planner} (killed)")))
    kind, value = answer
    if kind == "ok":
        assert isinstance(value, ExternalPlanResult)
        if value.status == "timeout":
            return ExternalPlanResult("timeout", seconds=seconds, planner=planner,
                                      message=str(deadline.exceeded(planner)))
        return value
    return ExternalPlanResult("unsupported" if kind == "unsupported" else "error", seconds=seconds,
                              planner=planner, message=str(value).strip().splitlines()[0] if value else "")


# The compilations UP offers for the features a classical planner may lack, in the order they are
# tried: removing quantifiers yields disjunctions (an existential over objects) and conjunctions,
# removing conditional effects yields more conditions, removing disjunctions splits actions, and
# negative conditions are removed last, once no other compiler adds new ones.
COMPILATION_ORDER: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("QUANTIFIERS_REMOVING", ("EXISTENTIAL_CONDITIONS", "UNIVERSAL_CONDITIONS", "FORALL_EFFECTS")),
    ("CONDITIONAL_EFFECTS_REMOVING", ("CONDITIONAL_EFFECTS",)),
    ("DISJUNCTIVE_CONDITIONS_REMOVING", ("DISJUNCTIVE_CONDITIONS",)),
    ("NEGATIVE_CONDITIONS_REMOVING", ("NEGATIVE_CONDITIONS",)),
)


class EngineCannotTake(UnsupportedForUP):
    """The engine does not support the problem's kind, even after UP's compilers ran."""


def kind_features(kind: Any) -> set[str]:
    """The feature names of a UP ``ProblemKind`` (``NEGATIVE_CONDITIONS``, ``ACTION_COSTS``, ...)."""
    return {str(f) for f in kind.features}


def compile_for_engine(problem: Any, engine: str) -> tuple[Any, list[str], list[Any]]:
    """``problem`` transformed by UP's compilers until ``engine`` supports its kind.

    Each compilation of :data:`COMPILATION_ORDER` runs only when the problem (as compiled so far)
    has one of the features it removes and the engine lacks that feature; the engine's
    ``supports(kind)`` is checked before each step and at the end. Returns the compiled problem,
    the compilation kinds applied (e.g. ``QUANTIFIERS_REMOVING``), and their compilers'
    ``map_back_action_instance`` functions in the order they must be applied to a plan of the
    compiled problem (last compiler first). Raises
    :class:`EngineCannotTake` naming the features the engine still lacks."""
    from unified_planning.engines import CompilationKind
    from unified_planning.exceptions import UPNoSuitableEngineAvailableException
    from unified_planning.shortcuts import Compiler, get_environment

    planner_cls = get_environment().factory.engine(engine)
    supported = kind_features(planner_cls.supported_kind())
    applied: list[str] = []
    map_backs: list[Any] = []
    for kind_name, removes in COMPILATION_ORDER:
        if planner_cls.supports(problem.kind):
            break
        present = kind_features(problem.kind)
        if not any(f in present and f not in supported for f in removes):
            continue
        compilation = getattr(CompilationKind, kind_name)
        try:
            with Compiler(problem_kind=problem.kind, compilation_kind=compilation) as compiler:
                result = compiler.compile(problem, compilation)
            applied.append(kind_name)
        except UPNoSuitableEngineAvailableException:
            continue  # no installed compiler takes this kind; the final check reports what is lacking
        problem = result.problem
        map_backs.insert(0, result.map_back_action_instance)
    if not planner_cls.supports(problem.kind):
        lacking = sorted(kind_features(problem.kind) - supported)
        after = f" after {', '.join(applied)}" if applied else ""
        raise EngineCannotTake(f"engine {engine} does not support this problem{after}: it lacks "
                               f"{', '.join(lacking) or 'a feature of the problem kind'} "
                               f"(problem kind: {', '.join(sorted(kind_features(problem.kind)))})")
    return problem, applied, map_backs


def map_plan_back(plan: Any, map_backs: list[Any]) -> Any:
    """A plan of the compiled problem as a plan of the original one (``map_backs`` from
    :func:`compile_for_engine`, applied in the order given)."""
    for map_back in map_backs:
        plan = plan.replace_action_instances(map_back)
    return plan


def solve_with_up(
    task: Task, engine: str = "fast-downward", *, timeout: float | None = 60.0
) -> ExternalPlanResult:
    """Translate, compile for the engine (:func:`compile_for_engine`) and solve with the named UP
    one-shot planner engine. An engine that rejects the problem anyway (``NotImplementedError`` or
    UP's unsupported-problem errors) gives status ``unsupported`` with the problem's kind."""
    import warnings

    start = time.perf_counter()
    from unified_planning.engines import PlanGenerationResultStatus as S
    from unified_planning.exceptions import UPNoSuitableEngineAvailableException, UPUnsupportedProblemTypeError
    from unified_planning.shortcuts import OneshotPlanner, get_environment

    get_environment().credits_stream = None
    tr = UPTranslation(task)
    planner_name = f"up:{engine}"
    problem, applied, map_backs = compile_for_engine(tr.problem, engine)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. "Pyperplan does not support timeout": the deadline covers it
            with OneshotPlanner(name=engine) as planner:
                result = planner.solve(problem, timeout=timeout)
    except (NotImplementedError, UPUnsupportedProblemTypeError, UPNoSuitableEngineAvailableException) as e:
        detail = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        return ExternalPlanResult(
            "unsupported", seconds=time.perf_counter() - start, planner=planner_name,
            message=f"engine {engine} cannot solve this problem ({detail}); problem kind: "
                    f"{', '.join(sorted(kind_features(problem.kind)))}")
    seconds = time.perf_counter() - start
    status_map = {
        S.SOLVED_SATISFICING: "solved",
        S.SOLVED_OPTIMALLY: "solved",
        S.UNSOLVABLE_PROVEN: "unsolvable",
        S.UNSOLVABLE_INCOMPLETELY: "unsolved",
        S.TIMEOUT: "timeout",
        S.MEMOUT: "out-of-memory",
        S.UNSUPPORTED_PROBLEM: "unsupported",
    }
    status = status_map.get(result.status, "error")
    stats = {"compilers": float(len(applied))}
    if status == "solved" and result.plan is not None:
        steps = tr.plan_back(map_plan_back(result.plan, map_backs))
        return ExternalPlanResult("solved", steps, float(len(steps)), seconds, planner=planner_name,
                                  message="compiled with " + ", ".join(applied) if applied else "", stats=stats)
    msg = "; ".join(str(m) for m in getattr(result, "log_messages", []) or [])[:500]
    return ExternalPlanResult(status, seconds=seconds, planner=planner_name, message=msg, stats=stats)
