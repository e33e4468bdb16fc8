"""Finding, repairing and validating PDDL in free LLM text; turning it into effect hypotheses.

An answer may wrap the PDDL in prose or markdown fences, hold several domains, be cut off, shout
in upper case, or be wrong. This module reads it with the PDDL front end of ``pddl_io``:

1. **finds** the ``(define (domain ...))`` forms (PDDL completion) or the ``(:pattern ...)`` forms
   (per-predicate answers): ``pddl_io.sexpr.scan_lenient`` scans the fenced blocks (or, when
   they hold none, the whole text) and the forms are picked out of the s-expressions wherever
   they stand, so prose in parentheses around them does not matter. Positions are those of the
   answer, so messages say where (line and column in the answer);
2. **repairs only what is safe** (the lenient scan): closing parentheses missing at the end of a
   cut-off answer (after dropping the half-written last element, which would otherwise read as a
   wrong one) and letter case (PDDL is case-insensitive; everything is read lower-case);
3. **bounds the work**: scanning and every walk over a form here are iterative, and a form nested
   deeper than ``MAX_DEPTH`` levels is an ``ExtractError`` before any reader looks inside it;
4. **translates and validates** with pddl_io's readers (typed lists, atoms with their arity and
   variable checks) against the partial domain: types and actions (names, parameter types)
   unchanged, new predicates declared with known types, arities respected, effect atoms only over
   the action's parameters. Problems local to one predicate drop that predicate (with the reason);
   changed types or actions reject the whole answer;
5. **converts** what survives into ``EffectHypothesis`` objects (add / delete per action with the
   argument mapping). ``(forall (?o - T) (not (p ... ?o ...)))`` next to ``(p ... ?t ...)`` in
   one action (the same atom but for ``?o``) is the exclusive add of ``effects``. The completed
   domain (the partial one plus the salvaged predicates and effects) is built as ``logic`` objects
   and written by ``pddl_io.write_domain``.

LLM text is only ever parsed, never executed. Every rejection carries a reason for the run log.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from unipred_pddl.errors import InputError
from unipred_pddl.llm.prompts import ActionView, PromptDomain
from unipred_pddl.logic import (
    OBJECT_TYPE,
    TRUE,
    Atom,
    Domain,
    EffectClause,
    Operator,
    Predicate,
    PredicateKind,
    Type,
    TypeHierarchy,
    Variable,
)
from unipred_pddl.pddl_io import PDDLError, write_domain
from unipred_pddl.pddl_io.reader import MAX_DEPTH
from unipred_pddl.pddl_io.sexpr import Expr, LenientScan, SList, Token, scan_lenient
from unipred_pddl.pddl_io.translate_base import Reader, rest_of
from unipred_pddl.pddl_io.translate_formulas import Formulas

from ..effects import ControllerEffect, EffectHypothesis, EffectKind

MAX_VARIANTS = 4  # hypotheses from one predicate whose action lists it more than once
ANSWER = "answer"  # how located errors name the text they are about
_RESERVED = frozenset({"and", "or", "not", "imply", "exists", "forall", "=", "when", "either"})
_IGNORED_EFFECTS = frozenset({"forall", "when", "increase", "decrease", "assign", "scale-up", "scale-down"})


class ExtractError(InputError, ValueError):
    """The answer (or one form of it) cannot be used at all; the message says why and where."""


@dataclass(frozen=True)
class Block:
    """One ``(head ...)`` form of the answer, after the safe repairs."""

    form: SList = field(repr=False, compare=False)  # may nest deeply: never printed or compared recursively
    text: str  # the form as written, lower case
    offset: int  # character offset of its "(" in the answer
    repairs: tuple[str, ...] = ()

    def checked_form(self) -> SList:
        """The form, unless it nests deeper than the readers go (checked without recursion)."""
        todo = [(self.form, 1)]
        while todo:
            x, depth = todo.pop()
            if depth > MAX_DEPTH:
                raise ExtractError(f"the form at line {self.form.line}, column {self.form.column} of the answer "
                                   f"nests deeper than {MAX_DEPTH} levels (at line {x.line}, column {x.column}); "
                                   "it is not read")
            todo.extend((y, depth + 1) for y in x if isinstance(y, SList))
        return self.form


@dataclass(frozen=True)
class NamedHypothesis:
    name: str  # the predicate name the model gave (shown names, lower case)
    hypothesis: EffectHypothesis


@dataclass
class ParseResult:
    """What one answer gave: hypotheses, per-predicate problems, or a whole-answer rejection."""

    hypotheses: list[NamedHypothesis] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)  # reasons for dropped parts
    notes: list[str] = field(default_factory=list)  # harmless remarks (ignored preconditions, ...)
    repairs: list[str] = field(default_factory=list)
    rejected: str | None = None  # why nothing of the answer could be used
    pddl: str | None = None  # the validated completed domain (completions only)

    @property
    def ok(self) -> bool:
        return self.rejected is None and bool(self.hypotheses)

    def reason(self) -> str:
        if self.rejected:
            return self.rejected
        if not self.hypotheses:
            return "no usable predicate: " + ("; ".join(self.problems) or "the answer declares none")
        return "; ".join(self.problems)

    def to_json(self) -> dict[str, object]:
        return {"hypotheses": [{"name": n.name, **n.hypothesis.to_json()} for n in self.hypotheses],
                "problems": self.problems, "notes": self.notes, "repairs": self.repairs,
                "rejected": self.rejected}


# -- 1-2. finding and repairing -------------------------------------------------------------------

_FENCE = re.compile(r"```[^\n`]*\n(.*?)(?:```|\Z)", re.S)
_NOT_NEWLINE = re.compile(r"[^\n]")


class _Answer:
    """The answer's text, to show the parts of it that messages are about."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.line_starts = [0, *(m.end() for m in re.finditer("\n", text))]

    def offset(self, line: int, column: int) -> int:
        if line > len(self.line_starts):
            return len(self.text)
        return min(self.line_starts[line - 1] + column - 1, len(self.text))

    def show(self, x: Expr | None, limit: int = 60) -> str:
        """``x`` as written (whitespace squeezed, lower case, shortened)."""
        if x is None:
            return ""
        if isinstance(x, SList):
            start = self.offset(x.line, x.column)
            s = " ".join(self.text[start:self.offset(x.end_line, x.end_column) + 1].split()).lower()
        else:
            s = str(x)
        return s if len(s) <= limit else s[:limit - 3] + "..."


