"""The arm's parameters: its links as Denavit–Hartenberg rows, and gravity (SI units).

The conventions (angles, the mirrored x axis, the DH rows) are those of
:mod:`cerebtorch.physics.arm`, whose :class:`~cerebtorch.physics.arm.SerialArm` computes the
kinematics and dynamics from these values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cerebtorch.validation import ConfigError


MAX_LENGTH_M = 1e3
"""longest link (m): the task's swing, torque and flight stay finite in float64 far past it"""
MAX_MASS_KG = 1e6
"""heaviest link (kg)"""
MAX_GRAVITY_M_S2 = 1e3
"""strongest gravity (m/s^2)"""


def _check_finite_positive(name: str, value: float, upper: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value <= upper):
        raise ConfigError(f"{name} must be a finite number in (0, {upper:g}], got {value!r}")


@dataclass(frozen=True)
class LinkParams:
    """One DH row of a planar revolute link: ``a = length_m, alpha = 0, d = 0, theta = q + offset``."""

    length_m: float = 0.5
    """link length L (m), joint to next joint (or tip); in (0, :data:`MAX_LENGTH_M`]"""
    mass_kg: float = 1.0
    """link mass m (kg); in (0, :data:`MAX_MASS_KG`]"""
    com_m: float | None = None
    """distance from the joint to the centre of mass along the link (m), in [0, L]; None -> L/2"""
    inertia_kgm2: float | None = None
    """moment of inertia about the centre of mass, axis normal to the plane (kg m^2), >= 0;
    None -> m L^2 / 12 (uniform rod)"""
    theta_offset_rad: float = 0.0
    """constant DH offset added to the joint coordinate (rad), finite"""

    def __post_init__(self) -> None:
        _check_finite_positive("LinkParams.length_m", self.length_m, MAX_LENGTH_M)
        _check_finite_positive("LinkParams.mass_kg", self.mass_kg, MAX_MASS_KG)
        if self.com_m is not None and not (
            math.isfinite(self.com_m) and 0.0 <= self.com_m <= self.length_m
        ):
            raise ConfigError(
                f"LinkParams.com_m must be in [0, length_m={self.length_m}] or None, got {self.com_m!r}"
            )
        if self.inertia_kgm2 is not None and not (
            math.isfinite(self.inertia_kgm2) and self.inertia_kgm2 >= 0.0
        ):
            raise ConfigError(
                f"LinkParams.inertia_kgm2 must be a finite number >= 0 or None, got {self.inertia_kgm2!r}"
            )
        if not math.isfinite(self.theta_offset_rad):
            raise ConfigError(f"LinkParams.theta_offset_rad must be finite, got {self.theta_offset_rad!r}")

    @property
    def com(self) -> float:
        """Resolved joint-to-centre-of-mass distance (m)."""
        return self.length_m / 2 if self.com_m is None else float(self.com_m)

    @property
    def inertia(self) -> float:
        """Resolved inertia about the centre of mass (kg m^2)."""
        if self.inertia_kgm2 is None:
            return self.mass_kg * self.length_m**2 / 12.0
        return float(self.inertia_kgm2)


@dataclass(frozen=True)
class ArmParams:
    """The arm: its links (pivot first) and gravity."""

    links: list[LinkParams] = field(default_factory=lambda: [LinkParams()])
    """DH rows, pivot first; at least one; the default is the paper's 0.5 m, 1 kg uniform rod
    (a list rather than a tuple so that the config layer can write it back to YAML)"""
    gravity_m_s2: float = 9.81
    """gravitational acceleration along -y (m/s^2); in [0, :data:`MAX_GRAVITY_M_S2`] (0 switches gravity off)"""

    def __post_init__(self) -> None:
        if not isinstance(self.links, (list, tuple)) or len(self.links) == 0:
            raise ConfigError(f"ArmParams.links must be a non-empty list of LinkParams, got {self.links!r}")
        if not all(isinstance(link, LinkParams) for link in self.links):
            raise ConfigError("ArmParams.links must contain only LinkParams")
        if not (math.isfinite(self.gravity_m_s2) and 0 <= self.gravity_m_s2 <= MAX_GRAVITY_M_S2):
            raise ConfigError(f"ArmParams.gravity_m_s2 must be in [0, {MAX_GRAVITY_M_S2:g}], got {self.gravity_m_s2!r}")
