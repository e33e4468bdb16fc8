"""The effect loss against hand-computed values, and the score."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from unipred_pddl.learning.effects import FALSE_AFTER
from unipred_pddl.learning.loss import (
    LossConfig,
    bernoulli_js,
    effect_loss,
    group_scores,
    pair_bce,
    per_transition_loss,
    score_from_loss,
    transition_weights,
)


def logit(p: float) -> float:
    return math.log(p / (1 - p))


def js_hand(a: float, b: float) -> float:
    m = (a + b) / 2

    def kl(x: float) -> float:
        return x * math.log(x / m) + (1 - x) * math.log((1 - x) / (1 - m))

    return 0.5 * kl(a) + 0.5 * kl(b)


def test_bernoulli_js_matches_hand_values() -> None:
    # JS(0.9, 0.1): m = 0.5; KL(0.9||0.5) = 0.9 ln 1.8 + 0.1 ln 0.2 = 0.368064...
    want = 0.9 * math.log(1.8) + 0.1 * math.log(0.2)
    got = float(bernoulli_js(torch.tensor(logit(0.9)), torch.tensor(logit(0.1))))
    assert got == pytest.approx(want, rel=1e-6)
    assert want == pytest.approx(0.3680642071684971, rel=1e-12)
    for a, b in [(0.3, 0.3), (0.2, 0.7), (0.999, 0.001)]:
        got = float(bernoulli_js(torch.tensor(logit(a), dtype=torch.float64),
                                 torch.tensor(logit(b), dtype=torch.float64)))
        assert got == pytest.approx(js_hand(a, b), abs=1e-12)
    # bounded by log 2 even for saturated logits, and gradients stay finite
    z = torch.tensor([40.0, -40.0], requires_grad=True)
    js = bernoulli_js(z[:1], z[1:])
    assert float(js.detach()) == pytest.approx(math.log(2), rel=1e-6)
    js.sum().backward()
    assert torch.isfinite(z.grad).all()


def test_pair_bce_targets_follow_add_and_delete() -> None:
    z0, z1 = torch.tensor([logit(0.2)]), torch.tensor([logit(0.6)])
    add = float(pair_bce(z0, z1, torch.tensor([1])))
    assert add == pytest.approx(0.5 * (-math.log(0.8) - math.log(0.6)), rel=1e-6)
    dele = float(pair_bce(z0, z1, torch.tensor([-1])))
    assert dele == pytest.approx(0.5 * (-math.log(0.2) - math.log(0.4)), rel=1e-6)


def test_per_transition_loss_hand_computed() -> None:
    # transition 0: atoms a (t=+1), b (t=0), c (t=0); transition 1: atom d (t=-1)
    v0 = [0.1, 0.3, 0.8, 0.7]
    v1 = [0.9, 0.4, 0.8, 0.2]
    t = [1, 0, 0, -1]
    z0 = torch.tensor([logit(p) for p in v0], dtype=torch.float64)
    z1 = torch.tensor([logit(p) for p in v1], dtype=torch.float64)
    seg = torch.tensor([0, 0, 0, 1])
    got = per_transition_loss(z0, z1, torch.tensor(t), seg, 2, LossConfig(js_reduction="mean"))
    bce_a = 0.5 * (-math.log(0.9) - math.log(0.9))
    l0 = (js_hand(0.3, 0.4) + js_hand(0.8, 0.8)) / 2 + bce_a
    bce_d = 0.5 * (-math.log(0.7) - math.log(0.8))
    assert got.tolist() == pytest.approx([l0, bce_d], abs=1e-12)
    summed = per_transition_loss(z0, z1, torch.tensor(t), seg, 2)  # the default: sum over S0
    assert float(summed[0]) == pytest.approx(js_hand(0.3, 0.4) + js_hand(0.8, 0.8) + bce_a, abs=1e-12)
    assert float(summed[1]) == pytest.approx(bce_d, abs=1e-12)
    # batched over hypotheses (leading dim) equals one at a time
    zz0, zz1 = torch.stack([z0, z1]), torch.stack([z1, z0])
    tt = torch.tensor([t, [0, 0, 1, 0]])
    both = per_transition_loss(zz0, zz1, tt, seg, 2)
    assert torch.allclose(both[1], per_transition_loss(z1, z0, tt[1], seg, 2))


def test_false_after_atoms_get_bce_after_only_hand_computed() -> None:
    # an exclusive add: atom a added (t=+1), b and c deleted by it (FALSE_AFTER; b was true before,
    # c already false), d unaffected (t=0); transition 1 has only unaffected atoms
    v0 = [0.2, 0.9, 0.1, 0.3, 0.6]
    v1 = [0.7, 0.2, 0.05, 0.4, 0.6]
    t = [1, FALSE_AFTER, FALSE_AFTER, 0, 0]
    z0 = torch.tensor([logit(p) for p in v0], dtype=torch.float64)
    z1 = torch.tensor([logit(p) for p in v1], dtype=torch.float64)
    seg = torch.tensor([0, 0, 0, 0, 1])
    bce_a = 0.5 * (-math.log(0.8) - math.log(0.7))
    false_b, false_c = -math.log(1 - 0.2), -math.log(1 - 0.05)  # BCE(v', 0); v before plays no role
    got = per_transition_loss(z0, z1, torch.tensor(t), seg, 2)
    assert got.tolist() == pytest.approx([js_hand(0.3, 0.4) + false_b + false_c + bce_a, 0.0], abs=1e-12)
    # with the mean, FALSE_AFTER atoms are averaged together with the unaffected ones
    mean = per_transition_loss(z0, z1, torch.tensor(t), seg, 2, LossConfig(js_reduction="mean"))
    assert float(mean[0]) == pytest.approx((js_hand(0.3, 0.4) + false_b + false_c) / 3 + bce_a, abs=1e-12)
    # the before value of a FALSE_AFTER atom does not matter; its after value does
    z0b = z0.clone()
    z0b[1:3] = torch.tensor([logit(0.01), logit(0.99)], dtype=torch.float64)
    assert torch.allclose(per_transition_loss(z0b, z1, torch.tensor(t), seg, 2), got)
    # the dataset reference (from probabilities) agrees
    ref = effect_loss([np.array(v0[:4])], [np.array(v1[:4])], [np.array(t[:4])], ["look"])
    assert ref == pytest.approx(float(got[0]), rel=1e-5)
    # batched: a plain hypothesis (JS on b, c) next to the exclusive one
    tt = torch.tensor([t, [1, 0, 0, 0, 0]])
    both = per_transition_loss(torch.stack([z0, z0]), torch.stack([z1, z1]), tt, seg, 2)
    plain = js_hand(0.9, 0.2) + js_hand(0.1, 0.05) + js_hand(0.3, 0.4) + bce_a
    assert both[:, 0].tolist() == pytest.approx([float(got[0]), plain], abs=1e-12)


def test_dataset_loss_sums_controller_means() -> None:
    v0 = [np.array([0.1]), np.array([0.2]), np.array([0.5])]
    v1 = [np.array([0.9]), np.array([0.2]), np.array([0.5])]
    t = [np.array([1]), np.array([1]), np.array([0])]
    got = effect_loss(v0, v1, t, ["pick", "pick", "move"])
    l_a = -math.log(0.9)
    l_b = 0.5 * (-math.log(0.8) - math.log(0.2))
    assert got == pytest.approx((l_a + l_b) / 2 + 0.0, rel=1e-6)
    w = transition_weights(np.array([0, 0, 1, 0]), np.array([True, True, True, False]))
    assert w.tolist() == [0.5, 0.5, 1.0, 0.0]


def test_scores_are_monotonic_and_bounded() -> None:
    losses = [1e-5, 5e-4, 0.005, 0.05, 0.5, 2.0, float("nan")]
    s = [score_from_loss(x) for x in losses]
    assert s[0] == 100.0 and s[1] == 100.0 and s[-2] == 0.0 and s[-1] == 0.0
    assert all(a >= b for a, b in itertools.pairwise(s[:-1]))
    assert 60 < score_from_loss(0.005) < 80
    assert group_scores([0.1, 0.2, 0.3]) == pytest.approx([100.0, 50.0, 0.0])


@pytest.mark.parametrize("js_reduction", ["sum", "mean"])
def test_the_closed_form_gradient_is_the_gradient_of_the_loss(js_reduction: str) -> None:
    """Training backpropagates through the closed-form slopes of ``_EffectLoss``; they must be the
    gradient of the elementwise terms (including equal logits, where JS is 0, and exclusive-add
    rows)."""
    from unipred_pddl.learning.loss import _loss_and_slopes

    gen = torch.Generator().manual_seed(0)
    h, r, n = 3, 30, 6
    z = torch.randn(h, 2 * r, dtype=torch.float64, generator=gen) * 4
    z[:, :4] = z[:, r:r + 4]
    t = torch.randint(-1, 2, (h, r), generator=gen)
    t[:, ::7] = FALSE_AFTER
    seg = torch.sort(torch.randint(0, n, (r,), generator=gen)).values
    cfg = LossConfig(js_reduction=js_reduction)
    w = torch.rand(h, n, dtype=torch.float64, generator=gen)
    za, zb = z.clone().requires_grad_(), z.clone().requires_grad_()
    fast = per_transition_loss(za[:, :r], za[:, r:], t, seg, n, cfg)
    plain = _loss_and_slopes(zb[:, :r], zb[:, r:], t, seg, n, js_reduction == "mean", False)[0]  # autograd
    assert torch.equal(fast, plain)
    (fast * w).sum().backward()
    (plain * w).sum().backward()
    assert za.grad is not None and zb.grad is not None
    assert torch.allclose(za.grad, zb.grad, atol=1e-12)
    assert float(za.grad.abs().max()) > 0.1
    assert torch.autograd.gradcheck(lambda x: per_transition_loss(x[:, :r], x[:, r:], t, seg, n, cfg),
                                    (z.clone().requires_grad_(),))