def find_blocks(answer: str, head: str) -> list[Block]:
    """Every ``(head ...)`` form of the answer (``head`` like ``define`` or ``:pattern``), from the
    fenced code blocks when they hold any, else from the whole text. A fenced block is scanned as
    the answer with everything before it blanked out, so positions stay those of the answer."""
    src = _Answer(answer)
    fenced = [_NOT_NEWLINE.sub(" ", answer[:m.start(1)]) + m.group(1) for m in _FENCE.finditer(answer)]
    for texts in (fenced, [answer]):
        out = [b for t in texts for b in _blocks_in(t, head.lower(), src)]
        if out:
            return out
    return []


def _blocks_in(text: str, head: str, src: _Answer) -> list[Block]:
    scan = scan_lenient(text, ANSWER)
    kept = len(text) - len(scan.dropped)  # where the text read ends
    out: list[Block] = []
    for form in _forms_headed(scan.exprs, head):
        start = src.offset(form.line, form.column)
        end = kept if scan.closed_at_end(form) else src.offset(form.end_line, form.end_column) + 1
        written = text[start:end]
        repairs = _repairs(form, scan)
        if written != written.lower():
            repairs += ("read in lower case",)
        out.append(Block(form, written.lower(), start, repairs))
    return out


def _forms_headed(exprs: Sequence[Expr], head: str) -> list[SList]:
    """The lists that start with ``head``, in text order, at any depth (not those inside a found one)."""
    out: list[SList] = []
    todo = [x for x in reversed(exprs) if isinstance(x, SList)]
    while todo:
        x = todo.pop()
        if x and isinstance(x[0], Token) and x[0] == head:
            out.append(x)
        else:
            todo.extend(y for y in reversed(x) if isinstance(y, SList))
    return out


