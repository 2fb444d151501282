"""Physics of the throw: the arm, the desired swings, the ball's flight, the target and the good
release window. SI units inside (s, m, rad, kg); see ``docs/model.md`` for the conventions.

Physics is the bottom layer: it imports only :mod:`cerebtorch.validation`, and neither plots nor
parses command lines (``cerebtorch window`` is :mod:`cerebtorch.commands.window`).
"""

from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.physics.ballistics import FlightToWall, flight_to_wall
from cerebtorch.physics.swings import (
    SWING_END_S,
    SWING_START_S,
    DesiredSwing,
    PaperSwing,
    TwoLinkSwing,
    paper_torque,
    paper_trajectory,
    swing_steps,
    swing_times,
)
from cerebtorch.physics.target import Outcome, TargetParams, classify, hits, outcome_names
from cerebtorch.physics.two_link import two_link_arm
from cerebtorch.physics.window import (
    GoodWindow,
    good_window,
    max_height_at_wall,
    release_max_height,
    release_state,
    release_window,
    state_space_good_region,
    throw_from_release,
    tip_release_state,
    window_sweep,
)

__all__ = [
    "ArmParams", "LinkParams", "SerialArm",
    "FlightToWall", "flight_to_wall",
    "SWING_END_S", "SWING_START_S", "DesiredSwing", "PaperSwing", "TwoLinkSwing", "paper_torque",
    "paper_trajectory", "swing_steps", "swing_times",
    "Outcome", "TargetParams", "classify", "hits", "outcome_names",
    "two_link_arm",
    "GoodWindow", "good_window", "max_height_at_wall", "release_max_height", "release_state",
    "release_window", "state_space_good_region", "throw_from_release", "tip_release_state", "window_sweep",
]
