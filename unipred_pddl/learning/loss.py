"""The effect-supervised loss of the paper (after IVNTR), its validation form and the score.

For one transition (x, C, x') and a predicate ψ with P ground atoms, let v̂, v̂' ∈ [0,1]^P be the
classifier's probabilities in x and x', t = t^{ψ,C} ∈ {-1,0,1,F}^P the ground effect vector
(F = ``FALSE_AFTER``), m0 = [t = 0] (unaffected atoms, S⁰), m1 = [|t| = 1] (affected atoms, S¹) and
mF = [t = F] (atoms an exclusive add deletes, Sᶠ; see ``effects``). Then

    L(x, x') = L_zero + L_one
    L_zero   = Σ_{p∈S⁰} JS(Bern(v̂_p) ‖ Bern(v̂'_p)) + Σ_{p∈Sᶠ} BCE(v̂'_p, 0)   (0 when both are empty)
    L_one    = (1/|S¹|) Σ_{p∈S¹} BCE([v̂_p, v̂'_p], [(1-t_p)/2, (1+t_p)/2])   (0 when S¹ is empty)

An atom of Sᶠ is one the paper's footnote would count as unaffected (it is not over the
controller's arguments); an exclusive add replaces its "unchanged" term by "false after": no
before term (most such atoms were false already, and whether one was true is what the classifier
has to find) and no JS term. It is reduced with S⁰ (summed by default; with
``js_reduction="mean"`` L_zero is divided by |S⁰| + |Sᶠ|), so an exclusive add scores the atoms it
touches the way the plain hypothesis scores them, only with another target.

How the paper's "JS(v̂⊙m0 ‖ v̂'⊙m0)" is made precise here: every atom is a Bernoulli variable; the
JS divergence of two Bernoullis with means a, b is

    JS(a, b) = ½ KL(a ‖ m) + ½ KL(b ‖ m),  m = (a + b)/2,
    KL(a ‖ m) = a log(a/m) + (1-a) log((1-a)/(1-m)),

in nats (so 0 ≤ JS ≤ log 2), and the divergence of the masked vectors is the *sum* of the atom-wise
divergences: a masked-out (affected) atom is 0 on both sides and contributes JS(0, 0) = 0, so the
sum over all P atoms of the masked vectors is the sum over S⁰. ``LossConfig(js_reduction="mean")``
averages over S⁰ instead (scale independent of the object count). The sum is the default because
it also trains better: with the mean, the few atoms a wrong classifier gets wrong in a transition
are diluted by the many it gets right (measured on Blocks ``on`` / ``¬on`` with 50 demonstrations,
100 epochs, 3 seeds: with the mean 1 of 6 runs ended below the acceptance threshold at lr 3e-3 and
none at lr 1e-3, with the sum 6 of 6 at both). BCE of a pair is the mean of
the two entries' binary cross-entropies (torch's default reduction): for an add (t = 1) the atom
should be false before and true after, for a delete the reverse; L_one averages over S¹ as in the
paper.

The dataset loss sums, over controllers C, the mean of L over C's transitions:
L^D = Σ_C E_{D_C}[L]; equivalently Σ_n w_n L_n with w_n = 1 / |D_{C(n)}|. The validation loss is the
same quantity on held-out transitions. Everything is computed from logits for numerical stability.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from .effects import FALSE_AFTER

LOG2 = math.log(2.0)


@dataclass(frozen=True)
class LossConfig:
    js_reduction: str = "sum"  # "sum" (literal masked-vector reading, the default) or "mean" over unaffected atoms

    def __post_init__(self) -> None:
        if self.js_reduction not in ("mean", "sum"):
            raise ValueError(f"js_reduction must be 'mean' or 'sum', got {self.js_reduction!r}")


def bernoulli_js(z0: torch.Tensor, z1: torch.Tensor) -> torch.Tensor:
    """Element-wise JS divergence (nats) of Bernoulli(sigmoid(z0)) and Bernoulli(sigmoid(z1))."""
    return _js_parts(z0, z1)[0].clamp_min(0.0)


def _js_parts(z0: torch.Tensor, z1: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The JS divergence before clamping its float error below 0, p = sigmoid(z0), q = sigmoid(z1) and logit m."""
    lp, lq = F.logsigmoid(z0), F.logsigmoid(z1)
    lnp, lnq = F.logsigmoid(-z0), F.logsigmoid(-z1)
    lm = torch.logaddexp(lp, lq) - LOG2
    lnm = torch.logaddexp(lnp, lnq) - LOG2
    p, q = lp.exp(), lq.exp()
    kl_p = p * (lp - lm) + (1 - p) * (lnp - lnm)
    kl_q = q * (lq - lm) + (1 - q) * (lnq - lnm)
    return 0.5 * (kl_p + kl_q), p, q, lm - lnm