def _repairs(form: SList, scan: LenientScan) -> tuple[str, ...]:
    """What the lenient scan did to ``form``: the dropped cut-off tail and the closing parentheses added."""
    if not scan.closed_at_end(form):
        return ()
    out: list[str] = []
    if scan.dropped_at is not None and scan.dropped_at > (form.line, form.column):
        out.append(f"dropped the cut-off tail {' '.join(scan.dropped.split())[:50]!r}")
    added = 0
    x: Expr | None = form
    while isinstance(x, SList) and scan.closed_at_end(x):  # the lists left open end in each other's last item
        added += 1
        x = x[-1] if x else None
    out.append(f"added {added} closing parenthes{'is' if added == 1 else 'es'} at the end (the answer was cut off)")
    return tuple(out)


# -- 3-4. reading against the partial domain -----------------------------------------------------

def _head(x: Expr | None) -> str:
    return str(x[0]) if isinstance(x, SList) and x and isinstance(x[0], Token) else ""


def _fmt(names: Iterable[str]) -> str:
    return ", ".join(sorted(names)) or "none"


@dataclass(frozen=True)
class _Literal:
    """An effect literal: ``(p ...)``, ``(not (p ...))`` or ``(forall (?o - t) (not (p ...)))``."""

    positive: bool
    node: SList  # the atom as written
    forall: Variable | None = None  # the atom is deleted for every value of this variable
    atom: Atom | None = None  # once translated


