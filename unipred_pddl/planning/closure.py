"""Compiled derived closure: ground axiom rules evaluated stratum by stratum on bitset states.

A ground rule is ``head <- pos & ~neg`` over atom bits (disjunctions and quantifiers were split
into several rules and auxiliary atoms when grounding). Within a stratum, negative conditions
only mention lower strata, so they are fixed once the stratum starts. Each stratum is evaluated
in one of two ways, chosen when grounding:

- *ordered*: the positive dependencies among the stratum's atoms are acyclic, so one pass over
  the rules in topological order of their heads reaches the fixpoint;
- *counting* (recursive axioms, e.g. psr's ``upstream``): semi-naive propagation. Rules without
  same-stratum atoms fire first; each newly derived atom then decrements a counter of the rules
  that wait for it (their lower-stratum conditions are checked once, at the first touch), and a
  rule fires when its counter reaches zero.

The closure always starts from the basic atoms only (all derived bits cleared), so a derived
atom whose support disappeared after an action is gone in the successor state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .bitset import bits


@dataclass
class Stratum:
    rules: list[tuple[int, int, int]] = field(default_factory=list)  # (head index, pos mask, neg mask)
    atoms: set[int] = field(default_factory=set)
    # filled by finalize()
    ordered: list[tuple[int, int, int]] | None = None  # (head bit, pos, neg)
    heads: list[int] = field(default_factory=list)
    ext_pos: list[int] = field(default_factory=list)
    negs: list[int] = field(default_factory=list)
    n_internal: list[int] = field(default_factory=list)
    watchers: dict[int, list[int]] = field(default_factory=dict)
    cyclic_atoms: set[int] = field(default_factory=set)
    base_rules: list[int] = field(default_factory=list)  # counting mode: rules with no same-stratum atom
    watch_list: list[tuple[int, ...]] = field(default_factory=list)  # watchers by atom index
    read_mask: int = 0  # every atom a rule of this stratum looks at
    atom_mask: int = 0  # the atoms this stratum derives

    def finalize(self) -> None:
        """Choose ordered or counting evaluation; find atoms on positive cycles."""
        atoms = self.atoms
        for _, pos, neg in self.rules:
            self.read_mask |= pos | neg
        for a in atoms:
            self.atom_mask |= 1 << a
        internal: list[list[int]] = []
        succ: dict[int, list[int]] = {a: [] for a in atoms}
        for h, pos, _ in self.rules:
            ins = [a for a in bits(pos) if a in atoms]
            internal.append(ins)
            for a in ins:
                succ[a].append(h)
        sccs = _tarjan(atoms, succ)
        topo = list(reversed(sccs))
        cyclic: set[int] = set()
        for comp in sccs:
            if len(comp) > 1 or comp[0] in succ[comp[0]]:
                cyclic.update(comp)
        self.cyclic_atoms = cyclic
        if not cyclic:
            rank = {a: i for i, comp in enumerate(topo) for a in comp}
            order = sorted(range(len(self.rules)), key=lambda r: rank[self.rules[r][0]])
            self.ordered = [(1 << self.rules[r][0], self.rules[r][1], self.rules[r][2]) for r in order]
            return
        self.ordered = None
        for ri, ((h, pos, neg), ins) in enumerate(zip(self.rules, internal, strict=True)):
            ext = pos
            for a in ins:
                ext &= ~(1 << a)
            self.heads.append(h)
            self.ext_pos.append(ext)
            self.negs.append(neg)
            self.n_internal.append(len(ins))
            if not ins:
                self.base_rules.append(ri)
            for a in ins:
                self.watchers.setdefault(a, []).append(ri)
        top = max(self.atoms, default=-1) + 1
        self.watch_list = [tuple(self.watchers.get(a, ())) for a in range(top)]

    def close(self, s: int) -> int:
        if self.ordered is not None:
            for hb, pos, neg in self.ordered:
                if s & pos == pos and not s & neg:
                    s |= hb
            return s
        heads, ext_pos, negs = self.heads, self.ext_pos, self.negs
        n_int, watchers = self.n_internal, self.watch_list
        queue: list[int] = []
        for ri in self.base_rules:
            ext = ext_pos[ri]
            if s & ext == ext and not s & negs[ri]:
                h = heads[ri]
                if not (s >> h) & 1:
                    s |= 1 << h
                    queue.append(h)
        # rules waiting for same-stratum atoms are looked at only when one of those atoms is
        # derived; their other conditions are fixed within the stratum, so checking them once
        # at that first touch is enough (count -1: they cannot fire in this state)
        count = [-2] * len(heads)  # -2 untouched, -1 cannot fire here, else atoms still missing
        while queue:
            a = queue.pop()
            for ri in watchers[a]:
                c = count[ri]
                if c == -2:
                    ext = ext_pos[ri]
                    if s & ext != ext or s & negs[ri]:
                        count[ri] = -1
                        continue
                    c = n_int[ri]
                elif c < 0:
                    continue
                c -= 1
                count[ri] = c
                if c == 0:
                    h = heads[ri]
                    if not (s >> h) & 1:
                        s |= 1 << h
                        queue.append(h)
        return s


def _tarjan(nodes: set[int], succ: dict[int, list[int]]) -> list[list[int]]:
    """Strongly connected components (iterative Tarjan), in reverse topological order."""
    index: dict[int, int] = {}
    low: dict[int, int] = {}
    on_stack: set[int] = set()
    stack: list[int] = []
    out: list[list[int]] = []
    counter = 0
    for root in sorted(nodes):
        if root in index:
            continue
        work = [(root, 0)]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, i = work[-1]
            nbrs = succ.get(v, [])
            if i < len(nbrs):
                work[-1] = (v, i + 1)
                w = nbrs[i]
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    u = work[-1][0]
                    low[u] = min(low[u], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    out.append(comp)
    return out


class DerivedClosure:
    """All strata of a ground task; ``close`` maps a state to its closed state."""

    def __init__(self, strata: list[Stratum], basic_mask: int) -> None:
        self.strata = strata
        self.basic_mask = basic_mask
        self.trivial = not any(st.rules for st in strata)

    def close(self, s: int) -> int:
        s &= self.basic_mask
        if self.trivial:
            return s
        for st in self.strata:
            if st.rules:
                s = st.close(s)
        return s

    def close_from(self, parent: int, s: int) -> int:
        """``close(s)`` for a successor of the closed state ``parent``: a stratum none of whose
        inputs changed keeps the parent's atoms (exact: a stratum is a function of its inputs)."""
        s &= self.basic_mask
        if self.trivial:
            return s
        changed = s ^ (parent & self.basic_mask)
        for st in self.strata:
            if not st.rules:
                continue
            old = parent & st.atom_mask
            if not changed & st.read_mask:
                s |= old
                continue
            s = st.close(s)
            changed |= (s & st.atom_mask) ^ old
        return s
