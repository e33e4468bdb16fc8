"""Evaluation only: how well a learned classifier agrees with the best-matching oracle predicate.

Reads the oracle (domain predicates + classifiers) — never used by learning itself.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

from unipred_pddl.data import State
from unipred_pddl.pddl_io import read_domain


def best_oracle_match(env, classifier, states: Sequence[State]) -> tuple[str, float]:
    """(oracle predicate, possibly "not ..."-prefixed, agreement on every grounding of ``states``),
    matching parameter types up to argument order."""
    oracle = env.oracle()
    dom = read_domain(oracle.domain_path)
    res = classifier.probabilities_batch(list(states))
    best = ("", 0.0)
    for p in dom.predicates:
        if p.name not in oracle.classifiers:
            continue
        ptypes = [v.type for v in p.parameters]
        if sorted(ptypes) != sorted(classifier.types):
            continue
        fn = oracle.classifiers[p.name]
        # every order of the learned arguments that gives the oracle's types (same-type arguments
        # can be swapped: p(x, y) may be on(y, x))
        for perm in itertools.permutations(range(len(ptypes))):
            if [classifier.types[i] for i in perm] != ptypes:
                continue
            agree = total = 0
            for s, (groundings, probs) in zip(states, res, strict=True):
                for objs, pr in zip(groundings, probs, strict=True):
                    agree += int((pr >= 0.5) == fn(s, tuple(objs[i] for i in perm)))
                    total += 1
            if total:
                for name, frac in ((p.name, agree / total), ("not " + p.name, 1 - agree / total)):
                    if frac > best[1]:
                        best = (name, frac)
    return best
