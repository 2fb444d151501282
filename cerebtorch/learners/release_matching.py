r"""Output-matching plasticity for the release PC: what is taught is the PC's own response.

The paper's rule (:mod:`cerebtorch.network.plasticity`) moves each PF weight toward the release
command seen while the PF was active, so the *drive* comes to peak at a kept release; but the
release is drawn from the PC's *output*, which is the drive after the membrane's low-pass, the
adaptive threshold and the escape-noise read-out. Where that output peaks relative to the drive
depends on every gain, time constant and width of the path, so the next trial's releases sit off
the kept one by a configuration-dependent offset (the drift).

This rule compares instead the PC's own normalised release distribution with the normalised
release command on the same trial and changes each synapse by its contribution to the membrane
(its postsynaptic potential, the PF input filtered by the membrane), so that at the rule's fixed
point the PC's output has the command's moments: for learner ``b``, PF ``i``,

.. math::

    \Delta w_i = s\,g^E \sum_t \psi_i(t)\,\big(\hat e(t) - \hat p(t)\big),\qquad
    \Delta v_k = -s\,g^I \sum_t \psi^I_k(t)\,\big(\hat e(t) - \hat p(t)\big),

    s = \frac{\rho\,\beta}{\bar k},\qquad
    \bar k = \frac1T\sum_t \Big(g^{E\,2}\sum_i \psi_i(t)^2 + g^{I\,2}\sum_k \psi^I_k(t)^2\Big),

with :math:`\hat e` the release command (Gaussian of width ``release_ab_sigma_s`` around the
release) and :math:`\hat p` the PC's noise-free spike probability, each normalised over the swing;
:math:`\psi` the PSP of each normalised PF trace (:func:`membrane_features`). The change of the
margin it causes at the release is about :math:`\rho\beta`, i.e. the log-probability of the kept
release rises by about :math:`\rho` whatever the gains, the noise width or the encoding
(normalised LMS). Pre x command is LTP, pre x the PC's own output is LTD: delta-rule-like and local
to the synapse, its PC and the PC's AB and CF. After a miss the climbing fibre turns the sign
(rate ``-rho_miss``): CF + PF activity at the missed release depresses, a restoring force that
pushes releases off the window's edges.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from cerebtorch.network.backend import kernel_thread_budget, kernels


def membrane_features(traces: torch.Tensor, tau_membrane_s: float, dt_s: float) -> torch.Tensor:
    """PSPs (T, n) of PF inputs (T, n): the inputs low-pass filtered as the membrane filters its
    drive, ``psi_t = d psi_{t-1} + (1 - d) x_t`` with ``d = exp(-dt / tau_m)``, starting at
    ``psi_0 = x_0`` (the membrane starts at the equilibrium of its first drive)."""
    d = math.exp(-dt_s / tau_membrane_s)
    out = torch.empty_like(traces)
    acc = traces[0].clone()
    out[0] = acc
    for t in range(1, traces.shape[0]):
        acc.mul_(d).add_(traces[t], alpha=1.0 - d)
        out[t] = acc
    return out


def normalised_command(t_s: torch.Tensor, release_time_s: torch.Tensor, sigma_s: float,
                       dt_s: float) -> torch.Tensor:
    """Release command over the swing's steps, (B,) release times -> (B, T) summing to 1.

    Step ``k`` covers ``[t_k, t_k + dt)``, so the command is evaluated at the step's middle."""
    z = ((t_s[None, :] + 0.5 * dt_s) - release_time_s[:, None]) / sigma_s
    e = torch.exp(-0.5 * z * z)
    return e / e.sum(-1, keepdim=True).clamp(min=torch.finfo(e.dtype).tiny)


def normalised_output(margin: torch.Tensor, beta: float) -> torch.Tensor:
    """The PC's noise-free spike probability ``min(1, exp(margin / beta))`` (B, T), normalised."""
    p = torch.exp(torch.clamp(margin / beta, max=0.0))
    return p / p.sum(-1, keepdim=True).clamp(min=torch.finfo(p.dtype).tiny)


