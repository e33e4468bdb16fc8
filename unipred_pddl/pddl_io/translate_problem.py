"""The problem translator: objects, initial facts and numbers, goal, metric."""

from __future__ import annotations

from typing import cast

from ..logic import (
    OBJECT_TYPE,
    Domain,
    Function,
    FunctionTerm,
    GroundAtom,
    Object,
    Predicate,
    PredicateKind,
    Problem,
)
from .errors import did_you_mean, quote
from .sexpr import Expr, SList, Token, parse_sexprs
from .translate_base import Reader, has_control, read_header, single_top
from .translate_formulas import Formulas, TypeCheck

_PROBLEM_SECTIONS = (":domain", ":requirements", ":objects", ":init", ":goal", ":metric")


class ProblemReader(Reader):
    def read(self, text: str, domain: Domain) -> Problem:
        exprs = parse_sexprs(text, self.filename)
        top = single_top(self, exprs, "problem", text)
        name, _ = read_header(self, top, "problem")
        sections: dict[str, SList] = {}
        for s in top[2:]:
            if not isinstance(s, SList) or not s:
                raise self.expected(s, _PROBLEM_SECTIONS, top)
            key = s[0]
            if not isinstance(key, Token) or key not in _PROBLEM_SECTIONS:
                raise self.expected(key, _PROBLEM_SECTIONS, s)
            if key in sections:
                if key not in (":objects", ":init", ":requirements"):
                    raise self.error(key, f"{quote(key)} given twice")
                merged = SList([*sections[str(key)], *s[1:]])  # repeated sections add up
                first = sections[str(key)]
                merged.line, merged.column, merged.end_line, merged.end_column = (
                    first.line, first.column, s.end_line, s.end_column)
                s = merged
            sections[str(key)] = s
        if ":domain" not in sections:
            raise self.error(top, "the problem has no '(:domain NAME)'", ("(:domain",))
        dsec = sections[":domain"]
        if len(dsec) != 2:
            raise self.expected(dsec[2] if len(dsec) > 2 else None, (), dsec,
                                what="')' after the domain name" if len(dsec) > 2 else "a domain name")
        domain_name = self.name(dsec[1], "a domain name", dsec)
        if domain_name != domain.name:
            self.warn(dsec[1], f"the problem is for domain {quote(domain_name)} but the domain is "
                               f"{quote(domain.name)}")
        reqs: list[str] = []
        if ":requirements" in sections:
            s = sections[":requirements"]
            for r in s[1:]:
                if not isinstance(r, Token) or not r.startswith(":") or has_control(r):
                    raise self.expected(r, (), s, what="a requirement ':name'")
                reqs.append(str(r))
        type_names = {t.name for t in domain.types} | {OBJECT_TYPE}

        def resolve_type(tok: Token) -> str:  # a quantified variable's type in the goal
            if str(tok) not in type_names:
                self.warn(tok, f"type {quote(tok)} is not declared in the domain; "
                               "read as a subtype of 'object'")
            return str(tok)

        declared = type_names

        def resolve_object_type(tok: Token) -> str:
            # Fast Downward's translator fails on an object of a type the domain does not mention
            if str(tok) not in declared:
                raise self.error(tok, f"unknown type {quote(tok)}: not declared in the domain's ':types'"
                                      f"{did_you_mean(str(tok), declared)}",
                                 tuple(sorted(declared)) if len(declared) <= 8 else ())
            return str(tok)

        objects: dict[str, Object] = {}
        constants = {c.name: c for c in domain.constants}
        if ":objects" in sections:
            s = sections[":objects"]
            for node, n, types in self.typed_list(s[1:], "an object name", s, resolve_object_type,
                                                  self.object_name):
                if n in objects:
                    if objects[n].types != types:
                        raise self.error(node, f"object {quote(n)} is declared twice with different types")
                    continue
                c = constants.get(n)
                if c is not None and c.types != types:
                    # The domain's formulas already hold the constant; one identity for the name
                    # keeps ground atoms of the domain and of the problem comparable.
                    self.warn(node, f"object {quote(n)} redeclares the domain constant of type "
                                    f"{'|'.join(c.types)} as {'|'.join(types)}; the constant's type is kept")
                    continue
                objects[n] = Object(n, types)
        lookup = dict(constants)
        lookup.update(objects)
        preds = {p.name: p for p in domain.predicates}
        forms = Formulas(self, preds, type_names, lookup, resolve_type, typed=TypeCheck(domain))

        init: set[GroundAtom] = set()
        numeric: list[tuple[FunctionTerm, int | float]] = []
        if ":init" in sections:
            s = sections[":init"]
            functions = {"total-cost": Function("total-cost")}  # FD accepts it undeclared
            functions.update((f.name, f) for f in domain.functions)
            for a in s[1:]:
                self._init_entry(a, s, forms, preds, functions, init, numeric)
        else:
            self.warn(top, "the problem has no ':init' section; the initial state is empty")
        if ":goal" not in sections:
            raise self.error(top, "the problem has no '(:goal ...)'", ("(:goal",))
        g = sections[":goal"]
        if len(g) != 2:
            raise self.expected(g[2] if len(g) > 2 else None, (), g,
                                what="')' after the goal formula" if len(g) > 2 else "a goal formula")
        goal = forms.formula(g[1], {}, g)
        metric: tuple[str, FunctionTerm] | None = None
        if ":metric" in sections:
            m = sections[":metric"]
            if len(m) != 3:
                raise self.expected(m[3] if len(m) > 3 else None, (), m,
                                    what="'(:metric minimize|maximize (function ...))'")
            direction = self.keyword(m[1], ("minimize", "maximize"), m)
            expr = m[2]
            if not isinstance(expr, SList) or not expr or not isinstance(expr[0], Token) or \
                    not all(isinstance(t, Token) for t in expr):
                raise self.error(expr, "only a single function term such as '(total-cost)' is supported "
                                       "as a metric")
            metric = (direction, FunctionTerm(str(expr[0]), tuple(forms.term(t, {}, expr) for t in expr[1:])))
        return Problem(name, domain_name, tuple(objects.values()), frozenset(init), goal, tuple(numeric),
                       metric, tuple(sorted(dict.fromkeys(reqs))))

    def _init_entry(self, a: Expr, s: SList, forms: Formulas, preds: dict[str, Predicate],
                    functions: dict[str, Function], init: set[GroundAtom],
                    numeric: list[tuple[FunctionTerm, int | float]]) -> None:
        a = self.slist(a, "an initial fact '(name ...)'", s)
        if not a or not isinstance(a[0], Token):
            raise self.expected(a[0] if a else None, (), a, what="a predicate name")
        h = str(a[0])
        if h == "=" and len(a) == 3 and isinstance(a[1], SList):
            f = a[1]
            if not f or not isinstance(f[0], Token) or f[0] not in functions:
                raise self.error(f[0] if f else f, f"unknown function {quote(f[0]) if f else '()'}: "
                                                   "not declared in ':functions'")
            fn = functions[str(f[0])]
            if len(f) - 1 != len(fn.parameters):
                raise self.error(f[0], f"function {quote(fn.name)} takes {len(fn.parameters)} arguments, "
                                       f"got {len(f) - 1}")
            objs = tuple(forms.term(t, {}, f) for t in f[1:])
            numeric.append((FunctionTerm(fn.name, objs), self.number(a[2], a)))
            return
        if h == "not":
            return  # closed world: negative initial facts say nothing new
        if h == "at" and "at" not in preds:
            raise self.error(a[0], "timed initial literals are not supported")
        pred = preds.get(h)
        if pred is None:
            raise self.error(a[0], f"unknown predicate {quote(h)}: "
                                   f"not declared in the domain's ':predicates'{did_you_mean(h, preds)}")
        objs = forms.atom_args(a, pred, {})
        if pred.kind is PredicateKind.DERIVED:
            self.warn(a[0], f"initial facts of derived predicate {quote(h)} are ignored "
                            "(derived atoms are computed from the axioms)")
            return
        # a problem's Formulas rejects free variables, so an initial fact's arguments are objects
        init.add(GroundAtom(pred, cast("tuple[Object, ...]", objs)))