class _Reading:
    """One answer read against the partial domain with pddl_io's readers; collects problems and notes."""

    def __init__(self, dom: PromptDomain, origin: str, src: _Answer, res: ParseResult) -> None:
        self.dom, self.origin, self.src, self.res = dom, origin, src, res
        self.reader = Reader(ANSWER)
        self.types = set(dom.type_names)
        self.terms = Formulas(self.reader, {}, self.types | {OBJECT_TYPE}, {}, str)
        self.hierarchy = TypeHierarchy([Type(t, (p,) if p else (OBJECT_TYPE,)) for t, p in dom.types])
        parents = {p for _, p in dom.types}
        self.concrete = {t for t in self.types if t not in parents}

    @staticmethod
    def located(e: PDDLError) -> str:
        return f"{e.message} (line {e.line}, column {e.column})"

    @staticmethod
    def at(x: Expr) -> str:
        return f"line {x.line}, column {x.column}"

    def variables(self, x: Expr | None, what: str, within: SList) -> tuple[Variable, ...]:
        """A typed variable list (``?a ?b - t ?c``), by pddl_io's typed-list reader; raises ``PDDLError``."""
        return self.reader.variables(self.reader.slist(x, what, within), str)

    def compatible(self, arg_type: str, param_type: str) -> bool:
        return self.hierarchy.is_subtype(arg_type, param_type) or self.hierarchy.is_subtype(param_type, arg_type)

    def declare(self, name: str, node: SList, params: tuple[Variable, ...]) -> Predicate | None:
        """The new predicate ``name``, if its declaration can be used (else the problem is recorded)."""
        where = f"predicate {name} ({self.at(node)})"
        several = [v.name for v in params if len(v.types) != 1]
        unknown = sorted({t for v in params for t in v.types if t not in self.types and t != OBJECT_TYPE})
        if name in _RESERVED:
            self.res.problems.append(f"{where}: {name!r} cannot be declared as a predicate")
        elif several:
            self.res.problems.append(f"{where}: parameter{'s' if len(several) > 1 else ''} {', '.join(several)} "
                                     "with several types; give each one type of the domain")
        elif unknown:
            self.res.problems.append(f"predicate {name}: unknown type{'s' if len(unknown) > 1 else ''} "
                                     f"{', '.join(unknown)} (the domain's types: {', '.join(self.dom.type_names)}; "
                                     f"{self.at(node)})")
        elif not params:
            self.res.problems.append(f"{where}: no parameters (a nullary predicate has no objects to classify)")
        else:
            return Predicate(name, params)
        return None

    def literals(self, effect: Expr | None, where: str) -> list[_Literal]:
        """The plain literals of an effect, in text order; conditional, numeric and other quantified
        parts are not effect vectors of this method and are skipped with a note."""
        out: list[_Literal] = []
        todo = [effect]
        while todo:
            x = todo.pop()
            if not isinstance(x, SList) or not x:
                continue
            h = _head(x)
            if h == "and":
                todo.extend(reversed(x[1:]))
            elif h == "not" and len(x) == 2 and isinstance(x[1], SList):
                out.append(_Literal(False, x[1]))
            elif h == "forall" and (quantified := self._forall_delete(x)) is not None:
                out.append(_Literal(False, quantified[1], quantified[0]))
            elif h in _IGNORED_EFFECTS:
                self.res.notes.append(f"{where}: {h} effect {self.src.show(x)} ignored (only plain add/delete "
                                      "effects are used)")
            else:
                out.append(_Literal(True, x))
        return out

    def _forall_delete(self, x: SList) -> tuple[Variable, SList] | None:
        """``?o`` and ``(p ...)`` of ``(forall (?o - t) (not (p ...)))``, the delete half of an exclusive add."""
        body = x[2] if len(x) == 3 else None
        atom = body[1] if isinstance(body, SList) and _head(body) == "not" and len(body) == 2 else None
        if not isinstance(atom, SList):
            return None
        try:
            vs = self.variables(x[1], "a variable list '(?x - type)'", x)
        except PDDLError:
            return None
        return (vs[0], atom) if len(vs) == 1 else None

    def translate(self, lit: _Literal, pred: Predicate, scope: dict[str, Variable], act: str) -> _Literal | None:
        """``lit`` with its atom over ``scope`` (the action's parameters under the names the answer
        uses), by pddl_io's atom reader; ``None`` when the predicate cannot be used (problem recorded)."""
        node = lit.node
        if len(node) - 1 != pred.arity:
            self.res.problems.append(f"predicate {pred.name}: wrong arity in {act}: {self.src.show(node)} "
                                     f"({self.at(node)}) has {len(node) - 1} argument(s), the predicate is "
                                     f"declared with {pred.arity}")
            return None
        if lit.forall is not None:
            scope = {**scope, lit.forall.name: lit.forall}
        try:
            terms = self.terms.atom_args(node, pred, scope)
        except PDDLError as e:
            self.res.problems.append(f"predicate {pred.name}: {self.src.show(node)} in {act}: {self.located(e)}")
            return None
        return _Literal(lit.positive, node, lit.forall, Atom(pred, terms))

    def check_arities(self, f: Expr | None, arities: dict[str, int], where: str) -> list[str]:
        """Predicates used with a wrong arity in ``f`` (problems recorded). Preconditions are not
        used, but a wrong arity there marks the predicate as misunderstood."""
        wrong: list[str] = []
        todo = [f]
        while todo:
            x = todo.pop()
            if not isinstance(x, SList) or not x:
                continue
            h = _head(x)
            if h in arities:
                if len(x) - 1 != arities[h]:
                    self.res.problems.append(f"predicate {h}: wrong arity in {where}: {self.src.show(x)} "
                                             f"({self.at(x)}) has {len(x) - 1} argument(s), declared with "
                                             f"{arities[h]}")
                    wrong.append(h)
            else:
                todo.extend(reversed(x[1:]))
        return wrong

    def build(self, pred: Predicate, effects: dict[str, list[_Literal]]) -> list[NamedHypothesis]:
        """Hypotheses of one predicate from its translated effect literals per shown action name."""
        name = pred.name
        declared = [v.types[0] for v in pred.parameters]
        per_action: dict[str, list[ControllerEffect]] = {}
        arg_types: dict[int, set[str]] = {}
        for act_name, lits in effects.items():
            act = self.dom.action_named(act_name)
            assert act is not None
            options: list[ControllerEffect] = []
            foralls = [lit for lit in lits if lit.forall is not None]
            paired: set[int] = set()
            for lit in lits:
                if lit.forall is not None or lit.atom is None:
                    continue
                idx = [act.params.index(t.name) for t in lit.atom.terms]  # terms are the action's parameters
                if len(set(idx)) != len(idx):
                    self.res.notes.append(f"{act_name}: {self.src.show(lit.node)} repeats an argument; effect skipped")
                    continue
                for j, i in enumerate(idx):
                    if not self.compatible(act.types[i], declared[j]):
                        self.res.problems.append(
                            f"predicate {name}: in {act_name}, {act.params[i]} has type {act.types[i]} but parameter "
                            f"{j + 1} of {name} has type {declared[j]} ({self.at(lit.node)})")
                        return []
                    arg_types.setdefault(j, set()).add(act.types[i])
                excl = None
                for fi, fa in enumerate(foralls if lit.positive else ()):
                    excl = _exclusive_position(fa, lit.atom)
                    if excl is not None:
                        paired.add(fi)
                        break
                ce = ControllerEffect(act.original, EffectKind.ADD if lit.positive else EffectKind.DELETE,
                                      tuple(idx), excl)
                if ce not in options:
                    options.append(ce)
            for fi, fa in enumerate(foralls):
                if fi not in paired:
                    assert fa.forall is not None
                    self.res.notes.append(f"{act_name}: forall delete of {self.src.show(fa.node)} over "
                                          f"{fa.forall.name} ignored (only next to the add of the same atom but "
                                          "for that variable is it an effect)")
            if options:
                per_action[act.original] = options
        # narrow abstract parameter types to the one concrete type the effects bind them to
        types = list(declared)
        for j, t in enumerate(types):
            if t in self.concrete:
                continue
            bound = arg_types.get(j, set())
            if len(bound) == 1 and next(iter(bound)) in self.concrete:
                self.res.notes.append(f"predicate {name}: parameter {j + 1} type {t} read as {next(iter(bound))}")
                types[j] = next(iter(bound))
            else:
                self.res.problems.append(f"predicate {name}: parameter {j + 1} has type {t}, which covers several "
                                         f"types; use one of {', '.join(sorted(self.concrete))}")
                return []
        if not per_action:
            self.res.problems.append(f"predicate {name}: no action adds or deletes it (nothing to learn from)")
            return []
        multi = {a: o for a, o in per_action.items() if len(o) > 1}
        if multi:
            self.res.notes.append(f"predicate {name}: listed more than once in the effect of "
                                  f"{', '.join(self.dom.action_shown(a).name for a in sorted(multi))}; one hypothesis "
                                  "per choice (a predicate appears at most once in an operator's effects)")
        out: list[NamedHypothesis] = []
        for combo in itertools.islice(itertools.product(*per_action.values()), MAX_VARIANTS):
            h = EffectHypothesis(tuple(types), tuple(combo), None, self.origin)
            if all(h.key != o.hypothesis.key for o in out):
                out.append(NamedHypothesis(name, h))
        return out


