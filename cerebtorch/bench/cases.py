"""The configurations ``cerebtorch bench --noise`` times: the paper model without noise, with
sensory or motor noise, and the two-link arm with motor noise (the noisy cases of docs/noise.md)."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

if TYPE_CHECKING:                   # loaded by bench_config: ``cerebtorch bench --help`` needs only CASES
    from cerebtorch.task.config import ThrowingConfig

SENSORY_SD = 0.01
"""sensory noise of the ``sensory`` case, as a fraction of each mossy variable's range"""
MOTOR_SD_NM = 1.0
"""torque noise of the ``motor`` and ``two-link`` cases (N m)"""

TWO_LINK = {
    "arm": {"links": [{"length_m": 0.25, "mass_kg": 0.5}, {"length_m": 0.25, "mass_kg": 0.5}]},
    "swing": {"class_path": "cerebtorch.physics.swings.TwoLinkSwing",
              "init_args": {"start_rad": -0.7853982, "end_rad": 0.0, "gain_ratio": 1.0, "lag_s": 0.0}},
    "encoding": {
        "variables": [{"name": "theta", "low": 0.0, "high": 3.14159265},
                      {"name": "theta_dot", "low": 0.0, "high": 48.0},
                      {"name": "theta_ddot", "low": -1100.0, "high": 1100.0},
                      {"name": "torque", "low": -105.0, "high": 95.0},
                      {"name": "theta2", "low": -1.6, "high": 0.05},
                      {"name": "theta2_dot", "low": 0.0, "high": 30.0}],
        "granule_grids": [{"variables": v, "shape": s} for v, s in (
            (["theta", "theta_dot"], [32, 40]), (["theta", "theta_ddot"], [24, 25]),
            (["theta_dot", "theta_ddot"], [24, 25]), (["theta", "torque"], [24, 25]),
            (["theta_dot", "torque"], [24, 25]), (["theta2", "theta2_dot"], [24, 25]))],
        "stellate_grids": [{"variables": v, "shape": [10, 12]} for v in (
            ["theta", "theta_dot"], ["theta", "theta_ddot"], ["theta_dot", "theta_ddot"],
            ["theta", "torque"], ["theta_dot", "torque"], ["theta2", "theta2_dot"])],
    },
    "learner": {"class_path": "cerebtorch.learners.cerebellar.CerebellarParams",
                "init_args": {"purkinje": {"release_ab_lead_s": 0.003},
                              "rule": {"class_path": "cerebtorch.learners.rules.AbPfLtpParams"}}},
}
"""the two-link model of configs/two_link.yaml (``model.config``; a test holds them equal)"""

CASES = ("none", "sensory", "motor", "two-link")
"""what ``--noise`` accepts"""


def bench_config(case: str) -> ThrowingConfig:
    """The :class:`~cerebtorch.task.config.ThrowingConfig` of a benchmark case (one of :data:`CASES`)."""
    from cerebtorch.task.config import NoiseParams, ThrowingConfig
    from cerebtorch.task.config_io import config_from_dict

    if case == "none":
        return ThrowingConfig()
    if case == "sensory":
        return ThrowingConfig(noise=NoiseParams(sensory_sd=SENSORY_SD))
    if case == "motor":
        return ThrowingConfig(noise=NoiseParams(motor_sd_nm=MOTOR_SD_NM))
    if case == "two-link":
        return dataclasses.replace(config_from_dict(TWO_LINK), noise=NoiseParams(motor_sd_nm=MOTOR_SD_NM))
    raise ValueError(f"--noise must be one of {', '.join(CASES)}, got {case!r}")
