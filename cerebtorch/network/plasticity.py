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

Compiled twins (:mod:`cerebtorch.network.kernels.plasticity`): :func:`ltp_commit` fuses the
instar change and its commit over every learner of a trial, :func:`all_finite` checks the weights.
"""

from __future__ import annotations

import torch

from cerebtorch.network.backend import array_dtype, kernel_thread_budget, kernels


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


# ---------------------------------------------------------------------------- the compiled twins (CPU)
def pack_ltp_swings(swings, dtype: torch.dtype):
    """Lay out ``swings``, a sequence of ``(act_e, tr_e, act_i, tr_i, G_exc, A_exc, G_inh, A_inh)``
    (see :func:`ltp_commit`), for one kernel call: a
    :class:`cerebtorch.network.kernels.plasticity.LtpSwings`; their floats must be CPU ``dtype``."""
    arrays = []
    for act_e, tr_e, act_i, tr_i, G_exc, A_exc, G_inh, A_inh in swings:
        tr_e, tr_i = tr_e.contiguous(), tr_i.contiguous()
        if any(x.dtype != dtype or x.device.type != "cpu" for x in (tr_e, tr_i, G_exc, A_exc, G_inh, A_inh)):
            raise ValueError(f"ltp_commit: a swing's traces, G and A must be CPU {dtype}, like the weights")
        arrays.append((act_e.contiguous().numpy(), tr_e.numpy(), act_i.contiguous().numpy(), tr_i.numpy(),
                       G_exc.numpy(), A_exc.numpy(), G_inh.numpy(), A_inh.numpy()))
    return kernels().plasticity.pack_ltp_swings(arrays)


def ltp_commit(swings, who, window, weights, rates, keep: torch.Tensor, a0: float, dt_s: float) -> torch.Tensor:
    r"""The AB-PF instar change of the learners ``who`` = (learners, swing_of), learner
    ``learners[k]`` on swing ``swing_of[k]`` of ``swings`` (:func:`pack_ltp_swings`), committed in
    place into ``weights`` = (w_exc, w_inh) where ``keep`` (B, n_pc); one kernel call for all the
    trial's swings. ``rates`` = (rate_exc, rate_inh) (n_pc,), ``a0`` the spontaneous AB level.

    The arithmetic of :func:`cerebtorch.learners.ab_ltp.pending_grouped`, :func:`instar_update` and
    :func:`commit`, in the weights' dtype. A swing is ``(act_e, tr_e, act_i, tr_i, G_exc, A_exc,
    G_inh, A_inh)``. Only the active fibres take part: ``act_e`` and ``act_i`` (ascending int64)
    are the fibres with ``G > 0`` (a silent one's synapses do not change) and ``tr_e`` (R, n_act_e),
    ``tr_i`` (R, n_act_i) their traces
    (:meth:`~cerebtorch.learners.granule_swings.Swing.active_traces`). ``window`` = (rows, e),
    each (n, L): the rows of each learner's release window in its swing's traces and the release
    command there (0 off the swing). A synapse whose learner does not keep is written back
    unchanged, so a discarded change leaves it bit-for-bit as it was.

    Returns (n,) bool: True where every weight the kernel wrote for that learner is finite
    (checked as it writes them, instead of a scan of all the weights). The weights are written
    through NumPy views, so their version counters are advanced here, as a torch op's would be:
    :meth:`~cerebtorch.learners.cerebellar.CerebellarLearner.finite` keys its memo on them.
    """
    k, w_exc, w_inh = kernels(), *weights
    cast = array_dtype(w_exc.dtype)
    learners, swing_of = k.purkinje.check_learner_swings(*who, len(swings.n_rows), "ltp_commit")
    rows, e = window
    if rows.shape != e.shape or rows.shape[0] != len(learners):
        raise ValueError(f"ltp_commit: one window per learner, got {len(learners)} learners, rows "
                         f"{tuple(rows.shape)}, e {tuple(e.shape)}")
    if swings.held and swings.held[0].dtype != cast:
        raise ValueError(f"ltp_commit: the swings were laid out for torch.{swings.held[0].dtype}, the weights are "
                         f"{w_exc.dtype}")
    rate_exc, rate_inh = (r.contiguous().numpy() for r in rates)
    constants = k.plasticity.LtpConstants(rate_exc, rate_inh, keep.contiguous().numpy(), cast(a0), cast(1.0 - a0),
                                          cast(dt_s), cast(torch.finfo(w_exc.dtype).tiny), cast(0.0), cast(1.0))
    try:
        with kernel_thread_budget():
            finite = k.plasticity.ltp_commit(
                swings, k.plasticity.Windows(learners, swing_of, rows.contiguous().numpy(), e.contiguous().numpy()),
                k.purkinje.Weights(w_exc.numpy(), w_inh.numpy()), constants)
    finally:                              # written, or partly written if the kernel raised
        torch.autograd.graph.increment_version(w_exc)
        torch.autograd.graph.increment_version(w_inh)
    return torch.from_numpy(finite)


def all_finite(*weights: torch.Tensor) -> torch.Tensor:
    """(B,) True where every entry of each (B, ...) CPU tensor is finite; one pass, no temporaries."""
    with kernel_thread_budget():
        out = kernels().plasticity.all_finite(*(w.detach().reshape(w.shape[0], -1).numpy() for w in weights))
    return torch.from_numpy(out)
