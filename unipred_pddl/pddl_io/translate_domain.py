"""The domain translator: declarations, predicate kinds, axioms, actions with effect clauses and costs."""

from __future__ import annotations

from ..logic import (
    OBJECT_TYPE,
    TRUE,
    And,
    Atom,
    Axiom,
    Domain,
    EffectClause,
    Equals,
    Formula,
    Function,
    FunctionTerm,
    Object,
    Operator,
    Predicate,
    PredicateKind,
    Type,
    TypeHierarchy,
    Variable,
)
from ..logic.axioms import UnstratifiableAxiomsError, stratify
from ..logic.operators import Cost
from .errors import PDDLError, did_you_mean, quote
from .requirements import KNOWN, domain_needs, implied
from .sexpr import Expr, SList, Token, parse_sexprs
from .translate_base import MAX_DEPTH, Reader, has_control, read_header, rest_of, single_top
from .translate_formulas import Formulas

_Clauses = dict[tuple[tuple[Variable, ...], Formula], tuple[dict[Atom, None], dict[Atom, None]]]
_DOMAIN_SECTIONS = (":requirements", ":types", ":constants", ":predicates", ":functions", ":derived",
                    ":action")
_SINGLE_SECTIONS = frozenset({":requirements", ":types", ":constants", ":predicates", ":functions"})
_NUMERIC_EFFECTS = frozenset({"increase", "decrease", "assign", "scale-up", "scale-down"})
_UNSUPPORTED_SECTIONS = {
    ":durative-action": "durative actions are not supported",
    ":process": "processes (PDDL+) are not supported",
    ":event": "events (PDDL+) are not supported",
    ":constraints": "constraints (PDDL 3) are not supported",
}


def _effect_heads(x: Expr, out: set[str], depth: int = 0) -> None:
    """Predicate names an effect changes (a forgiving pre-scan; errors come later)."""
    if not isinstance(x, SList) or not x or not isinstance(x[0], Token) or depth > MAX_DEPTH:
        return
    h = x[0]
    if h == "and":
        for p in x[1:]:
            _effect_heads(p, out, depth + 1)
    elif h == "not" and len(x) == 2 and isinstance(x[1], SList) and x[1] and isinstance(x[1][0], Token):
        out.add(str(x[1][0]))
    elif h == "forall" and len(x) == 3:
        _effect_heads(x[2], out, depth + 1)
    elif h == "when" and len(x) == 3:
        _effect_heads(x[2], out, depth + 1)
    elif h not in _NUMERIC_EFFECTS:
        out.add(str(h))


