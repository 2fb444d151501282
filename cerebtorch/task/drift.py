r"""The release drift: how far a kept release moves before it recurs.

After a trial whose learning is kept (the throw was inside the target window), a learner that has
learned *its* release should next time release around the same moment. The drift of learner b
after kept trial n is the centre of its next release distribution near the committed release,
minus that release:

.. math::
    d_b = \frac{\sum_{|t_k - r_b| \le W} p_b^{(n+1)}(t_k)\, t_k}{\sum_{|t_k - r_b| \le W} p_b^{(n+1)}(t_k)} - r_b,

with :math:`t_k` the middle of step k, :math:`r_b` the release time of trial n and W =
``window_s`` (the window keeps a release distribution's other bumps, and its uniform floor far
away, out of the centre). Only learners whose swing did not change between the two trials (same
gain level and target) count. A learner whose distribution only creeps (d of one sign, trial after
trial) walks off its good window even though every step was kept: the signature of a learner that
works at one setting only (docs/robustness.md).
"""

from __future__ import annotations

import torch

DRIFT_WINDOW_S = 0.02
"""half-width of the neighbourhood of the committed release the centre is taken over (s)"""


def release_drift_s(prev, result, t_s: torch.Tensor, dt_s: float, window_s: float = DRIFT_WINDOW_S):
    """Drift (B,) s of every learner from TrialResult ``prev`` (trial n) to ``result`` (trial n + 1),
    NaN where trial n was not kept or the swing changed (gain level or target). Needs
    ``result.release_probability``."""
    probs = result.release_probability.to(torch.float64)                      # (B, T)
    centres = (t_s.to(torch.float64) + 0.5 * dt_s).to(probs.device)            # (T,)
    released = prev.release_time_s.to(torch.float64)[:, None].to(probs.device)  # (B, 1)
    near = (centres[None, :] - released).abs() <= window_s                     # (B, T)
    mass = torch.where(near, probs, torch.zeros_like(probs))
    total = mass.sum(-1)
    centre = (mass * centres).sum(-1) / total.clamp(min=torch.finfo(torch.float64).tiny)
    same = prev.window_hit.to(probs.device) & (prev.gain_level == result.gain_level).to(probs.device) & (total > 0)
    if prev.target_height_m is not None and result.target_height_m is not None:
        same &= (prev.target_height_m == result.target_height_m).to(probs.device)
    return torch.where(same, centre - released[:, 0], torch.full_like(centre, float("nan")))
