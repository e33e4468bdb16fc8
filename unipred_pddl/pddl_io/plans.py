"""IPC plan files: one ``(operator arg ...)`` per line, ``;`` comments, an optional cost line.

Timestamps and durations of temporal plans (``0.000: (op a) [1.000]``) are tolerated, so plans
written by temporal planners for classical domains read too.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from ..logic import Object, Operator, Task
from .errors import PDDLError, did_you_mean, quote
from .files import decode
from .sexpr import SList, Token, parse_sexprs

PlanStep = tuple[Operator, tuple[Object, ...]]
_TIMESTAMP = re.compile(r"\d+(\.\d*)?:")
_DURATION = re.compile(r"\[\d+(\.\d*)?\]")


def parse_plan(text: str | bytes, task: Task, filename: str = "<string>") -> list[PlanStep]:
    """The steps of a plan for ``task``: operators and the objects they are applied to.

    Objects are not type-checked here (a validator reports a wrongly typed argument as a
    failing step); unknown operators or objects and wrong arities are ``PDDLError``s.
    """
    text = decode(text, filename)
    objects = {o.name: o for o in task.objects}
    ops = {o.name: o for o in task.domain.operators}
    steps: list[PlanStep] = []
    for x in parse_sexprs(text, filename):
        if isinstance(x, Token):
            if _TIMESTAMP.fullmatch(x) or _DURATION.fullmatch(x):
                continue
            raise PDDLError(f"expected a plan step '(operator arg ...)', got {quote(x)}", filename, x.line,
                            x.column, ("(",))
        steps.append(_step(x, ops, objects, filename))
    return steps


def _step(x: SList, ops: dict[str, Operator], objects: dict[str, Object], filename: str) -> PlanStep:
    if not x or not all(isinstance(t, Token) for t in x):
        bad = next((t for t in x if not isinstance(t, Token)), None)
        line, col = (bad.line, bad.column) if bad is not None else (x.line, x.column)
        raise PDDLError("expected a plan step '(operator arg ...)' of names only", filename, line, col)
    name = str(x[0])
    op = ops.get(name)
    if op is None:
        raise PDDLError(f"unknown operator {quote(name)}: not an action of the domain{did_you_mean(name, ops)}",
                        filename, x[0].line, x[0].column)
    args = x[1:]
    if len(args) != len(op.parameters):
        raise PDDLError(f"operator {quote(name)} takes {len(op.parameters)} arguments, got {len(args)}",
                        filename, x[0].line, x[0].column)
    objs: list[Object] = []
    for a in args:
        o = objects.get(str(a))
        if o is None:
            raise PDDLError(f"unknown object {quote(a)}: not an object or constant of the task"
                            f"{did_you_mean(str(a), objects)}", filename, a.line, a.column)
        objs.append(o)
    return op, tuple(objs)


def write_plan(steps: Sequence[PlanStep], cost: float | None = None) -> str:
    """IPC plan text; with ``cost``, a final ``; cost = N (general cost)`` line as FD writes."""
    lines = ["(" + " ".join([op.name, *(o.name for o in objs)]) + ")" for op, objs in steps]
    if cost is not None:
        c = str(int(cost)) if float(cost).is_integer() else repr(float(cost))
        kind = "unit" if all(op.cost is None for op, _ in steps) else "general"
        lines.append(f"; cost = {c} ({kind} cost)")
    return "\n".join(lines) + ("\n" if lines else "")
