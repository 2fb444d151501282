r"""Ascending-branch–parallel-fibre LTP, bounded, accumulated as pending and gated by the CF.

The rule (for one learner, PF :math:`i`, Purkinje cell :math:`j`) is a Hebbian *instar* rule
gated by ascending-branch activity:

.. math::

    \Delta w_{ij} = \eta_j\,dt \sum_t x_i(t)\,\mathbb 1[a_j(t) > 0]\,\big(a_j(t) - w_{ij}\big)

with :math:`x_i` the PF trace (0..1), :math:`a_j` the AB input (0..1). The product
:math:`x_i a_j` is the Hebbian AB–PF correlation (LTP); the :math:`-x_i w_{ij}` term is
heterosynaptic depression of active PFs while the AB is active, which bounds the weights: each
update moves :math:`w_{ij}` a fraction :math:`\kappa_{ij} = \min(1, \eta_j G_{ij})` of the way
to the AB value seen while PF :math:`i` was active,

.. math::

    w_{ij} \leftarrow w_{ij} + \kappa_{ij}\Big(\frac{A_{ij}}{G_{ij}} - w_{ij}\Big),\qquad
    A_{ij} = dt\sum_t x_i a_j,\quad G_{ij} = dt \sum_t x_i \mathbb 1[a_j > 0],

a convex combination, so :math:`0 \le w \le 1` holds exactly and nothing can run away (the
``min(1, ·)`` caps the rate where a PF is active for long). Its fixed point
:math:`w_{ij} = E[a_j \mid x_i]` makes the PC's normalised PF drive a kernel-regression estimate
of its AB signal: a state PC comes to track its variable, and the release PC comes to fire where
committed releases happened. No AB activity (:math:`a_j \equiv 0`) means no change at all.

Inhibitory (stellate) synapses learn by the same rule toward the complement :math:`1 - a_j`
(strong inhibition where the AB is quiet, weak where it is active), so both excitatory and
inhibitory weights carry the learned pattern (paper Fig. 3D).

The change is returned as a tensor and applied by a separate call, so the climbing fibre can
discard it: :func:`commit` with ``keep=False`` leaves the weights bit-for-bit as they were.
"""

from __future__ import annotations

import torch



def ab_pf_ltp(pf_trace: torch.Tensor, ab: torch.Tensor, w: torch.Tensor, rate_per_s: torch.Tensor,
              dt_s: float, complement: bool = False) -> torch.Tensor:
    """Pending weight change of the instar AB–PF rule.

    Args:
        pf_trace: (B, T, n_pf) presynaptic traces in [0, 1].
        ab: (B, T, n_pc) ascending-branch input in [0, 1] (0 = silent).
        w: (B, n_pf, n_pc) current weights in [0, 1].
        rate_per_s: (n_pc,) learning rate eta per PC.
        complement: learn toward ``1 - ab`` (inhibitory synapses).
    Returns:
        dw (B, n_pf, n_pc); ``w + dw`` stays in [0, 1].
    """
    gate = (ab > 0).to(pf_trace.dtype)
    target = gate - ab if complement else ab                                   # (B, T, n_pc)
    A = dt_s * torch.bmm(pf_trace.transpose(1, 2), target)                     # (B, n_pf, n_pc)
    G = dt_s * torch.bmm(pf_trace.transpose(1, 2), gate)                       # (B, n_pf, n_pc)
    return instar_update(A, G, w, rate_per_s)


def instar_update(A: torch.Tensor, G: torch.Tensor, w: torch.Tensor, rate_per_s: torch.Tensor
                  ) -> torch.Tensor:
    """``dw = kappa (A/G - w)``, ``kappa = min(1, eta G)``; zero where ``G == 0``. Shapes as ``w``."""
    kappa = (rate_per_s.to(w.dtype) * G).clamp(max=1.0)
    mean_ab = A / G.clamp(min=torch.finfo(w.dtype).tiny)
    return torch.where(G > 0, kappa * (mean_ab - w), torch.zeros_like(w))


def cf_ltd(pf_at_release: torch.Tensor, w: torch.Tensor, rate_per_s: float) -> torch.Tensor:
    r"""Climbing-fibre LTD (the classic Marr–Albus ablation): ``dw = -min(1, eta X) w``.

    ``pf_at_release`` (B, n_pf) is :math:`X_i = dt \sum_t x_i(t) e(t)`, PF activity weighted by
    the release command :math:`e(t)` around the release; applied after a miss, it depresses the
    synapses that were active when the ball was let go. Returns dw (B, n_pf); ``w + dw`` stays in
    [0, w].
    """
    return -(rate_per_s * pf_at_release).clamp(max=1.0) * w


@torch.no_grad()
def commit(w: torch.Tensor, dw: torch.Tensor, keep: torch.Tensor) -> None:
    """Apply ``dw`` in place where ``keep`` (B, n_pc) is true; elsewhere ``w`` is untouched.

    ``torch.where`` rather than ``w += keep * dw`` so that a discarded change leaves the weights
    bit-for-bit as they were (no ``-0.0``, no NaN from ``0 * inf``). Clamped to [0, 1] against
    rounding.
    """
    w.copy_(torch.where(keep[:, None, :], (w + dw).clamp_(0.0, 1.0), w))
