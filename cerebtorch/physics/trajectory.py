"""The paper's swing under its old module name; it lives in :mod:`cerebtorch.physics.swings`.

Kept for callers not yet moved.
"""

from cerebtorch.physics.swings import (  # noqa: F401
    SWING_END_S,
    SWING_START_S,
    paper_torque,
    paper_trajectory,
    swing_times,
)

__all__ = ["SWING_END_S", "SWING_START_S", "paper_torque", "paper_trajectory", "swing_times"]
