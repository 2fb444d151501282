r"""The release: the release PC's AB command, and the release-time distribution read from it.

The release PC's ascending branch carries the release command around this trial's release time
:math:`t_r`, :math:`a(t) = a_0 + (1 - a_0)\exp(-(t - t_r)^2 / 2\sigma^2)` (:func:`release_ab`).

The paper's release is drawn from "the spike probability distribution of the release PC". The PC
is the noise-free neuron of :mod:`cerebtorch.network.purkinje`, read with escape noise: its
probability of firing at step t is
:math:`\min(1, e^{(v_t - \vartheta_t)/\beta})`. That, normalised over the swing and mixed with a
small uniform floor, is the release-time distribution. Each trial the membrane starts at the
equilibrium of its initial drive, so an untrained release PC (all weights zero, drive = bias)
has the same probability at every step: the uniform distribution.
"""

from __future__ import annotations

import torch

from cerebtorch.network.purkinje import PurkinjeParams

def release_ab(t_s: torch.Tensor, release_time_s: torch.Tensor, params: PurkinjeParams) -> torch.Tensor:
    """Release PC's AB input: (T,) swing times, (B,) release times -> (B, T) in [a_0, 1]."""
    z = (t_s[None, :] - release_time_s[:, None]) / params.release_ab_sigma_s
    a0 = params.ab_spontaneous
    return a0 + (1.0 - a0) * torch.exp(-0.5 * z * z)


def spike_probability(margin: torch.Tensor, beta: float) -> torch.Tensor:
    r"""Per-step spike probability under escape noise: :math:`\min(1, e^{(v - \vartheta)/\beta})`.

    ``margin`` (B, T) is :math:`v - \vartheta` of the noise-free neuron at each step's decision
    (:func:`cerebtorch.network.purkinje.purkinje_spikes`); ``beta``
    is the noise width in threshold units. Where the PC fires the probability is 1; below
    threshold it falls off exponentially, so the distribution covers the whole excited stretch of
    the swing (and a little around it) rather than only the first threshold crossing.
    """
    scaled = margin / beta
    if scaled.requires_grad:
        return torch.exp(torch.clamp(scaled, max=0.0))
    return scaled.clamp_(max=0.0).exp_()             # the same arithmetic in place: no (B, T) temporaries


def release_distribution(release_spikes: torch.Tensor, floor: float) -> torch.Tensor:
    """(B, T) release-PC spikes -> (B, T) probabilities over the swing's time steps.

    ``p = (1 - floor) * s / sum(s) + floor / T``, and uniform where the PC did not fire. ``s`` may
    also be graded (a firing probability per step); it is normalised by its own total either way.
    """
    return _release_distribution(release_spikes, floor, keep_output=False)[0]


def release_distribution_and_output(release_spikes: torch.Tensor, floor: float) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`release_distribution` and the normalised ``s / sum(s)`` it mixes the floor into (the
    release PC's own output, (B, T); uniform where the PC did not fire), the same values."""
    return _release_distribution(release_spikes, floor, keep_output=True)


def _release_distribution(release_spikes, floor, keep_output):
    uniform = 1.0 / release_spikes.shape[-1]
    total = release_spikes.sum(-1, keepdim=True)
    # clamp only guards the division where total == 0 (that branch is discarded by the where)
    learned = release_spikes / total.clamp(min=torch.finfo(release_spikes.dtype).tiny)
    if learned.requires_grad or keep_output:
        mixed = (1.0 - floor) * learned + floor * uniform
    else:                                            # the same arithmetic in place
        mixed = learned.mul_(1.0 - floor).add_(floor * uniform)
    fired = total > 0
    output = torch.where(fired, learned, uniform) if keep_output else None
    return torch.where(fired, mixed, uniform), output


def sample_release_step(probabilities: torch.Tensor, uniforms: torch.Tensor) -> torch.Tensor:
    """Inverse-CDF sampling: (B, T) probabilities, (B,) uniforms in [0, 1) -> (B,) step index.

    The uniforms come from each learner's own generator, so a learner's draw does not depend on
    which other learners share its batch.
    """
    cdf = probabilities.cumsum(-1)
    cdf = cdf / cdf[:, -1:]
    u = uniforms.to(cdf.dtype).reshape(-1, 1).contiguous()                      # (B, 1)
    idx = torch.searchsorted(cdf.contiguous(), u, right=True).squeeze(-1)
    return idx.clamp(max=probabilities.shape[-1] - 1)