def _exclusive_position(forall_delete: _Literal, add: Atom) -> int | None:
    """The position of the forall variable when the deleted atom equals ``add`` everywhere else."""
    assert forall_delete.atom is not None
    terms = forall_delete.atom.terms
    at = [j for j, t in enumerate(terms) if t is forall_delete.forall]
    if forall_delete.atom.predicate != add.predicate or len(at) != 1:
        return None
    j = at[0]
    return j if all(a == b for i, (a, b) in enumerate(zip(terms, add.terms, strict=True)) if i != j) else None


def _parameters(act: ActionView) -> dict[str, Variable]:
    return {p: Variable(p, (t,)) for p, t in zip(act.params, act.types, strict=True)}


# -- completions -----------------------------------------------------------------------------------

def _nothing_found(what: str, answer: str) -> str:
    """The rejection reason of an answer without the expected form: its size and how it starts."""
    return f"{what} in the answer ({len(answer)} characters{': ' + repr(answer[:60]) if answer.strip() else ', empty'})"


def parse_completion(answer: str, dom: PromptDomain, origin: str = "llm:completion") -> ParseResult:
    """Hypotheses from a completed domain in ``answer`` (see the module docstring)."""
    res = ParseResult()
    blocks = find_blocks(answer, "define")
    if not blocks:
        res.rejected = _nothing_found("no (define (domain ...)) block", answer)
        return res
    src = _Answer(answer)
    last_error = ""
    for block in reversed(blocks):  # the last complete block is the model's final word
        out = ParseResult(repairs=list(block.repairs))
        try:
            _Completion(dom, origin, src, out).read(block.checked_form())
        except ExtractError as e:
            last_error = str(e)
            continue
        if out.rejected is None and out.hypotheses:
            out.pddl = completed_domain_pddl(dom, [(n.name, n.hypothesis) for n in out.hypotheses])
        return out
    res.rejected = last_error
    return res


