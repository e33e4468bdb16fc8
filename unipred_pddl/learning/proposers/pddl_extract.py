"""Finding, repairing and validating PDDL in free LLM text; turning it into effect hypotheses.

An answer may wrap the PDDL in prose or markdown fences, be cut off, shout in upper case, or be
wrong. This module:

1. **finds** the ``(define (domain ...))`` block (PDDL completion) or the ``(:pattern ...)`` forms
   (per-predicate answers) in the text: inside fenced blocks first, then anywhere;
2. **repairs only what is safe**: closing parentheses missing at the end of the text (a truncated
   answer) and letter case (everything is read lower-case, as PDDL is case-insensitive);
3. **parses** the block with a lark grammar of PDDL s-expressions (variables, keywords and names
   as separate terminals, ``;`` comments);
4. **validates** it against the partial domain: types and actions (names, parameter types)
   unchanged, new predicates declared with known types, arities respected, effect atoms only over
   the action's parameters. Problems local to one predicate drop that predicate (with the reason);
   changed types or actions reject the whole answer. The salvaged completion is written as PDDL
   and read back with ``pddl_io.parse_domain`` as a last check;
5. **converts** what survives into ``EffectHypothesis`` objects (add / delete per action with the
   argument mapping). ``(forall (?o - T) (not (p ... ?o ...)))`` next to ``(p ... ?t ...)`` in
   one action (the same atom but for ``?o``) is the exclusive add of ``effects``.

LLM text is only ever parsed, never executed. Every rejection carries a reason for the run log.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedInput

from unipred_pddl.llm.prompts import PromptDomain
from unipred_pddl.logic import Type, TypeHierarchy

from ..effects import ControllerEffect, EffectHypothesis, EffectKind

_GRAMMAR = r"""
start: _item*
_item: list | VAR | KEYWORD | NAME
list: "(" _item* ")"
VAR: /\?[^\s();?]+/
KEYWORD: /:[^\s();?]+/
NAME: /[^\s();?:][^\s();?]*/
COMMENT: /;[^\n]*/
%import common.WS
%ignore WS
%ignore COMMENT
"""

MAX_VARIANTS = 4  # hypotheses from one predicate whose action lists it more than once


class SX(list):  # type: ignore[type-arg]
    """A parenthesised list of ``Token`` / ``SX`` items with its line in the block."""

    line: int = 1
    forall_var: str | None = None  # an effect atom deleted for every value of this variable


class _Build(Transformer):  # type: ignore[type-arg]
    def list(self, children: list[Token | SX]) -> SX:
        out = SX(children)
        return out

    def start(self, children: list[Token | SX]) -> list[Token | SX]:
        return children


_PARSER = Lark(_GRAMMAR, parser="lalr", transformer=_Build(), propagate_positions=False)


class ExtractError(ValueError):
    """The answer cannot be used at all (the message says why)."""


@dataclass(frozen=True)
class Block:
    """A located s-expression block of the answer, after safe repairs."""

    text: str
    offset: int  # character offset of its "(" in the answer
    repairs: tuple[str, ...] = ()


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


def _balanced_end(text: str, start: int) -> tuple[int, int]:
    """(end offset, missing closing parentheses) of the s-expression opening at ``start``."""
    depth = 0
    i = start
    n = len(text)
    while i < n:
        c = text[i]
        if c == ";":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
            if depth == 0:
                return i + 1, 0
        i += 1
    return n, depth


def _close_truncated(text: str) -> tuple[str, tuple[str, ...]]:
    """Close a cut-off block: drop the unfinished element after the last ``)`` (a half-written
    atom or action would otherwise read as a wrong one), then add the missing ``)``."""
    text = text.rstrip().removesuffix("```").rstrip()
    repairs: list[str] = []
    last = text.rfind(")")
    tail = text[last + 1:] if last >= 0 else ""
    if "(" in tail:
        cut = last + 1 + tail.index("(")
        dropped = " ".join(text[cut:].split())
        repairs.append(f"dropped the cut-off tail {dropped[:50]!r}")
        text = text[:cut].rstrip()
    _, missing = _balanced_end(text, 0)
    text += ")" * missing
    repairs.append(f"added {missing} closing parenthes{'is' if missing == 1 else 'es'} at the end "
                   "(the answer was cut off)")
    return text, tuple(repairs)


def find_blocks(answer: str, head: str) -> list[Block]:
    """Every ``(head ...`` form in the answer (``head`` like ``define`` or ``:pattern``), fenced
    code first, then the whole text; missing closing parentheses at the very end are added."""
    pat = re.compile(r"\(\s*" + re.escape(head) + r"(?![^\s()])", re.I)
    sources: list[tuple[str, int]] = [(m.group(1), m.start(1)) for m in _FENCE.finditer(answer)]
    sources.append((answer, 0))
    seen: set[int] = set()
    out: list[Block] = []
    for src, base in sources:
        pos = 0
        while (m := pat.search(src, pos)) is not None:
            end, missing = _balanced_end(src, m.start())
            at = base + m.start()
            if at not in seen:
                seen.add(at)
                text = src[m.start():end]
                repairs: tuple[str, ...] = ()
                if missing:
                    text, repairs = _close_truncated(text)
                if text != text.lower():
                    repairs += ("read in lower case",)
                out.append(Block(text.lower(), at, repairs))
            pos = end
        if out:  # fenced blocks found: do not read the same forms again from the raw text
            break
    return out


def parse_sexprs(text: str) -> list[Token | SX]:
    try:
        return _PARSER.parse(text)  # type: ignore[return-value]
    except UnexpectedInput as e:
        raise ExtractError(f"unreadable PDDL at line {e.line}, column {e.column} of the block") from None


# -- helpers -------------------------------------------------------------------------------------

def _typed_list(items: Sequence[Token | SX], where: str) -> list[tuple[str, str]]:
    """``?a ?b - t ?c - u`` → [(?a, t), (?b, t), (?c, u)]; untyped names get ``object``."""
    out: list[tuple[str, str]] = []
    pending: list[str] = []
    i = 0
    while i < len(items):
        it = items[i]
        if isinstance(it, SX):
            raise ExtractError(f"{where}: unexpected list {_show(it)} in a typed list")
        if str(it) == "-":
            if i + 1 >= len(items) or isinstance(items[i + 1], SX):
                raise ExtractError(f"{where}: '-' must be followed by one type name (no 'either')")
            t = str(items[i + 1])
            out += [(p, t) for p in pending]
            if not pending:
                raise ExtractError(f"{where}: type {t} without a name before '-'")
            pending = []
            i += 2
            continue
        pending.append(str(it))
        i += 1
    out += [(p, "object") for p in pending]
    return out


def _show(x: Token | SX, limit: int = 60) -> str:
    s = str(x) if not isinstance(x, SX) else "(" + " ".join(_show(y, 1000) for y in x) + ")"
    return s if len(s) <= limit else s[:limit - 3] + "..."


def _head(x: Token | SX) -> str:
    return str(x[0]) if isinstance(x, SX) and x and not isinstance(x[0], SX) else ""


def _effect_literals(eff: Token | SX, where: str, notes: list[str]) -> list[tuple[bool, SX]]:
    """(positive?, atom) for the plain literals of an effect; conditional and quantified parts are
    not effect vectors of this method and are skipped with a note."""
    if not isinstance(eff, SX) or not eff:
        return []
    h = _head(eff)
    if h == "and":
        return [lit for e in eff[1:] for lit in _effect_literals(e, where, notes)]
    if h == "not" and len(eff) == 2 and isinstance(eff[1], SX):
        return [(False, eff[1])]
    if h == "forall" and len(eff) == 3 and isinstance(eff[1], SX) and _head(eff[2]) == "not" \
            and len(eff[2]) == 2 and isinstance(eff[2][1], SX):
        try:
            (var, _), = _typed_list(eff[1], where)
        except (ExtractError, ValueError):
            var = None
        if var is not None:  # the delete half of an exclusive add (paired with its add in build)
            atom = SX(eff[2][1])
            atom.forall_var = var
            return [(False, atom)]
    if h in ("forall", "when", "increase", "decrease", "assign", "scale-up", "scale-down"):
        notes.append(f"{where}: {h} effect {_show(eff)} ignored (only plain add/delete effects are used)")
        return []
    return [(True, eff)]


def _forall_delete(name: str, args: Sequence[str], free: int, free_type: str) -> str:
    """The delete half of an exclusive add as PDDL text (its variable named apart from ``args``)."""
    var, k = "?o", 0
    while var in args:
        k += 1
        var = f"?o{k}"
    inner = " ".join(var if i == free else a for i, a in enumerate(args))
    return f"(forall ({var} - {free_type}) (not ({name} {inner})))"


def _exclusive_position(forall_atom: SX, args: Sequence[str]) -> int | None:
    """The position of the forall variable when ``forall_atom`` equals ``args`` everywhere else."""
    fargs = [str(a) for a in forall_atom[1:]]
    if len(fargs) != len(args) or fargs.count(str(forall_atom.forall_var)) != 1:
        return None
    j = fargs.index(str(forall_atom.forall_var))
    return j if all(a == b for i, (a, b) in enumerate(zip(fargs, args, strict=True)) if i != j) else None


@dataclass
class _PredDecl:
    name: str
    types: tuple[str, ...]


class _Validator:
    """Checks against the partial domain and builds hypotheses."""

    def __init__(self, dom: PromptDomain, origin: str) -> None:
        self.dom = dom
        self.origin = origin
        self.hierarchy = TypeHierarchy([Type(t, (p,) if p else ("object",)) for t, p in dom.types])
        self.types = set(dom.type_names)
        parents = {p for _, p in dom.types}
        self.concrete = {t for t in self.types if t not in parents}

    def compatible(self, arg_type: str, param_type: str) -> bool:
        return self.hierarchy.is_subtype(arg_type, param_type) or self.hierarchy.is_subtype(param_type, arg_type)

    def check_decl(self, name: str, params: list[tuple[str, str]], problems: list[str]) -> _PredDecl | None:
        unknown = [t for _, t in params if t not in self.types and t != "object"]
        if unknown:
            problems.append(f"predicate {name}: unknown type{'s' if len(unknown) > 1 else ''} "
                            f"{', '.join(sorted(set(unknown)))} (the domain's types: {', '.join(self.dom.type_names)})")
            return None
        if not params:
            problems.append(f"predicate {name}: no parameters (a nullary predicate has no objects to classify)")
            return None
        return _PredDecl(name, tuple(t for _, t in params))

    def build(self, decl: _PredDecl, effects: dict[str, list[tuple[bool, SX]]], where: str,
              problems: list[str], notes: list[str]) -> list[NamedHypothesis]:
        """Hypotheses of one predicate from its effect literals per shown action name."""
        per_action: dict[str, list[ControllerEffect]] = {}
        arg_types: dict[int, set[str]] = {}
        for act_name, lits in effects.items():
            act = self.dom.action_named(act_name)
            assert act is not None
            options: list[ControllerEffect] = []
            foralls = [atom for _, atom in lits if atom.forall_var is not None]
            paired: set[int] = set()
            for positive, atom in lits:
                if atom.forall_var is not None:
                    continue
                args = [str(a) for a in atom[1:]]
                if any(isinstance(a, SX) for a in atom[1:]):
                    problems.append(f"predicate {decl.name}: nested term in {_show(atom)} in {act_name}")
                    return []
                if len(args) != len(decl.types):
                    problems.append(f"predicate {decl.name}: wrong arity in {act_name}: {_show(atom)} has "
                                    f"{len(args)} argument(s), the predicate is declared with {len(decl.types)}")
                    return []
                idx: list[int] = []
                for a in args:
                    if a not in act.params:
                        problems.append(f"predicate {decl.name}: {_show(atom)} in {act_name} uses {a}, which is "
                                        f"not a parameter of {act_name} ({' '.join(act.params)})")
                        return []
                    idx.append(act.params.index(a))
                if len(set(idx)) != len(idx):
                    notes.append(f"{act_name}: {_show(atom)} repeats an argument; effect skipped")
                    continue
                for j, i in enumerate(idx):
                    if not self.compatible(act.types[i], decl.types[j]):
                        problems.append(f"predicate {decl.name}: in {act_name}, {args[j]} has type {act.types[i]} "
                                        f"but parameter {j + 1} of {decl.name} has type {decl.types[j]}")
                        return []
                    arg_types.setdefault(j, set()).add(act.types[i])
                excl = None
                for fi, fa in enumerate(foralls if positive else ()):
                    j = _exclusive_position(fa, args)
                    if j is not None:
                        excl = j
                        paired.add(fi)
                        break
                ce = ControllerEffect(act.original, EffectKind.ADD if positive else EffectKind.DELETE, tuple(idx),
                                      excl)
                if ce not in options:
                    options.append(ce)
            for fi, fa in enumerate(foralls):
                if fi not in paired:
                    notes.append(f"{act_name}: forall delete of {_show(fa)} over {fa.forall_var} ignored (only "
                                 "next to the add of the same atom but for that variable is it an effect)")
            if options:
                per_action[act.original] = options
        # narrow abstract parameter types to the one concrete type the effects bind them to
        types = list(decl.types)
        for j, t in enumerate(types):
            if t in self.concrete:
                continue
            bound = {x for x in arg_types.get(j, set())}
            if len(bound) == 1 and next(iter(bound)) in self.concrete:
                notes.append(f"predicate {decl.name}: parameter {j + 1} type {t} read as {next(iter(bound))}")
                types[j] = next(iter(bound))
            else:
                problems.append(f"predicate {decl.name}: parameter {j + 1} has type {t}, which covers several "
                                f"types; use one of {', '.join(sorted(self.concrete))}")
                return []
        if not per_action:
            problems.append(f"predicate {decl.name}: no action adds or deletes it (nothing to learn from)")
            return []
        multi = {a: o for a, o in per_action.items() if len(o) > 1}
        if multi:
            notes.append(f"predicate {decl.name}: listed more than once in the effect of "
                         f"{', '.join(self.dom.action_shown(a).name for a in sorted(multi))}; one hypothesis per "
                         f"choice (a predicate appears at most once in an operator's effects)")
        combos = itertools.islice(itertools.product(*per_action.values()), MAX_VARIANTS)
        out: list[NamedHypothesis] = []
        for combo in combos:
            h = EffectHypothesis(tuple(types), tuple(combo), None, self.origin)
            if all(h.key != o.hypothesis.key for o in out):
                out.append(NamedHypothesis(decl.name, h))
        return out


# -- 3-5. completions ------------------------------------------------------------------------------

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
    last_error = ""
    for block in reversed(blocks):  # the last complete block is the model's final word
        try:
            items = parse_sexprs(block.text)
            out = _completion_from_tree(items, dom, origin)
        except ExtractError as e:
            last_error = str(e)
            continue
        out.repairs = list(block.repairs)
        if out.rejected is None and out.hypotheses:
            out.pddl = _validated_pddl(dom, out)
        return out
    res.rejected = last_error
    return res


def _completion_from_tree(items: list[Token | SX], dom: PromptDomain, origin: str) -> ParseResult:
    res = ParseResult()
    if len(items) != 1 or not isinstance(items[0], SX) or _head(items[0]) != "define":
        raise ExtractError("the block is not one (define ...) form")
    define = items[0]
    val = _Validator(dom, origin)
    decls: dict[str, _PredDecl] = {}
    dropped: set[str] = set()  # declared, but unusable (the reason is already recorded)
    actions: dict[str, SX] = {}
    given = {p.name: p for p in dom.predicates}
    for part in define[1:]:
        h = _head(part)
        if h == "domain" or h in (":requirements", ":constants", ":functions"):
            if h == ":constants" and isinstance(part, SX) and len(part) > 1:
                res.notes.append("constants ignored (effects use only action parameters)")
            continue
        if h == ":types":
            assert isinstance(part, SX)
            got = {(n, t) for n, t in _typed_list(part[1:], ":types")}
            want = {(n, p or "object") for n, p in dom.types}
            if got != want:
                added = sorted(n for n, _ in got - want)
                removed = sorted(n for n, _ in want - got)
                res.rejected = (f"the types were changed (declared {_fmt(added)} differently or newly, "
                                f"{_fmt(removed)} missing or re-parented); the partial domain's types must stay")
                return res
        elif h == ":predicates":
            assert isinstance(part, SX)
            for p in part[1:]:
                if not isinstance(p, SX) or not p or isinstance(p[0], SX):
                    res.problems.append(f"unreadable predicate declaration {_show(p)}")
                    continue
                name = str(p[0])
                try:
                    params = _typed_list(p[1:], f"predicate {name}")
                except ExtractError as e:
                    res.problems.append(str(e))
                    continue
                if name in given:
                    g = given[name]
                    if tuple(t for _, t in params) != g.types:
                        res.problems.append(f"given predicate {name} redeclared with types "
                                            f"{[t for _, t in params]} (kept as {list(g.types)})")
                    continue
                d = val.check_decl(name, params, res.problems)
                if d is not None:
                    decls[name] = d
                else:
                    dropped.add(name)
        elif h == ":action":
            assert isinstance(part, SX)
            if len(part) < 2 or isinstance(part[1], SX):
                res.problems.append(f"unreadable action {_show(part)}")
                continue
            actions[str(part[1])] = part
        elif h == ":derived":
            res.notes.append(f"derived predicate {_show(part)} ignored (derived forms are found by selection)")
        else:
            res.notes.append(f"unknown part {_show(part)} ignored")
    shown = {a.name: a for a in dom.actions}
    unknown = sorted(set(actions) - set(shown))
    if unknown:
        res.rejected = f"the actions were changed: unknown action(s) {_fmt(unknown)} (the domain's: {_fmt(shown)})"
        return res
    missing = sorted(set(shown) - set(actions))
    if missing:
        res.notes.append(f"action(s) {_fmt(missing)} missing from the answer: read as having no effect")
    effects: dict[str, dict[str, list[tuple[bool, SX]]]] = {n: {} for n in decls}
    used_undeclared: dict[str, str] = {}
    for aname, form in actions.items():
        act = shown[aname]
        fields = _action_fields(form, res)
        if ":parameters" in fields:
            try:
                params = _typed_list(fields[":parameters"] if isinstance(fields[":parameters"], SX) else [],
                                     f"action {aname} parameters")
            except ExtractError as e:
                res.rejected = str(e)
                return res
            if tuple(t for _, t in params) != act.types:
                res.rejected = (f"the parameters of action {aname} were changed to "
                                f"({' '.join(f'{n} - {t}' for n, t in params)}); they must stay "
                                f"({' '.join(f'{n} - {t}' for n, t in zip(act.params, act.types, strict=True))})")
                return res
            rename = {n: act.params[i] for i, (n, _) in enumerate(params)}
        else:
            rename = {p: p for p in act.params}
        for key in (":precondition",):
            if key in fields:
                _check_arities(fields[key], decls, given, f"{aname} precondition", res)
        if ":effect" in fields:
            for positive, atom in _effect_literals(fields[":effect"], aname, res.notes):
                if not atom or isinstance(atom[0], SX):
                    res.problems.append(f"{aname}: unreadable effect {_show(atom)}")
                    continue
                pname = str(atom[0])
                if pname in given:
                    continue  # given predicates have observed truth values; their effects are learned
                if pname not in decls:
                    if pname not in dropped:
                        used_undeclared.setdefault(pname, aname)
                    continue
                renamed = SX([atom[0], *(Token("VAR", rename.get(str(a), str(a))) if not isinstance(a, SX) else a
                                         for a in atom[1:])])
                renamed.forall_var = atom.forall_var
                effects[pname].setdefault(aname, []).append((positive, renamed))
    for pname, aname in sorted(used_undeclared.items()):
        res.problems.append(f"predicate {pname} (used in {aname}) is not declared in :predicates with types")
    for name, d in decls.items():
        res.hypotheses += val.build(d, effects[name], name, res.problems, res.notes)
    return res


def _fmt(names: object) -> str:
    return ", ".join(sorted(names)) if names else "none"  # type: ignore[call-overload]


def _action_fields(form: SX, res: ParseResult) -> dict[str, Token | SX]:
    out: dict[str, Token | SX] = {}
    i = 2
    while i < len(form):
        k = form[i]
        if isinstance(k, Token) and str(k).startswith(":") and i + 1 < len(form):
            out[str(k)] = form[i + 1]
            i += 2
        else:
            res.notes.append(f"action {form[1]}: stray {_show(k)} ignored")
            i += 1
    return out


def _check_arities(f: Token | SX, decls: dict[str, _PredDecl], given: dict, where: str, res: ParseResult) -> None:
    """Preconditions are not used, but a wrong arity there marks the predicate as misunderstood."""
    if not isinstance(f, SX) or not f:
        return
    h = _head(f)
    if h in decls or h in given:
        n = len(decls[h].types) if h in decls else len(given[h].types)
        if len(f) - 1 != n:
            res.problems.append(f"predicate {h}: wrong arity in {where}: {_show(f)} has {len(f) - 1} argument(s), "
                                f"declared with {n}")
            decls.pop(h, None)
        return
    for x in f[1:]:
        _check_arities(x, decls, given, where, res)


def _validated_pddl(dom: PromptDomain, res: ParseResult) -> str | None:
    """The partial domain plus the salvaged predicates and effects, read back by pddl_io."""
    from unipred_pddl.pddl_io import PDDLError, parse_domain

    text = completed_domain_pddl(dom, [(n.name, n.hypothesis) for n in res.hypotheses])
    try:
        parse_domain(text, "<completion>")
    except PDDLError as e:  # a bug here rather than in the answer; never lose the run over it
        res.notes.append(f"salvaged completion does not read back: {e}")
        return None
    return text


def completed_domain_pddl(dom: PromptDomain, preds: Sequence[tuple[str, EffectHypothesis]]) -> str:
    """PDDL of the shown partial domain with hypotheses as predicates and effects (one variant per
    name; later variants get ``-2``, ``-3`` suffixes)."""
    names: dict[str, int] = {}
    uniq: list[tuple[str, EffectHypothesis]] = []
    for n, h in preds:
        names[n] = names.get(n, 0) + 1
        uniq.append((n if names[n] == 1 else f"{n}-{names[n]}", h))
    base = dom.to_pddl().rstrip()
    head, _, rest = base.partition("  (:action")
    decl = "".join(f"\n    ({n}{''.join(f' ?v{i} - {t}' for i, t in enumerate(h.types))})" for n, h in uniq)
    head = head.rstrip()
    if any(h.has_exclusive for _, h in uniq) and ":conditional-effects" not in head:
        head = head.replace("(:requirements", "(:requirements :conditional-effects", 1)  # forall deletes
    if head.endswith("(:predicates)"):
        head = head[: -len("(:predicates)")] + "(:predicates" + decl + ")"
    else:
        head = head[:-1] + decl + ")"
    out = [head]
    for a in dom.actions:
        lits: list[str] = []
        for n, h in uniq:
            e = h.effect_of(a.original)
            if e is not None:
                atom = f"({n} {' '.join(a.params[i] for i in e.arg_map)})"
                if e.exclusive is not None:
                    lits.append(_forall_delete(n, [a.params[i] for i in e.arg_map], e.exclusive, h.types[e.exclusive]))
                lits.append(atom if e.kind > 0 else f"(not {atom})")
        params = " ".join(f"{p} - {t}" for p, t in zip(a.params, a.types, strict=True))
        out.append(f"  (:action {a.name}\n    :parameters ({params})\n    :effect (and {' '.join(lits)}))")
    del rest
    return "\n".join(out) + ")\n"


# -- per-predicate patterns ------------------------------------------------------------------------

def parse_patterns(answer: str, dom: PromptDomain, origin: str = "llm:pattern") -> ParseResult:
    """Hypotheses from ``(:pattern (NAME ?p - t ...) (ACTION literal) ...)`` forms in ``answer``."""
    res = ParseResult()
    blocks = find_blocks(answer, ":pattern")
    if not blocks:
        res.rejected = _nothing_found("no (:pattern ...) form", answer)
        return res
    val = _Validator(dom, origin)
    given = {p.name for p in dom.predicates}
    for block in blocks:
        res.repairs += [r for r in block.repairs if r not in res.repairs]
        try:
            items = parse_sexprs(block.text)
        except ExtractError as e:
            res.problems.append(str(e))
            continue
        form = items[0] if len(items) == 1 and isinstance(items[0], SX) else None
        if form is None or len(form) < 2 or not isinstance(form[1], SX) or not form[1] or isinstance(form[1][0], SX):
            res.problems.append(f"pattern {_show(block.text)}: expected (:pattern (NAME ?p - type ...) ...)")
            continue
        name = str(form[1][0])
        if name in given:
            res.problems.append(f"pattern for given predicate {name} ignored (its truth values are observed)")
            continue
        try:
            params = _typed_list(form[1][1:], f"pattern {name}")
        except ExtractError as e:
            res.problems.append(str(e))
            continue
        decl = val.check_decl(name, params, res.problems)
        if decl is None:
            continue
        effects: dict[str, list[tuple[bool, SX]]] = {}
        bad = False
        for line in form[2:]:
            if not isinstance(line, SX) or len(line) < 2 or isinstance(line[0], SX):
                res.problems.append(f"pattern {name}: unreadable line {_show(line)}")
                bad = True
                break
            aname = str(line[0])
            if dom.action_named(aname) is None:
                res.problems.append(f"pattern {name}: unknown action {aname}")
                bad = True
                break
            for lit in line[1:]:
                for positive, atom in _effect_literals(lit, aname, res.notes):
                    if _head(atom) != name:
                        res.problems.append(f"pattern {name}: {aname} line speaks about {_show(atom)}")
                        bad = True
                        continue
                    effects.setdefault(aname, []).append((positive, atom))
        if bad:
            continue
        res.hypotheses += val.build(decl, effects, name, res.problems, res.notes)
    if not res.hypotheses and res.rejected is None and not res.problems:
        res.rejected = "the patterns give no hypothesis"
    return res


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
