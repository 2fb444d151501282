"""Physics of the throw: the arm, the desired swing, the ball's flight, the target and the good
release window. SI units inside (s, m, rad, kg); see ``docs/model.md`` for the conventions."""

from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.physics.ballistics import FlightToWall, flight_to_wall
from cerebtorch.physics.target import Outcome, TargetParams, classify, outcome_names
from cerebtorch.physics.trajectory import (
    SWING_END_S,
    SWING_START_S,
    paper_torque,
    paper_trajectory,
    swing_times,
)
from cerebtorch.physics.window import (
    GoodWindow,
    good_window,
    max_height_at_wall,
    plot_good_region,
    release_state,
    state_space_good_region,
    throw_from_release,
    window_sweep,
)

__all__ = [
    "ArmParams", "LinkParams", "SerialArm",
    "FlightToWall", "flight_to_wall",
    "Outcome", "TargetParams", "classify", "outcome_names",
    "SWING_END_S", "SWING_START_S", "paper_torque", "paper_trajectory", "swing_times",
    "GoodWindow", "good_window", "max_height_at_wall", "plot_good_region", "release_state",
    "state_space_good_region", "throw_from_release", "window_sweep",
]