class _Completion(_Reading):
    """One ``(define ...)`` form read into ``res``: the declarations first, then each action's effects."""

    def __init__(self, dom: PromptDomain, origin: str, src: _Answer, res: ParseResult) -> None:
        super().__init__(dom, origin, src, res)
        self.given = {p.name: p for p in dom.predicates}
        self.new: dict[str, Predicate] = {}
        self.dropped: set[str] = set()  # declared, but unusable (the reason is already recorded)
        self.effects: dict[str, dict[str, list[_Literal]]] = {}
        self.undeclared: dict[str, tuple[str, SList]] = {}  # predicate -> (action, first use)

    def read(self, define: SList) -> None:
        """Raises ``ExtractError`` when the form cannot be read at all."""
        res, show = self.res, self.src.show
        actions: dict[str, SList] = {}
        for part in define[1:]:
            h = _head(part)
            if not isinstance(part, SList):
                res.notes.append(f"unknown part {show(part)} ignored")
            elif h in ("domain", ":requirements", ":functions"):
                continue
            elif h == ":constants":
                if len(part) > 1:
                    res.notes.append("constants ignored (effects use only action parameters)")
            elif h == ":types":
                if not self.types_kept(part):
                    return
            elif h == ":predicates":
                for decl in part[1:]:
                    self.predicate(decl)
            elif h == ":action":
                if len(part) < 2 or not isinstance(part[1], Token):
                    res.problems.append(f"unreadable action {show(part)} ({self.at(part)})")
                    continue
                actions[str(part[1])] = part
            elif h == ":derived":
                res.notes.append(f"derived predicate {show(part)} ignored (derived forms are found by selection)")
            else:
                res.notes.append(f"unknown part {show(part)} ignored")
        shown = {a.name: a for a in self.dom.actions}
        unknown = sorted(set(actions) - set(shown))
        if unknown:
            res.rejected = f"the actions were changed: unknown action(s) {_fmt(unknown)} (the domain's: {_fmt(shown)})"
            return
        missing = sorted(set(shown) - set(actions))
        if missing:
            res.notes.append(f"action(s) {_fmt(missing)} missing from the answer: read as having no effect")
        for name, form in actions.items():
            if not self.action(shown[name], form):
                return
        for pname, (aname, node) in sorted(self.undeclared.items()):
            res.problems.append(f"predicate {pname} (used in {aname}, {self.at(node)}) is not declared in "
                                ":predicates with types")
        for name, pred in self.new.items():
            res.hypotheses += self.build(pred, self.effects.get(name, {}))

    def types_kept(self, part: SList) -> bool:
        """Whether ``(:types ...)`` declares the partial domain's types (else the answer is rejected)."""
        try:
            got = {(n, ts) for _, n, ts in self.reader.typed_list(
                part[1:], "a type name", part, str, lambda x, within: self.reader.name(x, "a type name", within))}
        except PDDLError as e:
            raise ExtractError(f"unreadable :types: {self.located(e)}") from None
        want = {(n, (p or OBJECT_TYPE,)) for n, p in self.dom.types}
        if got != want:
            added = sorted(n for n, _ in got - want)
            removed = sorted(n for n, _ in want - got)
            self.res.rejected = (f"the types were changed (declared {_fmt(added)} differently or newly, "
                                 f"{_fmt(removed)} missing or re-parented); the partial domain's types must stay")
        return got == want

    def predicate(self, decl: Expr) -> None:
        """One declaration of ``(:predicates ...)``: a new predicate, or a given one (kept as given)."""
        if not isinstance(decl, SList) or not isinstance(decl[0] if decl else None, Token):
            self.res.problems.append(f"unreadable predicate declaration {self.src.show(decl)} ({self.at(decl)})")
            return
        name = str(decl[0])
        try:
            params = self.reader.variables(rest_of(decl), str)
        except PDDLError as e:
            self.res.problems.append(f"predicate {name}: {self.located(e)}")
            return
        g = self.given.get(name)
        if g is not None:
            if tuple(v.types for v in params) != tuple((t,) for t in g.types):
                self.res.problems.append(f"given predicate {name} redeclared with types "
                                         f"{[' '.join(v.types) for v in params]} (kept as {list(g.types)})")
            return
        pred = self.declare(name, decl, params)
        if pred is not None:
            self.new[name] = pred
        else:
            self.dropped.add(name)

    def action(self, act: ActionView, form: SList) -> bool:
        """Collect the effect literals of one action; ``False`` when its parameters were changed (rejected)."""
        res = self.res
        try:
            fields = self.reader.keyed_fields(form, (":parameters", ":precondition", ":effect"), form, 2)
        except PDDLError as e:
            res.problems.append(f"action {act.name}: {self.located(e)}; its effect is not used")
            return True
        scope = _parameters(act)
        if ":parameters" in fields:
            try:
                params = self.variables(fields[":parameters"][1], "a parameter list '(?x - type ...)'", form)
            except PDDLError as e:
                res.rejected = f"action {act.name}: unreadable parameters: {self.located(e)}"
                return False
            if tuple(v.types for v in params) != tuple((t,) for t in act.types):
                written = " ".join(f"{v.name} - {'|'.join(v.types)}" for v in params)
                kept = " ".join(f"{n} - {t}" for n, t in zip(act.params, act.types, strict=True))
                res.rejected = (f"the parameters of action {act.name} were changed to ({written}); "
                                f"they must stay ({kept})")
                return False
            shown_vars = list(scope.values())
            scope = {v.name: shown_vars[i] for i, v in enumerate(params)}  # the answer's names for them
        if ":precondition" in fields:
            arities = {n: p.arity for n, p in self.new.items()} | {n: len(g.types) for n, g in self.given.items()}
            for wrong in self.check_arities(fields[":precondition"][1], arities, f"{act.name} precondition"):
                if self.new.pop(wrong, None) is not None:
                    self.dropped.add(wrong)
        for lit in self.literals(fields[":effect"][1], act.name) if ":effect" in fields else ():
            if not isinstance(lit.node[0], Token):
                res.problems.append(f"{act.name}: unreadable effect {self.src.show(lit.node)} ({self.at(lit.node)})")
                continue
            pname = str(lit.node[0])
            pred = self.new.get(pname)
            if pname in self.given or pname in self.dropped:
                continue  # given predicates have observed truth values; their effects are learned
            if pred is None:
                self.undeclared.setdefault(pname, (act.name, lit.node))
            elif (done := self.translate(lit, pred, scope, act.name)) is None:
                del self.new[pname]
                self.dropped.add(pname)
            else:
                self.effects.setdefault(pname, {}).setdefault(act.name, []).append(done)
        return True