def matching_update(error: torch.Tensor, psi_exc: torch.Tensor, psi_inh: torch.Tensor,
                    signed_rate: torch.Tensor, gain_exc: float, gain_inh: float, beta: float,
                    k_bar: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(dw_exc (n_g, n_gc), dw_inh (n_g, n_sc)) from ``error = e_hat - p_hat`` (n_g, T), the
    swing's PSPs (T, n_gc), (T, n_sc) and each learner's signed rate (n_g,) (+rho kept,
    -rho_miss after a miss, 0 no change)."""
    scale = (signed_rate * beta / k_bar)[:, None]                                 # (n_g, 1)
    lo, hi = support(error)
    error = error[:, lo:hi]
    return (scale * gain_exc * (error @ psi_exc[lo:hi]), -scale * gain_inh * (error @ psi_inh[lo:hi]))


SUPPORT_TOLERANCE = 1e-4
"""steps whose |error| is below this fraction of the largest are left out of the sums"""


def support(error: torch.Tensor) -> tuple[int, int]:
    """The steps [lo, hi) outside which every learner's error (n_g, T) is below
    ``SUPPORT_TOLERANCE`` of its largest: the sums over the swing need only these (a learned
    distribution is a few ms wide), and a contiguous range of rows is read without a copy."""
    a = error.abs()
    steps = (a >= SUPPORT_TOLERANCE * a.amax(-1, keepdim=True)).any(0).nonzero()
    return int(steps[0]), int(steps[-1]) + 1


def mean_kernel(psi_exc: torch.Tensor, psi_inh: torch.Tensor, gain_exc: float, gain_inh: float) -> float:
    """k_bar: the mean over the swing of the PC input vector's squared norm (see module doc)."""
    k = gain_exc ** 2 * (psi_exc * psi_exc).sum(-1) + gain_inh ** 2 * (psi_inh * psi_inh).sum(-1)
    return float(k.mean().clamp(min=torch.finfo(k.dtype).tiny))


KERNEL_HALF_WIDTH = 8.0
"""a release kernel is evaluated within this many widths of the release (beyond, exp(-32) ~ 1e-14)"""


def kernel_window(t_s: torch.Tensor, release_time_s: torch.Tensor, sigma_s: float, dt_s: float
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """The release kernel of :func:`normalised_command` where it is not negligible: steps ``rows``
    (B, L) int64 within ``KERNEL_HALF_WIDTH`` widths of each release (clamped to the swing) and the
    kernel there (B, L), normalised over the window, 0 at steps the clamp repeats or off the swing."""
    T = t_s.shape[0]
    half = int(math.ceil(KERNEL_HALF_WIDTH * sigma_s / dt_s))
    centre = torch.floor((release_time_s - t_s[0]) / dt_s).long()                  # (B,) the release step
    rows = centre[:, None] + torch.arange(-half, half + 1, device=t_s.device)       # (B, L)
    valid = (rows >= 0) & (rows < T)
    rows = rows.clamp(0, T - 1)
    z = ((t_s[rows] + 0.5 * dt_s) - release_time_s[:, None]) / sigma_s
    e = torch.where(valid, torch.exp(-0.5 * z * z), torch.zeros_like(z))
    return rows, e / e.sum(-1, keepdim=True).clamp(min=torch.finfo(e.dtype).tiny)


def gated_teacher(e_hat: torch.Tensor, p_hat: torch.Tensor, mix: float) -> torch.Tensor:
    r"""The teacher :math:`q = \mu\,\hat e + (1-\mu)\,\mathrm{normalise}(\hat e\,\hat p)` (B, T):
    the release kernel, partly gated by the PC's own output so that repeated kept releases sharpen
    the learned distribution below the kernel's width."""
    gated = e_hat * p_hat
    gated = gated / gated.sum(-1, keepdim=True).clamp(min=torch.finfo(gated.dtype).tiny)
    return mix * e_hat + (1.0 - mix) * gated


def uncertainty(e_hat: torch.Tensor, p_hat: torch.Tensor) -> torch.Tensor:
    r""":math:`u = \max(0, \log(\max_t \hat e / \max_t \hat p))` (B,), in nats: how much broader the
    PC's output is than the release kernel (about :math:`\log(T\,\hat e_{max})` for an untrained,
    uniform output, 0 once the output is as sharp as the kernel)."""
    peak_p = p_hat.amax(-1).clamp(min=torch.finfo(p_hat.dtype).tiny)
    return torch.log(e_hat.amax(-1) / peak_p).clamp(min=0.0)


def learner_supports(error: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Each learner's own support ``[lo, hi)`` (B,) int64: the steps outside which its error (B, T)
    is below ``SUPPORT_TOLERANCE`` of its largest (an all-zero row gives ``lo = hi = 0``)."""
    a = error.abs()
    inside = a >= SUPPORT_TOLERANCE * a.amax(-1, keepdim=True)
    inside &= a > 0
    T = error.shape[-1]
    any_inside = inside.any(-1)
    lo = inside.to(torch.uint8).argmax(-1)
    hi = T - inside.flip(-1).to(torch.uint8).argmax(-1)
    zero = torch.zeros_like(lo)
    return torch.where(any_inside, lo, zero), torch.where(any_inside, hi, zero)


# ---------------------------------------------------------------------------- the compiled twins (CPU)
def live_steps(psi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """First and last step (n,) int64 at which each fibre's PSP (T, n) is at least the dtype's
    epsilon times its own peak: a sum over other steps changes that fibre's synapse by less than
    its rounding."""
    live = psi >= torch.finfo(psi.dtype).eps * psi.amax(0, keepdim=True)
    T = psi.shape[0]
    return live.to(torch.uint8).argmax(0), T - 1 - live.flip(0).to(torch.uint8).argmax(0)


def membrane_features_cpu(traces: torch.Tensor, decay: float) -> torch.Tensor:
    """:func:`membrane_features` by its compiled twin (``decay`` = exp(-dt / tau_m)), on the CPU."""
    with kernel_thread_budget():
        return torch.from_numpy(kernels().release_matching.membrane(traces.detach().contiguous().numpy(), decay))


def learn_cpu(features, trial, rule, gains, learners: np.ndarray, w_exc: torch.Tensor, w_inh: torch.Tensor,
              excitability: torch.Tensor) -> np.ndarray:
    """The self-timed release-PC learning of learners ``learners`` (n,) on one swing by its compiled
    twin (:mod:`cerebtorch.network.kernels.release_matching`), in place into ``w_exc``, ``w_inh``
    and ``excitability``; (n,) bool, True where every weight written is finite. The tensors are
    written through NumPy views, so their version counters are advanced here, as a torch op's would be."""
    try:
        with kernel_thread_budget():
            return kernels().release_matching.learn(features, trial, rule, gains, learners, w_exc.numpy(),
                                                    w_inh.numpy(), excitability.numpy())
    finally:
        for tensor in (w_exc, w_inh, excitability):
            torch.autograd.graph.increment_version(tensor)
