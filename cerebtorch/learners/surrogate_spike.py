r"""The spike with a surrogate derivative, and the release Purkinje cell run differentiably.

Forward, a spike is the Heaviside step of the margin :math:`m = v - \vartheta` (spike where
:math:`m \ge 0`, exactly :func:`cerebtorch.network.adaptive_threshold.adaptive_threshold_step`'s
``v >= threshold``). Backward, its derivative :math:`\delta(m)` is replaced by a smooth
*surrogate* :math:`\sigma'(m)`, one of two published forms with steepness :math:`k`
(``steepness``, per threshold unit):

- ``fast_sigmoid`` (SuperSpike, Zenke & Ganguli 2018; snnTorch's ``fast_sigmoid``):
  :math:`\sigma'(m) = 1 / (1 + k|m|)^2`, the derivative of :math:`m / (1 + k|m|)`;
- ``arctan`` (snnTorch's ``atan``, Fang et al. 2021):
  :math:`\sigma'(m) = (k/2) / (1 + (\pi k m / 2)^2)`, the derivative of
  :math:`\arctan(\pi k m / 2) / \pi + 1/2`.

:func:`surrogate_spike` with ``smooth=True`` replaces the forward by that antiderivative and
keeps the same hand-written backward, so that the backward is then the exact derivative of the
forward: the check mode in which ``torch.autograd.gradcheck`` holds the backward formula and
:func:`release_pc_run`'s BPTT through every step to finite differences. Training always runs the
Heaviside forward.

:func:`release_pc_run` is :meth:`~cerebtorch.network.neuron_model.NeuronModel.run` from the settled state written
with differentiable torch ops: the same per-step arithmetic in the same order, so its spikes and
margins equal the project's neuron's bit for bit. Without reset the membrane does not depend on
the spikes; the spikes act on later steps through the threshold jumps, and that is the path the
surrogate opens to the gradient. With ``reset`` the membrane's reset is a ``torch.where`` whose
choice is not differentiated (the reset value carries no gradient, as snnTorch's detached reset).
"""

from __future__ import annotations

import math

import torch

from cerebtorch.network.adaptive_threshold import AdaptiveThresholdParams

SURROGATES = ("fast_sigmoid", "arctan")
"""the surrogate derivatives :func:`surrogate_derivative` knows"""


def surrogate_derivative(margin: torch.Tensor, surrogate: str, steepness: float) -> torch.Tensor:
    r""":math:`\sigma'(m)` of the module docstring, elementwise (per threshold unit)."""
    if surrogate == "fast_sigmoid":
        return 1.0 / (1.0 + steepness * margin.abs()) ** 2
    if surrogate == "arctan":
        return (0.5 * steepness) / (1.0 + (0.5 * math.pi * steepness * margin) ** 2)
    raise ValueError(f"surrogate must be one of {SURROGATES}, got {surrogate!r}")


def surrogate_antiderivative(margin: torch.Tensor, surrogate: str, steepness: float) -> torch.Tensor:
    r"""The smooth function whose derivative is :func:`surrogate_derivative` (the check mode)."""
    if surrogate == "fast_sigmoid":
        return margin / (1.0 + steepness * margin.abs())
    if surrogate == "arctan":
        return torch.atan(0.5 * math.pi * steepness * margin) / math.pi + 0.5
    raise ValueError(f"surrogate must be one of {SURROGATES}, got {surrogate!r}")


class _SurrogateSpike(torch.autograd.Function):
    """Heaviside forward (or, in check mode, the surrogate's antiderivative), surrogate backward."""

    @staticmethod
    def forward(ctx, margin: torch.Tensor, surrogate: str, steepness: float, smooth: bool) -> torch.Tensor:
        ctx.save_for_backward(margin)
        ctx.surrogate, ctx.steepness = surrogate, steepness
        if smooth:
            return surrogate_antiderivative(margin, surrogate, steepness)
        return (margin >= 0).to(margin.dtype)

    @staticmethod
    def backward(ctx, grad_spikes: torch.Tensor):
        (margin,) = ctx.saved_tensors
        return grad_spikes * surrogate_derivative(margin, ctx.surrogate, ctx.steepness), None, None, None


def surrogate_spike(margin: torch.Tensor, surrogate: str = "fast_sigmoid", steepness: float = 10.0,
                    smooth: bool = False) -> torch.Tensor:
    """Spikes (..., N) in {0, 1} from margins (..., N), with the surrogate derivative; ``smooth``:
    the antiderivative instead of the step, the backward unchanged (check mode, module docstring)."""
    if surrogate not in SURROGATES:
        raise ValueError(f"surrogate must be one of {SURROGATES}, got {surrogate!r}")
    return _SurrogateSpike.apply(margin, surrogate, steepness, smooth)


def release_pc_run(drive: torch.Tensor, params: AdaptiveThresholdParams, dt_s: float,
                   surrogate: str = "fast_sigmoid", steepness: float = 10.0, smooth: bool = False
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """Drive (B, T) -> (spikes (B, T), margins (B, T)), differentiable through time.

    The cell starts settled at the first step's drive with its threshold at rest (as
    :func:`cerebtorch.network.purkinje.purkinje_spikes`), and each step is
    :func:`~cerebtorch.network.adaptive_threshold.adaptive_threshold_step`'s arithmetic with the spike
    replaced by :func:`surrogate_spike`.
    """
    params.check_dt(dt_s, "dt_s (release Purkinje cell)")
    d_m, d_th = params.decays(dt_s)
    rest, jump = params.threshold_rest, params.threshold_jump
    v = drive[:, 0]                                                   # (B,) settled state
    threshold = torch.full_like(v, rest)
    spikes, margins = [], []
    # elementwise, so scaling the whole drive at once is bit for bit the per-step product
    for scaled in (drive * (1.0 - d_m)).unbind(1):                    # (B,) per step
        v = v * d_m + scaled
        threshold = rest + (threshold - rest) * d_th
        margin = v - threshold
        spike = surrogate_spike(margin, surrogate, steepness, smooth)
        threshold = threshold + jump * spike
        if params.reset:
            v = torch.where(spike.detach() > 0, torch.full_like(v, params.v_reset), v)
        spikes.append(spike)
        margins.append(margin)
    return torch.stack(spikes, 1), torch.stack(margins, 1)            # (B, T) each