# -- the completed domain as logic objects -------------------------------------------------------

def completed_domain(dom: PromptDomain, preds: Sequence[tuple[str, EffectHypothesis]]) -> Domain:
    """The shown partial domain with hypotheses as predicates and effects (one variant per name;
    later variants get ``-2``, ``-3`` suffixes). An exclusive add is written as the add next to
    ``(forall (?o - T) (not ...))`` over the exclusive position."""
    counts: dict[str, int] = {}
    new: list[tuple[Predicate, EffectHypothesis]] = []
    for n, h in preds:
        counts[n] = counts.get(n, 0) + 1
        name = n if counts[n] == 1 else f"{n}-{counts[n]}"
        new.append((Predicate(name, tuple(Variable(f"?v{i}", (t,)) for i, t in enumerate(h.types))), h))
    given = [Predicate(p.name, tuple(Variable(v, (t,)) for v, t in zip(p.params, p.types, strict=True)),
                       PredicateKind.GOAL if p.kind == "goal" else PredicateKind.STATIC) for p in dom.predicates]
    operators: list[Operator] = []
    for a in dom.actions:
        params = tuple(_parameters(a).values())
        add: list[Atom] = []
        delete: list[Atom] = []
        quantified: list[EffectClause] = []
        for pred, h in new:
            e = h.effect_of(a.original)
            if e is None:
                continue
            terms = tuple(params[i] for i in e.arg_map)
            (add if e.kind > 0 else delete).append(Atom(pred, terms))
            if e.exclusive is not None:
                other = _fresh_variable({v.name for v in params}, h.types[e.exclusive])
                others = (*terms[:e.exclusive], other, *terms[e.exclusive + 1:])
                quantified.append(EffectClause(delete=(Atom(pred, others),), variables=(other,)))
        plain = (EffectClause(tuple(add), tuple(delete)),) if add or delete else ()
        operators.append(Operator(a.name, params, TRUE, (*plain, *quantified)))
    types = tuple(Type(t, (p or OBJECT_TYPE,)) for t, p in dom.types)
    return Domain(dom.name, (":strips", ":typing"), types, (), (*given, *(p for p, _ in new)), (), tuple(operators))


def completed_domain_pddl(dom: PromptDomain, preds: Sequence[tuple[str, EffectHypothesis]]) -> str:
    """``completed_domain`` as PDDL text, by ``pddl_io.write_domain``."""
    return write_domain(completed_domain(dom, preds))


