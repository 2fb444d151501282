r"""The AB–PF LTP of one trial, gathered from the learner's swings on each backend.

Three implementations of the same change (:mod:`cerebtorch.network.plasticity` holds the synapse's
math), chosen by the learner's backend (:func:`pending_change`): the straightforward one
(:func:`pending_reference`, per-learner traces), the grouped one (:func:`pending_grouped`,
per-swing sums plus a window around the release; needs a spontaneous AB level a_0 > 0) and, on
the CPU, one compiled pass fused with the commit (:func:`ltp_commit_compiled`). The tests hold them
to the same weights. The rules of :mod:`cerebtorch.learners.rules` call them.
"""

from __future__ import annotations

import functools
import math

import torch

from cerebtorch.learners.granule_swings import learners_by_swing
from cerebtorch.network.backend import Backend, note_fallback
from cerebtorch.network.plasticity import ab_pf_ltp, instar_update, ltp_commit, pack_ltp_swings
from cerebtorch.network.release import release_ab


def pending_change(learner):
    """The implementation of the AB–PF change for the learner's backend: :func:`pending_reference`
    on ``reference``, :func:`pending_grouped` on ``grouped`` and ``compiled`` (where the compiled
    rule fuses it with the commit). The grouped form needs a spontaneous AB level a_0 > 0; with
    a_0 = 0 the reference form runs instead, and says so once."""
    if learner.backend is Backend.REFERENCE:
        return pending_reference
    if learner.purkinje.ab_spontaneous > 0:
        return pending_grouped
    note_fallback("purkinje.ab_spontaneous", f"0 leaves the AB gate without the steady level that backend "
                  f"'{learner.backend.value}' sums per swing; the AB-PF LTP runs the reference rule (the same change)")
    return pending_reference


def release_burst(t_s: torch.Tensor, release_time_s: torch.Tensor, purkinje) -> torch.Tensor:
    """The release command e(t) (B, T), so that the release PC's AB is a_0 + (1 - a_0) e."""
    return (release_ab(t_s, release_time_s, purkinje) - purkinje.ab_spontaneous) / (1.0 - purkinje.ab_spontaneous)


def pending_reference(learner, groups, release_time):
    """(dw_exc, dw_inh, burst_exc) of AB–PF LTP from per-learner traces: the rule as written."""
    gran, stel = learner.expanded_traces(groups)
    t = groups[0][0].t_s
    dtype = learner.w_exc.dtype
    state = torch.empty(learner.n_learners, t.shape[0], learner.n_purkinje - 1, dtype=dtype, device=learner.device)
    for swing, idx in groups:
        state[idx] = swing.state_ab
    release = release_ab(t, release_time, learner.purkinje).to(dtype)         # (B, T)
    ab = torch.cat([release[..., None], state], dim=-1)                        # (B, T, n_pc)
    dt = learner.task_spec.dt_s
    burst = release_burst(t, release_time, learner.purkinje).to(dtype)         # (B, T)
    burst_exc = dt * torch.einsum("bt,btn->bn", burst, gran)
    return (ab_pf_ltp(gran, ab, learner.w_exc, learner.rate_exc, dt),
            ab_pf_ltp(stel, ab, learner.w_inh, learner.rate_inh, dt, complement=True), burst_exc)


@functools.lru_cache(maxsize=16)
def _window_offsets(half: int, device: torch.device) -> torch.Tensor:
    """``arange(-half, half + 1)`` on ``device``, made once (callers only read it)."""
    return torch.arange(-half, half + 1, device=device)


def release_window(learner, swing, release_time):
    """Each learner's release window on its swing: rows (n_g, L) clamped to the swing and the
    release command e (n_g, L) there, 0 off the swing (the Gaussian is negligible past 8 sigma)."""
    p, dt = learner.purkinje, learner.task_spec.dt_s
    offsets = _window_offsets(int(math.ceil(8 * p.release_ab_sigma_s / dt)), learner.device)  # (L,)
    T = swing.t_s.shape[0]
    steps = torch.round((release_time - swing.t_s[0]) / dt).long()              # (n_g,)
    rows = steps[:, None] + offsets                                               # (n_g, L)
    valid = (rows >= 0) & (rows < T)
    rows = rows.clamp(0, T - 1)
    e = torch.exp(-0.5 * ((swing.t_s[rows] - release_time[:, None]) / p.release_ab_sigma_s) ** 2)
    return rows, torch.where(valid, e, torch.zeros_like(e)).to(learner.w_exc.dtype)


