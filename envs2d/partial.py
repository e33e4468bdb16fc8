"""The partial PDDL of an environment: written from the env, and checked against it when read.

``partial.pddl`` says again what the env already declares in Python: the types (with parents),
one action per controller with the controller's argument types in order, and the given (goal and
static) predicates. Two sources of the same facts drift apart, so ``check_partial_domain`` compares
them whenever the file is read (``Env.partial_domain``) and reports every disagreement at once, each
located at the element of the file it concerns. ``partial_pddl_text`` writes a file that agrees by
construction (``unipred partial-pddl --domain SPEC``), so a user writes the facts once, in Python.

Positions: the reader's ``Domain`` keeps no positions, so the file is scanned again with
``pddl_io.sexpr.parse_sexprs`` (the reader's own s-expression front end) and each action, predicate
and type is found by name.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from unipred_pddl.errors import InputError
from unipred_pddl.logic import TRUE, Domain, PredicateKind
from unipred_pddl.logic.terms import OBJECT_TYPE

if TYPE_CHECKING:
    from unipred_pddl.pddl_io.sexpr import Expr

    from .base import Env


@dataclass(frozen=True)
class Mismatch:
    """One disagreement between ``partial.pddl`` and the env, at a 1-based line and column."""

    line: int
    column: int
    message: str


class PartialDomainError(InputError, ValueError):
    """``partial.pddl`` does not say what the env declares; ``mismatches`` lists every difference.

    ``str(err)`` has one ``file:line:col: error: ...`` line per mismatch, like the PDDL reader's
    messages, after a header that names the env."""

    def __init__(self, file: str, env_name: str, mismatches: Sequence[Mismatch]) -> None:
        self.file = file
        self.env_name = env_name
        self.mismatches = tuple(mismatches)
        lines = [f"{file}: the partial domain does not match environment {env_name!r} "
                 f"({len(self.mismatches)} mismatch{'es' if len(self.mismatches) != 1 else ''}; "
                 f"`unipred partial-pddl --domain ...` writes one that matches):"]
        lines += [f"{file}:{m.line}:{m.column}: error: {m.message}" for m in self.mismatches]
        super().__init__("\n".join(lines))

    def __str__(self) -> str:
        return str(self.args[0])


class _Locator:
    """Positions of the elements of a domain file, found by name in its s-expressions."""

    def __init__(self, text: str, filename: str) -> None:
        from unipred_pddl.pddl_io.sexpr import SList, Token, parse_sexprs

        self.define: tuple[int, int] = (1, 1)
        self.sections: dict[str, tuple[int, int]] = {}
        self.types: dict[str, tuple[int, int]] = {}
        self.predicates: dict[str, tuple[int, int]] = {}
        self.actions: dict[str, tuple[int, int]] = {}
        self.action_parts: dict[tuple[str, str], tuple[int, int]] = {}
        self.axioms: list[tuple[int, int]] = []
        top = [x for x in parse_sexprs(text, filename) if isinstance(x, SList)]
        define = next((x for x in top if x and x[0] == "define"), None)
        if define is None:
            return
        self.define = _at(define)
        for section in define[1:]:
            if not isinstance(section, SList) or not section or not isinstance(section[0], Token):
                continue
            key = str(section[0])
            self.sections.setdefault(key, _at(section))
            if key == ":types":
                for tok in section[1:]:
                    if isinstance(tok, Token) and tok != "-":
                        self.types.setdefault(str(tok), _at(tok))
            elif key == ":predicates":
                for pred in section[1:]:
                    if isinstance(pred, SList) and pred and isinstance(pred[0], Token):
                        self.predicates.setdefault(str(pred[0]), _at(pred))
            elif key == ":action" and len(section) > 1 and isinstance(section[1], Token):
                name = str(section[1])
                self.actions.setdefault(name, _at(section))
                for i, item in enumerate(section[:-1]):
                    if isinstance(item, Token) and item in (":parameters", ":precondition", ":effect"):
                        self.action_parts.setdefault((name, str(item)), _at(section[i + 1]))
            elif key == ":derived":
                self.axioms.append(_at(section))

    def section(self, key: str) -> tuple[int, int]:
        return self.sections.get(key, self.define)


def _at(x: Expr) -> tuple[int, int]:
    return x.line, x.column


def _types_text(types: Iterable[str]) -> str:
    ts = tuple(types)
    return ts[0] if len(ts) == 1 else f"(either {' '.join(ts)})"


def check_partial_domain(env: Env, domain: Domain, path: Path | str) -> None:
    """Raise ``PartialDomainError`` unless ``domain`` (read from ``path``) declares exactly the env's
    types and parents, one action per controller with its argument types in order and an empty
    precondition and effect, the given predicates with their argument types, and nothing else (no
    dynamic predicate, no axiom)."""
    path = Path(path)
    loc = _Locator(path.read_text(encoding="utf-8", errors="replace"), str(path))
    found: list[Mismatch] = []

    def add(where: tuple[int, int], message: str) -> None:
        found.append(Mismatch(where[0], where[1], message))

    # types: names and parents (``object`` is the implicit root on both sides)
    env_types = {t.name: tuple(t.parents) for t in env.types if t.name != OBJECT_TYPE}
    pddl_types = {t.name: tuple(t.parents) for t in domain.types if t.name != OBJECT_TYPE}
    for name, parents in env_types.items():
        if name not in pddl_types:
            add(loc.section(":types"), f"type {name!r} of the environment is not declared in :types")
        elif set(pddl_types[name]) != set(parents):
            add(loc.types.get(name, loc.section(":types")),
                f"type {name!r} has parent {_types_text(pddl_types[name])} here, "
                f"the environment says {_types_text(parents)}")
    for name in pddl_types:
        if name not in env_types:
            add(loc.types.get(name, loc.section(":types")), f"type {name!r} is not a type of the environment "
                f"(its types: {', '.join(env_types) or 'none'})")

    # predicates: exactly the given ones, with their argument types
    given = {p.name: p for p in env.given_predicates}
    declared = {p.name: p for p in domain.predicates if p.kind is not PredicateKind.DERIVED}
    for name, p in given.items():
        if name not in declared:
            add(loc.section(":predicates"), f"given predicate {name!r} ({p.kind.value} in the environment) "
                "is not declared in :predicates")
            continue
        q = declared[name]
        where = loc.predicates.get(name, loc.section(":predicates"))
        if q.arity != p.arity:
            add(where, f"predicate {name!r} takes {q.arity} argument(s) here, the environment's takes {p.arity}")
        elif q.types != p.types:
            add(where, f"predicate {name!r} has argument types ({', '.join(map(_types_text, q.types))}) here, "
                f"the environment's has ({', '.join(map(_types_text, p.types))})")
    for name in declared:
        if name not in given:
            add(loc.predicates.get(name, loc.section(":predicates")),
                f"predicate {name!r} is not a given predicate of the environment (given: "
                f"{', '.join(given) or 'none'}); a partial domain declares no dynamic predicate, learning "
                "invents those")
    for where in loc.axioms or ([loc.define] if domain.axioms else []):
        add(where, "a partial domain has no :derived axiom; learning invents derived predicates")

    # actions: one per controller, parameter types in the controller's order, nothing else
    controllers = {c.name: c for c in env.controllers}
    operators = {o.name: o for o in domain.operators}
    for name, c in controllers.items():
        if name not in operators:
            add(loc.define, f"controller {name!r} ({', '.join(c.arg_types)}) has no :action")
            continue
        o = operators[name]
        have = tuple(v.types for v in o.parameters)
        want = tuple((t,) for t in c.arg_types)
        if have != want:
            add(loc.action_parts.get((name, ":parameters"), loc.actions.get(name, loc.define)),
                f"action {name!r} has parameters of types ({', '.join(map(_types_text, have))}), controller "
                f"{name!r} takes ({', '.join(c.arg_types)}) in that order")
        if o.precondition != TRUE:
            add(loc.action_parts.get((name, ":precondition"), loc.actions.get(name, loc.define)),
                f"action {name!r} has a precondition; a partial domain leaves it empty, (and)")
        if o.effects:
            add(loc.action_parts.get((name, ":effect"), loc.actions.get(name, loc.define)),
                f"action {name!r} has an effect; a partial domain leaves it empty, (and)")
    for name in operators:
        if name not in controllers:
            add(loc.actions.get(name, loc.define), f"action {name!r} is not a controller of the environment "
                f"(controllers: {', '.join(controllers) or 'none'})")
    if found:
        found.sort(key=lambda m: (m.line, m.column))
        raise PartialDomainError(str(path), env.name, found)


def partial_pddl_text(env: Env) -> str:
    """A ``partial.pddl`` for ``env`` that ``check_partial_domain`` accepts: its types, given
    predicates (commented goal or static) and one empty action per controller."""
    by_parents: dict[tuple[str, ...], list[str]] = {}
    for t in env.types:
        if t.name != OBJECT_TYPE:
            by_parents.setdefault(tuple(t.parents) or (OBJECT_TYPE,), []).append(t.name)
    types = " ".join(f"{' '.join(names)} - {_types_text(parents)}" for parents, names in by_parents.items())
    lines = [f"; {env.name}, partial domain: what learning is given. Types, the goal and static predicates",
             "; (each with a classifier in the environment) and every controller as an action with typed",
             "; parameters; no dynamic predicate, no precondition, no effect: learning invents those.",
             f"(define (domain {env.name})",
             "  (:requirements :strips :typing)",
             f"  (:types {types})",
             "  (:predicates"]
    kind = None
    for p in env.given_predicates:  # in the env's order, each run of one kind under a comment
        if p.kind is not kind:
            kind = p.kind
            lines.append(f"    ; {kind.value} predicate (given, with a classifier)")
        lines.append(f"    ({p.name}{_parameters([v.types for v in p.parameters])})")
    lines[-1] += ")"  # closes :predicates (an empty one too)
    for c in env.controllers:
        lines += ["", f"  (:action {c.name}", f"    :parameters ({_parameters([(t,) for t in c.arg_types]).strip()})",
                  "    :precondition (and)", "    :effect (and))"]
    lines[-1] += ")"
    return "\n".join(lines) + "\n"


def _parameters(types: Sequence[tuple[str, ...]]) -> str:
    """`` ?r - robot ?c1 - cube ?c2 - cube``: variables named by their type's first letter, numbered
    where two would clash."""
    stems = [(ts[0][:1] if ts and ts[0][:1].isalpha() else "x") for ts in types]
    out = []
    for i, (stem, ts) in enumerate(zip(stems, types, strict=True)):
        name = f"?{stem}{stems[:i + 1].count(stem)}" if stems.count(stem) > 1 else f"?{stem}"
        out.append(f" {name} - {_types_text(ts)}")
    return "".join(out)


__all__ = ["Mismatch", "PartialDomainError", "check_partial_domain", "partial_pddl_text"]