def _fresh_variable(taken: set[str], type_name: str) -> Variable:
    name, k = "?o", 0
    while name in taken:
        k += 1
        name = f"?o{k}"
    return Variable(name, (type_name,))


# -- per-predicate patterns ------------------------------------------------------------------------

def parse_patterns(answer: str, dom: PromptDomain, origin: str = "llm:pattern") -> ParseResult:
    """Hypotheses from ``(:pattern (NAME ?p - t ...) (ACTION literal) ...)`` forms in ``answer``."""
    res = ParseResult()
    blocks = find_blocks(answer, ":pattern")
    if not blocks:
        res.rejected = _nothing_found("no (:pattern ...) form", answer)
        return res
    rd = _Reading(dom, origin, _Answer(answer), res)
    for block in blocks:
        res.repairs += [r for r in block.repairs if r not in res.repairs]
        try:
            form = block.checked_form()
        except ExtractError as e:
            res.problems.append(str(e))
            continue
        _read_pattern(form, rd)
    if not res.hypotheses and res.rejected is None and not res.problems:
        res.rejected = "the patterns give no hypothesis"
    return res


def _read_pattern(form: SList, rd: _Reading) -> None:
    """Add the hypotheses of one ``(:pattern ...)`` form to ``rd.res`` (or the reason it gives none)."""
    res, show = rd.res, rd.src.show
    decl = form[1] if len(form) > 1 else None
    if not isinstance(decl, SList) or not isinstance(decl[0] if decl else None, Token):
        res.problems.append(f"pattern {show(form)} ({rd.at(form)}): expected (:pattern (NAME ?p - type ...) ...)")
        return
    name = str(decl[0])
    if name in {p.name for p in rd.dom.predicates}:
        res.problems.append(f"pattern for given predicate {name} ignored (its truth values are observed)")
        return
    try:
        params = rd.reader.variables(rest_of(decl), str)
    except PDDLError as e:
        res.problems.append(f"pattern {name}: {rd.located(e)}")
        return
    pred = rd.declare(name, decl, params)
    if pred is None:
        return
    effects: dict[str, list[_Literal]] = {}
    for line in form[2:]:
        if not isinstance(line, SList) or len(line) < 2 or not isinstance(line[0], Token):
            res.problems.append(f"pattern {name}: unreadable line {show(line)} ({rd.at(line)})")
            return
        act = rd.dom.action_named(str(line[0]))
        if act is None:
            res.problems.append(f"pattern {name}: unknown action {line[0]} ({rd.at(line[0])})")
            return
        for item in line[1:]:
            for lit in rd.literals(item, act.name):
                if _head(lit.node) != name:
                    res.problems.append(f"pattern {name}: {act.name} line speaks about {show(lit.node)} "
                                        f"({rd.at(lit.node)})")
                    return
                done = rd.translate(lit, pred, _parameters(act), act.name)
                if done is None:
                    return
                effects.setdefault(act.name, []).append(done)
    res.hypotheses += rd.build(pred, effects)


def _forall_delete(name: str, args: Sequence[str], free: int, free_type: str) -> str:
    """The delete half of an exclusive add in the answer format (its variable named apart from ``args``)."""
    var = _fresh_variable(set(args), free_type).name
    inner = " ".join(var if i == free else a for i, a in enumerate(args))
    return f"(forall ({var} - {free_type}) (not ({name} {inner})))"


def render_pattern(name: str, h: EffectHypothesis, dom: PromptDomain) -> str:
    """A hypothesis in the answer format, with the names the model sees."""
    params = " ".join(f"?p{i + 1} - {t}" for i, t in enumerate(h.types))
    lines = [f"(:pattern ({name} {params})"]
    for e in h.effects:
        a = dom.action_shown(e.controller)
        atom = f"({name} {' '.join(a.params[i] for i in e.arg_map)})"
        lit = atom if e.kind > 0 else f"(not {atom})"
        if e.exclusive is not None:
            lit = _forall_delete(name, [a.params[i] for i in e.arg_map], e.exclusive, h.types[e.exclusive]) + " " + lit
        lines.append(f"  ({a.name} {lit})")
    lines[-1] += ")"
    return "\n".join(lines)
