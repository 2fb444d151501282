"""The target on the wall and the judgement of a throw.

The wall stands at ``distance_m`` (5 m) from the pivot on the +x side; the target is a disc of
diameter 0.5 m centred at 3 m height, so a hit is
:math:`c - r \\le h_{wall} \\le c + r` (2.75 m to 3.25 m, both edges included).
:func:`classify` judges against any centre and half-width (:func:`hits` asks only whether it hit): the real target uses
``TargetParams.radius_m``, a learner's (larger) *target window* its own half-width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import torch

from cerebtorch.physics.ballistics import FlightToWall
from cerebtorch.validation import ConfigError


class Outcome(IntEnum):
    """Outcome codes of a throw (int64 in tensors)."""

    HIT = 0
    """crosses the wall within [centre - half_width, centre + half_width]"""
    TOO_HIGH = 1
    """crosses the wall above the window's top"""
    TOO_LOW = 2
    """crosses the wall below the window's bottom"""
    SHORT = 3
    """moves towards the wall but lands before it"""
    AWAY = 4
    """never gets there horizontally (v_x <= 0, or released beyond the wall plane)"""


def outcome_names() -> list[str]:
    """Lower-case names indexable by outcome code."""
    return [o.name.lower() for o in Outcome]


MAX_TARGET_M = 1e4
"""largest wall distance, target height or diameter (m): 10 km, ten times the longest link allowed"""


@dataclass(frozen=True)
class TargetParams:
    """Where the target is."""

    distance_m: float = 5.0
    """horizontal distance from the pivot to the wall (m); finite, in (0, 1e4]"""
    height_m: float = 3.0
    """height of the target's centre above the ground (m); finite, in (0, 1e4]"""
    diameter_m: float = 0.5
    """target diameter (m); finite, in (0, 1e4]"""

    def __post_init__(self) -> None:
        for name in ("distance_m", "height_m", "diameter_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value <= MAX_TARGET_M):
                raise ConfigError(f"TargetParams.{name} must be a finite number in (0, {MAX_TARGET_M:g}] m, "
                                  f"got {value!r}")

    @property
    def radius_m(self) -> float:
        """Half the diameter (m)."""
        return self.diameter_m / 2

    @property
    def top_m(self) -> float:
        """Top edge height (m)."""
        return self.height_m + self.radius_m

    @property
    def bottom_m(self) -> float:
        """Bottom edge height (m)."""
        return self.height_m - self.radius_m


def classify(
    flight: FlightToWall, centre_m: torch.Tensor | float, half_width_m: torch.Tensor | float
) -> torch.Tensor:
    """Outcome codes (int64, broadcast shape of the flight and the window).

    Reached the wall: HIT if :math:`|h - c| \\le w`, TOO_HIGH above, TOO_LOW below. Not reached:
    SHORT if it was moving towards the wall (landed first), else AWAY.
    """
    h = flight.height_at_wall_m
    centre = torch.as_tensor(centre_m, dtype=h.dtype, device=h.device)
    half = torch.as_tensor(half_width_m, dtype=h.dtype, device=h.device)
    # the first comparison has the broadcast shape of all three (torch.broadcast_shapes, in Python,
    # cost more than the rest of this function)
    code = torch.where(h > centre + half, int(Outcome.TOO_HIGH), int(Outcome.HIT))
    code = torch.where(h < centre - half, int(Outcome.TOO_LOW), code)
    not_reached = ~flight.reaches_wall
    heading = flight.heading_to_wall
    code = torch.where(not_reached & heading, int(Outcome.SHORT), code)
    code = torch.where(not_reached & ~heading, int(Outcome.AWAY), code)
    return code


def hits(flight: FlightToWall, centre_m: torch.Tensor | float, half_width_m: torch.Tensor | float) -> torch.Tensor:
    """``classify(flight, centre_m, half_width_m) == Outcome.HIT`` (bool), from the same comparisons
    in half the ops: reached the wall, neither above :math:`c + w` nor below :math:`c - w` (so a
    NaN height that reached the wall counts as a hit here exactly as it does there)."""
    h = flight.height_at_wall_m
    centre = torch.as_tensor(centre_m, dtype=h.dtype, device=h.device)
    half = torch.as_tensor(half_width_m, dtype=h.dtype, device=h.device)
    return flight.reaches_wall & ~((h > centre + half) | (h < centre - half))
