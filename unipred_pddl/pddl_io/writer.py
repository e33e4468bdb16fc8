"""Write the core back to PDDL: deterministic, indented, with ``:derived`` blocks.

Names are written as they are: PDDL is case-insensitive and the reader lowercases, so an exact
round trip needs lowercase names (as every domain the reader produces has); a name that cannot be
one PDDL symbol is a ``ValueError``. Predicate kinds are not written; the reader recomputes them
(``goal`` predicates come back as ``static`` or ``basic``).

Requirements are the domain's own plus the fine-grained ones it uses (``requirements``), so the
output is also accepted by strict readers such as the ``pddl`` library. Everything is built as
nested lists of strings first and laid out by one small pretty-printer: a list that fits on the
rest of the line stays on one line, otherwise its head stays and its items go one per line.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

from ..logic import (
    OBJECT_TYPE,
    TRUE,
    And,
    Atom,
    Domain,
    EffectClause,
    Equals,
    Exists,
    Forall,
    Formula,
    FunctionTerm,
    GroundAtom,
    Imply,
    IsOfType,
    Not,
    Operator,
    Or,
    Problem,
    Term,
    Variable,
    sort_atoms,
)
from ..logic.operators import Cost
from .requirements import domain_needs

SExpr = str | list["SExpr"]
WIDTH = 100


def _fmt_number(x: float) -> str:
    if isinstance(x, bool):
        raise TypeError("a boolean is not a number")
    if isinstance(x, int) or float(x).is_integer():
        return str(int(x))
    return repr(float(x))


def _types_sx(types: tuple[str, ...]) -> SExpr:
    return types[0] if len(types) == 1 else ["either", *types]


def typed_list(items: Sequence[tuple[str, tuple[str, ...]]]) -> list[SExpr]:
    """``a b - t c - (either u v)``; a trailing run of ``object`` stays untyped, elsewhere an
    ``object`` run is written out (an untyped name before ``- t`` would get type ``t``)."""
    out: list[SExpr] = []
    i = 0
    while i < len(items):
        j = i
        while j < len(items) and items[j][1] == items[i][1]:
            j += 1
        out.extend(name for name, _ in items[i:j])
        types = items[i][1]
        if not (j == len(items) and types == (OBJECT_TYPE,)):
            out.extend(["-", _types_sx(types)])
        i = j
    return out


def _vars(vs: Iterable[Variable]) -> list[SExpr]:
    return typed_list([(v.name, v.types) for v in vs])


def _term(t: Term) -> str:
    return t.name


def formula_sx(f: Formula) -> SExpr:
    if isinstance(f, Atom):
        return [f.predicate.name, *(_term(t) for t in f.terms)]
    if isinstance(f, GroundAtom):
        return [f.predicate.name, *(o.name for o in f.objects)]
    if isinstance(f, Equals):
        return ["=", _term(f.left), _term(f.right)]
    if isinstance(f, IsOfType):
        return [f.type_name, _term(f.term)]
    if isinstance(f, Not):
        return ["not", formula_sx(f.body)]
    if isinstance(f, And):
        return ["and", *(formula_sx(p) for p in f.parts)]
    if isinstance(f, Or):
        return ["or", *(formula_sx(p) for p in f.parts)]
    if isinstance(f, Imply):
        return ["imply", formula_sx(f.antecedent), formula_sx(f.consequent)]
    if isinstance(f, Forall):
        return ["forall", _vars(f.variables), formula_sx(f.body)]
    if isinstance(f, Exists):
        return ["exists", _vars(f.variables), formula_sx(f.body)]
    raise TypeError(f"not a formula: {f!r}")


def _fterm(ft: FunctionTerm) -> SExpr:
    return [ft.name, *(_term(t) for t in ft.terms)]


def _clause_sx(e: EffectClause) -> SExpr:
    lits: list[SExpr] = [formula_sx(a) for a in e.add] + [["not", formula_sx(a)] for a in e.delete]
    body: SExpr = lits[0] if len(lits) == 1 else ["and", *lits]
    if e.condition != TRUE:
        body = ["when", formula_sx(e.condition), body]
    if e.variables:
        body = ["forall", _vars(e.variables), body]
    return body


def _cost_sx(cost: Cost) -> SExpr:
    value = _fterm(cost) if isinstance(cost, FunctionTerm) else _fmt_number(cost)
    return ["increase", ["total-cost"], value]


def effect_sx(op: Operator) -> SExpr:
    parts: list[SExpr] = []
    for e in op.effects:
        if not (e.add or e.delete):
            continue
        body = _clause_sx(e)
        # plain literals go straight into the top-level 'and' (they read back as this clause)
        if e.is_unconditional and isinstance(body, list) and body[0] == "and":
            parts.extend(body[1:])
        else:
            parts.append(body)
    if op.cost is not None:
        parts.append(_cost_sx(op.cost))
    return parts[0] if len(parts) == 1 else ["and", *parts]


_TOKEN = re.compile(r"\??[^\s();?]+")


def _token(x: str) -> str:
    """``x`` when it reads back as one symbol; names with spaces, parentheses, ``;`` or an inner
    ``?`` cannot be written (they would read back as something else)."""
    if not _TOKEN.fullmatch(x):
        raise ValueError(f"cannot write {x!r} as a PDDL name")
    return x


def _flat(x: SExpr) -> str:
    if isinstance(x, str):
        return _token(x)
    return "(" + " ".join(_flat(y) for y in x) + ")"


def layout(x: SExpr, indent: int = 0, width: int = WIDTH) -> str:
    """Pretty-print: one line when it fits, else head on the first line and items below. A list
    of symbols only (an atom, a declaration) stays on one line: breaking it helps no reader."""
    flat = _flat(x)
    if isinstance(x, str) or indent + len(flat) <= width or len(x) <= 1 or all(isinstance(y, str) for y in x):
        return flat
    pad = " " * (indent + 2)
    head_n = 1
    # keep short leading symbols with the head: (forall (?x - t), (when, (:action name
    while head_n < len(x) and head_n < 2 and isinstance(x[head_n], str):
        head_n += 1
    if x[0] in ("forall", "exists") and len(x) == 3:
        head_n = 2
    head = " ".join(_flat(y) for y in x[:head_n])
    lines = ["(" + head]
    for y in x[head_n:]:
        lines.append(pad + layout(y, indent + 2, width))
    return "\n".join(lines) + ")"


def _fill(key: str, chunks: list[str], one_per_line: bool = False) -> str:
    """``(key chunk chunk ...)`` on one line, or wrapped like a paragraph under the key."""
    one = "  (" + " ".join([key, *chunks]) + ")"
    if len(one) <= WIDTH:
        return one
    lines = ["  (" + key]
    cur = ""
    for c in chunks:
        if cur and (one_per_line or 4 + len(cur) + 1 + len(c) > WIDTH):
            lines.append("    " + cur)
            cur = c
        else:
            cur = f"{cur} {c}" if cur else c
    if cur:
        lines.append("    " + cur)
    return "\n".join(lines) + ")"


def _typed_chunks(items: Sequence[tuple[str, tuple[str, ...]]], runs: bool = False) -> list[str]:
    """Names for ``_fill``; the last of each run of same-typed names carries ``- type`` (a final
    run of ``object`` stays untyped). With ``runs``, one chunk per run (one run per line)."""
    chunks: list[str] = []
    i = 0
    while i < len(items):
        types = items[i][1]
        j = i
        while j < len(items) and items[j][1] == types:
            j += 1
        names = [_token(name) for name, _ in items[i:j]]
        if not (j == len(items) and types == (OBJECT_TYPE,)):
            names[-1] += " - " + _flat(_types_sx(types))
        chunks.extend([" ".join(names)] if runs else names)
        i = j
    return chunks


def write_domain(domain: Domain) -> str:
    """The domain as PDDL text (ends with a newline)."""
    reqs = sorted(set(domain.requirements) | domain_needs(domain))
    out = [f"(define (domain {_token(domain.name)})"]
    out.append(_fill(":requirements", reqs))
    if domain.types:
        types = [(t.name, t.parents or (OBJECT_TYPE,)) for t in domain.types]
        out.append(_fill(":types", _typed_chunks(types, runs=True), one_per_line=True))
    if domain.constants:
        out.append(_fill(":constants", _typed_chunks([(c.name, c.types) for c in domain.constants])))
    if domain.predicates:
        preds: list[SExpr] = [[p.name, *_vars(p.parameters)] for p in domain.predicates]
        out.append("  (:predicates\n" + "\n".join("    " + layout(p, 4) for p in preds) + ")")
    if domain.functions:
        fns: list[str] = []
        for f in domain.functions:
            fns.append(_flat([f.name, *_vars(f.parameters)]) + " - number")
        out.append(_fill(":functions", fns))
    for ax in domain.axioms:
        head = [ax.predicate.name, *_vars(ax.head_variables)]
        body = layout(formula_sx(ax.body), 4)
        out.append(f"  (:derived {_flat(head)}\n    {body})")
    for op in domain.operators:
        lines = [f"  (:action {_token(op.name)}", f"    :parameters {_flat(_vars(op.parameters))}"]
        if op.precondition != TRUE:
            lines.append("    :precondition " + layout(formula_sx(op.precondition), 18))
        elif any(e.variables for e in op.effects):
            # VAL rejects the domain when an action with a quantified effect has no precondition
            lines.append("    :precondition (and)")
        lines.append("    :effect " + layout(effect_sx(op), 12) + ")")
        out.append("\n".join(lines))
    return "\n".join(out) + ")\n"


def write_problem(problem: Problem, domain: Domain | None = None) -> str:
    """The problem as PDDL text. With ``domain``, the problem is written for that domain: its name
    goes into ``(:domain ...)`` (Fast Downward rejects a mismatch; a learned domain may be named
    differently from the one the problem was first read with). Without, ``problem.domain_name``."""
    domain_name = domain.name if domain is not None else problem.domain_name
    out = [f"(define (problem {_token(problem.name)})", f"  (:domain {_token(domain_name)})"]
    if problem.requirements:
        out.append(_fill(":requirements", list(problem.requirements)))
    if problem.objects:
        out.append(_fill(":objects", _typed_chunks([(o.name, o.types) for o in problem.objects])))
    init: list[SExpr] = [formula_sx(a) for a in sort_atoms(problem.init)]
    init += [["=", _fterm(ft), _fmt_number(v)] for ft, v in problem.numeric_init]
    if init:
        out.append("  (:init\n" + "\n".join("    " + layout(a, 4) for a in init) + ")")
    else:
        out.append("  (:init)")
    out.append("  (:goal " + layout(formula_sx(problem.goal), 9) + ")")
    if problem.metric is not None:
        out.append(f"  (:metric {problem.metric[0]} {_flat(_fterm(problem.metric[1]))})")
    return "\n".join(out) + ")\n"