class DomainReader(Reader):
    def read(self, text: str) -> Domain:
        exprs = parse_sexprs(text, self.filename)
        top = single_top(self, exprs, "domain", text)
        name, _ = read_header(self, top, "domain")
        sections: dict[str, list[SList]] = {}
        for s in top[2:]:
            if not isinstance(s, SList) or not s:
                raise self.expected(s, _DOMAIN_SECTIONS, top)
            key = s[0]
            if isinstance(key, Token) and key in _UNSUPPORTED_SECTIONS:
                raise self.error(key, _UNSUPPORTED_SECTIONS[key])
            if not isinstance(key, Token) or key not in _DOMAIN_SECTIONS:
                raise self.expected(key, _DOMAIN_SECTIONS, s)
            if key in _SINGLE_SECTIONS and key in sections:
                first = sections[str(key)][0]
                raise self.error(key, f"{quote(key)} given twice (first at {first.line}:{first.column}); "
                                      "Fast Downward rejects this too: merge the two sections")
            sections.setdefault(str(key), []).append(s)

        declared_reqs = self._requirements(sections.get(":requirements", []))
        self.types: dict[str, list[str]] = {}
        self.type_parents: dict[str, None] = {}  # every type named as a parent in ':types'
        self.undeclared: dict[str, None] = {}
        self._types(sections.get(":types", []))
        self.constants = self._constants(sections.get(":constants", []))
        decls = self._predicate_decls(sections.get(":predicates", []))
        self.functions = self._functions(sections.get(":functions", []))

        derived = {str(s[1][0]) for s in sections.get(":derived", [])
                   if len(s) > 1 and isinstance(s[1], SList) and s[1] and isinstance(s[1][0], Token)}
        changed: set[str] = set()
        for s in sections.get(":action", []):
            for i in range(2, len(s) - 1):
                if s[i] == ":effect":
                    _effect_heads(s[i + 1], changed)
        self.predicates: dict[str, Predicate] = {}
        for pname, (_, params) in decls.items():
            kind = (PredicateKind.DERIVED if pname in derived else
                    PredicateKind.BASIC if pname in changed else PredicateKind.STATIC)
            self.predicates[pname] = Predicate(pname, params, kind)

        for s in sections.get(":derived", []):  # undeclared axiom heads, before any body uses them
            head = s[1] if len(s) > 1 else None
            if isinstance(head, SList) and head and isinstance(head[0], Token) and head[0] not in self.predicates:
                pname = self.name(head[0], "a derived predicate name", head)
                # A near miss of a declared predicate that no axiom defines is a misspelt head: that
                # predicate would never hold, and the task would silently read as unsolvable.
                hint = did_you_mean(pname, [p for p in self.predicates if p not in derived])
                if hint:
                    raise self.error(head[0], f"derived predicate {quote(pname)} is not declared in ':predicates'"
                                              f"{hint}: declare it there, or fix the name")
                self.warn(head, f"derived predicate {quote(pname)} is not declared in ':predicates'")
                self.predicates[pname] = Predicate(pname, self.variables(rest_of(head), self.resolve_type),
                                                   PredicateKind.DERIVED)
        axiom_nodes = [(s, ax) for s in sections.get(":derived", []) for ax in self._axiom(s)]
        axioms = tuple(ax for _, ax in axiom_nodes)
        self._check_stratified(axiom_nodes)
        operators: list[Operator] = []
        seen_ops: set[str] = set()
        for s in sections.get(":action", []):
            op = self._action(s)
            if op.name in seen_ops:
                raise self.error(s[1], f"action {quote(op.name)} is declared twice")
            seen_ops.add(op.name)
            operators.append(op)

        types = [Type(t, tuple(ps)) for t, ps in self.types.items()]
        types += [Type(t) for t in self.undeclared if t not in self.types]
        hier_types = tuple(types)
        try:
            TypeHierarchy(hier_types)
        except ValueError as e:
            at = sections[":types"][0] if ":types" in sections else top
            raise self.error(at, str(e)) from None
        domain = Domain(name, (), hier_types, tuple(self.constants.values()), tuple(self.predicates.values()),
                        tuple(self.functions.values()), tuple(operators), axioms)
        needs = domain_needs(domain)
        have = implied(declared_reqs)
        missing = sorted(needs - have - {":strips"})
        if missing:
            at = sections[":requirements"][0] if ":requirements" in sections else top
            self.warn(at, "the domain uses but does not declare " + " ".join(missing))
        reqs = tuple(sorted(set(declared_reqs) | needs))
        return Domain(name, reqs, hier_types, domain.constants, domain.predicates, domain.functions,
                      domain.operators, domain.axioms)

    # -- declarations --------------------------------------------------------------------
    def _requirements(self, sections: list[SList]) -> list[str]:
        out: list[str] = []
        for s in sections:
            for r in s[1:]:
                if not isinstance(r, Token) or not r.startswith(":") or has_control(r):
                    raise self.expected(r, (), s, what="a requirement ':name'")
                if r not in KNOWN:
                    self.warn(r, f"unknown requirement {quote(r)} (ignored)")
                out.append(str(r))
        return list(dict.fromkeys(out))

    def resolve_type(self, tok: Token) -> str:
        """A type used in a declaration; undeclared ones become subtypes of ``object``."""
        name = str(tok)
        if name != OBJECT_TYPE and name not in self.types and name not in self.undeclared:
            self.warn(tok, f"type {quote(name)} is not declared in ':types'; read as a subtype of 'object'")
            self.undeclared[name] = None
        return name

    def resolve_declared_type(self, tok: Token) -> str:
        """A type that something must be able to have: an action parameter, an axiom head
        parameter, a constant. It must appear in ``:types`` (as a type or as a parent there):
        no object can have a type declared nowhere, so the action or axiom could never apply
        and the task would silently read as unsolvable."""
        name = str(tok)
        if name != OBJECT_TYPE and name not in self.types and name not in self.type_parents:
            known = [*self.types, *self.type_parents]
            where = "':types'" if self.types else "':types' (the domain declares no types)"
            raise self.error(tok, f"unknown type {quote(name)}: not declared in {where}{did_you_mean(name, known)}",
                             tuple(sorted(known)) if len(known) <= 8 else ())
        return self.resolve_type(tok)

    def _types(self, sections: list[SList]) -> None:
        names_first: list[tuple[Expr, str, tuple[str, ...]]] = []
        for s in sections:
            # parents are resolved after all names are known (forward references are fine)
            names_first += self.typed_list(s[1:], "a type name", s, lambda t: str(t), self._type_name)
        first_at: dict[str, Expr] = {}
        for node, n, parents in names_first:
            if n == OBJECT_TYPE and parents != (OBJECT_TYPE,):
                raise self.error(node, f"'object' is the root type: it cannot be declared as a subtype of "
                                       f"{' and '.join(quote(p) for p in parents)}")
            if n in first_at:
                first = first_at[n]
                self.warn(node, f"type {quote(n)} is declared twice (first at {first.line}:{first.column}); "
                                "read as a subtype of every parent given")
            first_at[n] = first_at.get(n, node)
            self.type_parents.update((p, None) for p in parents)
            if n != OBJECT_TYPE:
                self.types.setdefault(n, [])
        for node, n, parents in names_first:
            if n == OBJECT_TYPE:
                continue
            for p in parents:
                if p == n:
                    raise self.error(node, f"type {quote(n)} is declared as its own subtype")
                if p != OBJECT_TYPE and p not in self.types:
                    self.resolve_type(Token("SYMBOL", p, line=node.line, column=node.column))
                if p not in self.types[n]:
                    self.types[n].append(p)
        for ps in self.types.values():
            if not ps:
                ps.append(OBJECT_TYPE)
            elif len(ps) > 1 and OBJECT_TYPE in ps:
                ps.remove(OBJECT_TYPE)

    def _type_name(self, x: Expr, within: SList) -> str:
        return self.name(x, "a type name", within)

    def _constants(self, sections: list[SList]) -> dict[str, Object]:
        out: dict[str, Object] = {}
        for s in sections:
            for node, n, types in self.typed_list(s[1:], "a constant name", s, self.resolve_declared_type,
                                                  self.object_name):
                if n in out:
                    if out[n].types != types:
                        raise self.error(node, f"constant {quote(n)} is declared twice with different types")
                    continue
                out[n] = Object(n, types)
        return out

    def _predicate_decls(self, sections: list[SList]) -> dict[str, tuple[SList, tuple[Variable, ...]]]:
        out: dict[str, tuple[SList, tuple[Variable, ...]]] = {}
        for s in sections:
            for p in s[1:]:
                p = self.slist(p, "a predicate declaration '(name ?x - type ...)'", s)
                pname = self.name(p[0] if p else None, "a predicate name", p)
                if pname in ("and", "or", "not", "imply", "exists", "forall", "=", "when"):
                    raise self.error(p[0], f"{quote(pname)} cannot be declared as a predicate")
                params = self.variables(rest_of(p), self.resolve_type)
                if pname in out:
                    if len(out[pname][1]) != len(params):
                        raise self.error(p, f"predicate {quote(pname)} is declared twice "
                                            "with different arity")
                    self.warn(p, f"predicate {quote(pname)} is declared twice")
                    continue
                out[pname] = (p, params)
        return out

    def _functions(self, sections: list[SList]) -> dict[str, Function]:
        out: dict[str, Function] = {}
        for s in sections:
            items = s[1:]
            i = 0
            while i < len(items):
                f = self.slist(items[i], "a function declaration '(name ?x - type ...)'", s)
                fname = self.name(f[0] if f else None, "a function name", f)
                params = self.variables(rest_of(f), self.resolve_type)
                i += 1
                if i < len(items) and items[i] == "-":
                    t = items[i + 1] if i + 1 < len(items) else None
                    if not isinstance(t, Token):
                        raise self.expected(t, ("number",), s)
                    if t != "number":
                        raise self.error(t, f"object fluents are not supported: function {quote(fname)} "
                                            f"has type {quote(t)} (only '- number' functions, "
                                            "for action costs)")
                    i += 2
                out.setdefault(fname, Function(fname, params))
        return out

    # -- axioms and actions --------------------------------------------------------------
    def _check_stratified(self, axiom_nodes: list[tuple[SList, Axiom]]) -> None:
        """Fast Downward rejects axioms that are not stratifiable, and so do the planners here (when
        grounding); checked now, the error can point at an axiom of the cycle."""
        sources = {ax: (self.filename, s.line, s.column) for s, ax in reversed(axiom_nodes)}
        try:
            stratify([ax for _, ax in axiom_nodes], sources)
        except UnstratifiableAxiomsError as e:
            _, line, column = e.source or (self.filename, axiom_nodes[0][0].line, axiom_nodes[0][0].column)
            raise PDDLError(e.reason, self.filename, line, column) from e

    def _formulas(self, free_ok: bool = False) -> Formulas:
        names = set(self.types) | set(self.undeclared) | {OBJECT_TYPE}
        return Formulas(self, self.predicates, names, self.constants, self.resolve_type, free_ok)

    def _axiom(self, s: SList) -> list[Axiom]:
        if len(s) != 3:
            at = s[3] if len(s) > 3 else None
            raise self.expected(at, (), s, what="'(:derived (name ?x ...) formula)'" if at is None else "')'")
        head = self.slist(s[1], "an axiom head '(name ?x - type ...)'", s)
        pname = self.name(head[0] if head else None, "a derived predicate name", head)
        params = self.variables(rest_of(head), self.resolve_declared_type)
        pred = self.predicates[pname]  # declared, or added from the head before the bodies are read
        if len(params) != pred.arity:
            raise self.error(head[0], f"predicate {quote(pname)} takes {pred.arity} arguments, "
                                      f"got {len(params)}")
        # A repeated head variable (FD accepts it) becomes a fresh one equal to the first.
        head_vars: list[Variable] = []
        equalities: list[Formula] = []
        taken = {v.name for v in params}
        for v in params:
            if v in head_vars or any(h.name == v.name for h in head_vars):
                k = 2
                while f"{v.name}_{k}" in taken:
                    k += 1
                fresh = Variable(f"{v.name}_{k}", v.types)
                taken.add(fresh.name)
                self.warn(head, f"variable {v.name} repeats in the head of {quote(pname)}; "
                                f"read as {fresh.name} with (= {v.name} {fresh.name})")
                equalities.append(Equals(next(h for h in head_vars if h.name == v.name), fresh))
                head_vars.append(fresh)
            else:
                head_vars.append(v)
        scope = {v.name: v for v in head_vars}
        body = self._formulas(free_ok=True).formula(s[2], scope, s)
        if equalities:
            body = And((*equalities, body))
        return [Axiom(Atom(pred, tuple(head_vars)), body)]

    def _action(self, s: SList) -> Operator:
        name = self.name(s[1] if len(s) > 1 else None, "an action name", s)
        fields = self.keyed_fields(s, (":parameters", ":precondition", ":effect"), s, 2)
        params: tuple[Variable, ...] = ()
        if ":parameters" in fields:
            params = self.variables(self.slist(fields[":parameters"][1], "a parameter list '(?x - type ...)'",
                                               s), self.resolve_declared_type, unique="parameter")
        scope = {v.name: v for v in params}
        forms = self._formulas()
        pre: Formula = TRUE
        if ":precondition" in fields:
            pre = forms.formula(fields[":precondition"][1], scope, s)
        clauses: _Clauses = {}
        costs: list[tuple[Expr, Cost]] = []
        if ":effect" in fields:
            self._effect(fields[":effect"][1], s, forms, scope, (), TRUE, clauses, costs, 0)
        effects = tuple(EffectClause(tuple(add), tuple(dele), cond, vs)
                        for (vs, cond), (add, dele) in clauses.items() if add or dele)
        cost: Cost | None = None
        if costs:
            if len(costs) == 1:
                cost = costs[0][1]
            elif len(numbers := [c for _, c in costs if isinstance(c, (int, float))]) == len(costs):
                cost = sum(numbers)
            else:
                raise self.error(costs[1][0], "only one '(increase (total-cost) ...)' per action is "
                                              "supported when the cost is a function term")
        return Operator(name, params, pre, effects, cost)

    def _effect(self, x: Expr | None, within: SList, forms: Formulas, scope: dict[str, Variable],
                variables: tuple[Variable, ...], cond: Formula,
                clauses: _Clauses, costs: list[tuple[Expr, Cost]], depth: int) -> None:
        if not isinstance(x, SList):
            raise self.expected(x, (), within, what="an effect '(...)'")
        if depth > MAX_DEPTH:
            raise self.error(x, f"effect nested deeper than {MAX_DEPTH} levels")
        if not x:
            return
        head = x[0]
        if not isinstance(head, Token):
            raise self.expected(head, (), x,
                                what="an effect: a predicate name or 'and', 'not', 'forall', 'when'")
        h = str(head)
        if h == "and":
            for p in x[1:]:
                self._effect(p, x, forms, scope, variables, cond, clauses, costs, depth + 1)
            return
        if h == "forall":
            forms._arity(x, 2)
            vs = self.variables(self.slist(x[1], "a variable list '(?x - type ...)'", x), self.resolve_type,
                                unique="variable")
            inner = dict(scope)
            inner.update((v.name, v) for v in vs)
            self._effect(x[2], x, forms, inner, (*variables, *vs), cond, clauses, costs, depth + 1)
            return
        if h == "when":
            forms._arity(x, 2)
            c = forms.formula(x[1], scope, x, depth + 1)
            self._effect(x[2], x, forms, scope, variables, c if cond == TRUE else And((cond, c)), clauses,
                         costs, depth + 1)
            return
        if h in _NUMERIC_EFFECTS:
            self._numeric_effect(x, forms, scope, bool(variables) or cond != TRUE, costs)
            return
        negated = h == "not"
        target = x
        if negated:
            forms._arity(x, 1)
            target = self.slist(x[1], "an atom '(name ...)' after 'not'", x)
        atom = self._effect_atom(target, forms, scope)
        add, dele = clauses.setdefault((variables, cond), ({}, {}))
        (dele if negated else add)[atom] = None

    def _effect_atom(self, x: SList, forms: Formulas, scope: dict[str, Variable]) -> Atom:
        if not x or not isinstance(x[0], Token):
            raise self.expected(x[0] if x else None, (), x, what="a predicate name")
        h = str(x[0])
        pred = self.predicates.get(h)
        if pred is None:
            if h in forms.type_names:
                raise self.error(x[0], f"an effect cannot change the type {quote(h)}")
            if h == "=":
                raise self.error(x[0], "an effect cannot assert an equality")
            if h in ("or", "imply", "exists"):
                raise self.error(x[0], f"{quote(h)} is not allowed in an effect",
                                 ("and", "not", "forall", "when"))
            raise self.error(x[0], f"unknown predicate {quote(h)}: not declared in ':predicates'"
                                   f"{did_you_mean(h, self.predicates)}")
        if pred.kind is PredicateKind.DERIVED:
            raise self.error(x[0], f"derived predicate {quote(h)} cannot be changed by an action effect")
        return Atom(pred, forms.atom_args(x, pred, scope))

    def _numeric_effect(self, x: SList, forms: Formulas, scope: dict[str, Variable], nested: bool,
                        costs: list[tuple[Expr, Cost]]) -> None:
        forms._arity(x, 2)
        target, value = x[1], x[2]
        if not (x[0] == "increase" and isinstance(target, SList) and len(target) == 1
                and target[0] == "total-cost"):
            raise self.error(x[0], "numeric fluents are not supported (only '(increase (total-cost) ...)' "
                                   "action costs)")
        if nested:
            raise self.error(x[0], "action costs inside 'forall' or 'when' are not supported")
        cost: Cost
        if isinstance(value, SList):
            if not value or not isinstance(value[0], Token):
                raise self.expected(value[0] if value else None, (), value, what="a function name")
            fname = str(value[0])
            fn = self.functions.get(fname)
            if fn is None:
                raise self.error(value[0], f"unknown function {quote(fname)}: not declared in ':functions'"
                                           f"{did_you_mean(fname, self.functions)}")
            if len(value) - 1 != len(fn.parameters):
                raise self.error(value[0], f"function {quote(fname)} takes {len(fn.parameters)} arguments, "
                                           f"got {len(value) - 1}")
            cost = FunctionTerm(fname, tuple(forms.term(a, scope, value) for a in value[1:]))
        else:
            cost = self.number(value, x)
            if cost < 0:
                raise self.error(value, "action costs must not be negative")
        costs.append((x[0], cost))