def pair_bce(z0: torch.Tensor, z1: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Element-wise BCE([v̂, v̂'], [(1-t)/2, (1+t)/2]) (mean of the two entries)."""
    tf = t.to(z0.dtype)
    y0, y1 = (1 - tf) / 2, (1 + tf) / 2
    return 0.5 * (F.binary_cross_entropy_with_logits(z0, y0, reduction="none")
                  + F.binary_cross_entropy_with_logits(z1, y1, reduction="none"))


def per_transition_loss(z0: torch.Tensor, z1: torch.Tensor, t: torch.Tensor, segment: torch.Tensor,
                        num_segments: int, config: LossConfig = LossConfig()) -> torch.Tensor:
    """L(x, x') per transition.

    ``z0``, ``z1``: logits [..., R] of the atom rows before / after; ``t``: effect entries [..., R]
    (+1, -1, 0 or ``FALSE_AFTER``); ``segment``: int64 [R], the transition (0..num_segments-1) of each
    row. Returns [..., num_segments]. With gradients, the backward pass is the closed form of
    ``_EffectLoss`` (one node instead of the ~40 of the elementwise terms, which cost more than a
    small classifier's own forward and backward).
    """
    if torch.is_grad_enabled() and (z0.requires_grad or z1.requires_grad):
        out: torch.Tensor = _EffectLoss.apply(z0, z1, t, segment, num_segments, config.js_reduction == "mean")
        return out
    return _loss_and_slopes(z0, z1, t, segment, num_segments, config.js_reduction == "mean", False)[0]


def _loss_and_slopes(z0: torch.Tensor, z1: torch.Tensor, t: torch.Tensor, segment: torch.Tensor,
                     num_segments: int, js_mean: bool, slopes: bool
                     ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
    """The per-transition loss and, with ``slopes``, ∂L_seg(r)/∂z0_r and ∂L_seg(r)/∂z1_r per row:

        ∂JS/∂z0 = ½ p (1 - p) (z0 - logit m),   ∂JS/∂z1 = ½ q (1 - q) (z1 - logit m)
        ∂softplus(z1)/∂z1 = sigmoid(z1),   ∂BCE(z, y)/∂z = sigmoid(z) - y

    (p = sigmoid(z0), q = sigmoid(z1), m = (p + q) / 2; from dH(x)/dx = -logit x for the binary entropy H and
    JS = H(m) - (H(p) + H(q)) / 2), each scaled by its term's mask and reduction."""
    is_f = t == FALSE_AFTER
    is_1 = (t == 1) | (t == -1)
    m1 = is_1.to(z0.dtype)
    mf = is_f.to(z0.dtype)
    m0 = 1.0 - m1 - mf
    js_raw, p, q, logit_m = _js_parts(z0, z1)
    js = js_raw.clamp_min(0.0) * m0
    any_f = bool(is_f.any())
    if any_f:
        js = js + F.softplus(z1) * mf  # BCE(v̂', 0) = softplus(z')
        t = torch.where(is_1, t, torch.zeros_like(t))  # the pair BCE reads ±1 only (other rows are masked)
    bce = pair_bce(z0, z1, t) * m1
    shape = (*z0.shape[:-1], num_segments)

    def seg_sum(x: torch.Tensor) -> torch.Tensor:
        out = torch.zeros(shape, dtype=x.dtype, device=x.device)
        return out.index_add_(x.dim() - 1, segment, x)

    s0, s1 = seg_sum(js), seg_sum(bce)
    c0, c1 = seg_sum(m0 + mf), seg_sum(m1)
    zero_scale = 1.0 / c0.clamp_min(1.0) if js_mean else None
    one_scale = 1.0 / c1.clamp_min(1.0)
    loss = (s0 * zero_scale if zero_scale is not None else s0) + s1 * one_scale
    if not slopes:
        return loss, None, None
    on = (js_raw >= 0.0).to(z0.dtype) * m0  # clamp_min passes the gradient where it does not clamp
    tf = t.to(z0.dtype)
    a0 = 0.5 * p * (1 - p) * (z0 - logit_m) * on
    a1 = 0.5 * q * (1 - q) * (z1 - logit_m) * on
    if any_f:
        a1 = a1 + torch.sigmoid(z1) * mf
    if zero_scale is not None:
        zs = zero_scale.index_select(-1, segment)
        a0, a1 = a0 * zs, a1 * zs
    os_ = one_scale.index_select(-1, segment) * m1
    d0 = a0 + 0.5 * (p - (1 - tf) / 2) * os_
    d1 = a1 + 0.5 * (q - (1 + tf) / 2) * os_
    return loss, d0, d1


class _EffectLoss(torch.autograd.Function):
    """``per_transition_loss`` with its closed-form gradient (``_loss_and_slopes``)."""

    @staticmethod
    def forward(ctx: Any, z0: torch.Tensor, z1: torch.Tensor, t: torch.Tensor, segment: torch.Tensor,
                num_segments: int, js_mean: bool) -> torch.Tensor:
        loss, d0, d1 = _loss_and_slopes(z0, z1, t, segment, num_segments, js_mean, True)
        ctx.save_for_backward(d0, d1, segment)
        return loss

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        d0, d1, segment = ctx.saved_tensors
        g = grad.index_select(-1, segment)
        return g * d0, g * d1, None, None, None, None


def effect_loss(v0: Sequence[np.ndarray], v1: Sequence[np.ndarray], t: Sequence[np.ndarray],
                controllers: Sequence[str], config: LossConfig = LossConfig()) -> float:
    """The dataset loss L^D from probabilities (a reference for tests and small checks).

    ``v0[n]``, ``v1[n]``: probabilities of transition n's atoms before / after; ``t[n]`` its ground
    effect vector; ``controllers[n]`` its controller name.
    """
    eps = 1e-7
    per = []
    for a, b, tt in zip(v0, v1, t, strict=True):
        a = np.clip(np.asarray(a, np.float64), eps, 1 - eps)
        b = np.clip(np.asarray(b, np.float64), eps, 1 - eps)
        z0 = torch.as_tensor(np.log(a) - np.log1p(-a))
        z1 = torch.as_tensor(np.log(b) - np.log1p(-b))
        seg = torch.zeros(len(a), dtype=torch.int64)
        per.append(float(per_transition_loss(z0, z1, torch.as_tensor(np.asarray(tt)), seg, 1, config)[0]))
    total = 0.0
    for c in sorted(set(controllers)):
        vals = [p for p, cc in zip(per, controllers, strict=True) if cc == c]
        total += float(np.mean(vals))
    return total


def transition_weights(ctrl: np.ndarray, include: np.ndarray) -> np.ndarray:
    """w_n = 1/|D_{C(n)}| over the included transitions (0 elsewhere), so Σ_n w_n L_n = Σ_C E_C[L]."""
    w = np.zeros(ctrl.shape[0], np.float64)
    if include.any():
        ids, counts = np.unique(ctrl[include], return_counts=True)
        lut = dict(zip(ids.tolist(), counts.tolist(), strict=True))
        sel = np.nonzero(include)[0]
        w[sel] = [1.0 / lut[int(c)] for c in ctrl[sel]]
    return w


# -- scores -----------------------------------------------------------------------------------

def score_from_loss(loss: float, best: float = 5e-4, worst: float = 1.0) -> float:
    """Monotonic rescaling of a validation loss to a score in [0, 100].

    Log-linear between ``best`` (score 100; default a tenth of the paper's acceptance threshold
    0.005) and ``worst`` (score 0; log 2 ≈ 0.69 is what an uninformed classifier gets per term):
    losses span orders of magnitude, so equal loss ratios give equal score steps. With the
    defaults the acceptance threshold 0.005 scores ≈ 70.
    """
    if not math.isfinite(loss):
        return 0.0
    if loss <= best:
        return 100.0
    if loss >= worst:
        return 0.0
    return 100.0 * math.log(worst / loss) / math.log(worst / best)


def group_scores(losses: Sequence[float]) -> list[float]:
    """Linear normalisation across a candidate group (the paper's example): best 100, worst 0."""
    arr = np.asarray([x if math.isfinite(x) else np.nan for x in losses], np.float64)
    if arr.size == 0:
        return []
    lo, hi = np.nanmin(arr), np.nanmax(arr)
    if not math.isfinite(lo):
        return [0.0] * len(losses)
    if hi - lo <= 1e-12:
        return [100.0 if math.isfinite(x) else 0.0 for x in losses]
    return [0.0 if not math.isfinite(x) else float(100.0 * (hi - x) / (hi - lo)) for x in losses]