def _all_windows(learner, groups, release_time):
    """Every learner's release window (:func:`release_window`) in one call, (B, L) rows and
    command, when all swings of the trial share one time grid (each learner's window is computed
    on its own, so it is the same as per group); None otherwise."""
    t_s = groups[0][0].t_s
    if len(groups) < 2 or not all(s.t_s is t_s or torch.equal(s.t_s, t_s) for s, _ in groups):
        return None
    return release_window(learner, groups[0][0], release_time)


def pending_grouped(learner, groups, release_time):
    """Same change as :func:`pending_reference`, from per-swing sums and a window around the release.

    With a spontaneous AB level a_0 > 0 the AB gate is 1 throughout, so G is the PF's summed
    trace (per swing), the state PCs' A is per swing too, and only the release command needs
    per-learner work: ``A = a_0 G + (1 - a_0) dt sum_t x(t) e(t)`` with the Gaussian ``e``
    non-negligible only within a few sigma of the release.
    """
    a0, dt = learner.purkinje.ab_spontaneous, learner.task_spec.dt_s
    A_e, G_e = torch.empty_like(learner.w_exc), torch.empty_like(learner.w_exc)
    A_i, G_i = torch.empty_like(learner.w_inh), torch.empty_like(learner.w_inh)
    burst_exc = torch.empty_like(learner.w_exc[..., 0])
    for swing, idx in groups:
        rows, e = release_window(learner, swing, release_time[idx])                # (n_g, L)
        gran, stel = (x.reshape(rows.shape + (-1,)) for x in swing.trace_rows(rows.reshape(-1)))
        b_e = dt * torch.einsum("gl,gln->gn", e, gran)                              # (n_g, n_gc)
        b_i = dt * torch.einsum("gl,gln->gn", e, stel)                              # (n_g, n_sc)
        burst_exc[idx] = b_e
        A_e[idx, :, 0] = a0 * swing.G_exc + (1.0 - a0) * b_e
        A_e[idx, :, 1:] = swing.A_exc
        G_e[idx] = swing.G_exc[:, None]
        A_i[idx, :, 0] = (1.0 - a0) * (swing.G_inh - b_i)
        A_i[idx, :, 1:] = swing.A_inh
        G_i[idx] = swing.G_inh[:, None]
    return (instar_update(A_e, G_e, learner.w_exc, learner.rate_exc),
            instar_update(A_i, G_i, learner.w_inh, learner.rate_inh), burst_exc)


def ltp_commit_compiled(learner, groups, release_time, keep) -> None:
    """:func:`pending_grouped` + :func:`commit` in one compiled pass over every swing's learners
    (CPU, AB LTP)."""
    dtype = learner.w_exc.dtype
    windows = _all_windows(learner, groups, release_time)
    held = all(swing.holds_traces for swing, _ in groups)
    swings, positions = None, None
    if held:                              # laid out once while the trials' swings are among them
        swings, positions = learner.laid_out("ltp", groups, lambda kept: pack_ltp_swings(
            [(*s.active_traces(), s.G_exc, s.A_exc, s.G_inh, s.A_inh) for s in kept], dtype))
    learners, swing_of = learners_by_swing(groups, positions)
    if held and windows is not None:      # each learner's window in one gather
        at = torch.from_numpy(learners).to(windows[0].device)
        rows, e = windows[0][at], windows[1][at]
    else:
        inputs, per_group = [], []
        for swing, idx in groups:
            rows, e = (windows[0][idx], windows[1][idx]) if windows else release_window(learner, swing,
                                                                                         release_time[idx])
            if swing.holds_traces:
                traces = swing.active_traces()
            else:                         # a one-off swing: its traces rebuilt in the windows only
                traces = swing.active_traces(rows.reshape(-1))
                rows = torch.arange(rows.numel(), device=rows.device).reshape(rows.shape)
            inputs.append((*traces, swing.G_exc, swing.A_exc, swing.G_inh, swing.A_inh))
            per_group.append((rows, e))
        if not held:
            swings = pack_ltp_swings(inputs, dtype)
        rows, e = per_group[0] if len(groups) == 1 else (torch.cat(x) for x in zip(*per_group))
    known = learner.finite_known()        # the last verdict on the weights, if nothing wrote them since
    wrote_finite = ltp_commit(swings, (learners, swing_of), (rows, e), (learner.w_exc, learner.w_inh),
                              (learner.rate_exc, learner.rate_inh), keep, learner.purkinje.ab_spontaneous,
                              learner.task_spec.dt_s)
    if known is not None:                 # only the kernel wrote, and it checked what it wrote
        known.numpy()[learners] &= wrote_finite.numpy()
        learner.remember_finite(known)
