r"""The training schedule of the paper: target window and torque gain, per learner.

After each throw (paper, *Training*):

- inside the learner's target window (height at the wall within ``half_width`` of the target
  centre): the trial's learning is kept and the window shrinks, ``w <- w * shrink_factor``
  (never below ``min_half_width_m``, by default the real target's radius);
- outside it (or not reaching the wall): the climbing fibre signals an error, the trial's
  learning is discarded and the window grows by 10 %, ``w <- w * growth_factor``;
- too high (crossing the wall above the *real* target's top): the torque gain is lowered by 5 %,
  :math:`\alpha \leftarrow \alpha \cdot 0.95`.

The gain is kept as an integer *level* :math:`k` with :math:`\alpha = \alpha_0 \cdot
\text{gain\_factor}^k`, so learners on the same trajectory share it exactly (and its
precomputed granule-cell activity).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import torch

from cerebtorch.validation import ConfigError, check_int, check_positive, check_range


@dataclass(frozen=True)
class CurriculumParams:
    """Target window and gain heuristic (paper defaults where the paper gives a number)."""

    alpha0_per_s: float = 30.0
    """initial torque gain alpha (1/s)"""
    gain_factor: float = 0.95
    """multiplies alpha after a too-high throw (paper: lowered by 5 %)"""
    min_alpha_per_s: float = 5.0
    """alpha is never lowered below this (1/s)"""
    initial_half_width_m: float = 2.5
    """initial half-width of the target window around the target centre (m): 'initially quite
    large' in the paper; 2.5 m accepts any throw reaching the wall between 0.5 and 5.5 m"""
    shrink_factor: float = 0.9
    """multiplies the window after a throw inside it"""
    growth_factor: float = 1.1
    """multiplies the window after a miss (paper: expanded by 10 %)"""
    min_half_width_m: float | None = None
    """smallest window half-width (m); None: the real target's radius"""
    max_half_width_m: float = 10.0
    """largest window half-width (m)"""

    def __post_init__(self) -> None:
        check_range("curriculum.alpha0_per_s", self.alpha0_per_s, 0.0, 200.0, lower_open=True)
        check_range("curriculum.gain_factor", self.gain_factor, 0.0, 1.0, lower_open=True)
        check_range("curriculum.min_alpha_per_s", self.min_alpha_per_s, 0.0, self.alpha0_per_s,
                    lower_open=True, reason="at most curriculum.alpha0_per_s")
        check_positive("curriculum.initial_half_width_m", self.initial_half_width_m, upper=100.0)
        check_range("curriculum.shrink_factor", self.shrink_factor, 0.0, 1.0, lower_open=True)
        check_range("curriculum.growth_factor", self.growth_factor, 1.0, 10.0)
        check_positive("curriculum.max_half_width_m", self.max_half_width_m, upper=1000.0)
        if self.min_half_width_m is not None:
            check_range("curriculum.min_half_width_m", self.min_half_width_m, 0.0,
                        self.max_half_width_m, lower_open=True, reason="at most max_half_width_m")
        if self.initial_half_width_m > self.max_half_width_m:
            raise ConfigError(f"curriculum.initial_half_width_m ({self.initial_half_width_m}) must be "
                              f"<= curriculum.max_half_width_m ({self.max_half_width_m})")

    @property
    def max_level(self) -> int:
        """Largest gain level k with alpha0 * gain_factor^k >= min_alpha_per_s."""
        import math

        if self.gain_factor == 1.0:
            return 0
        return int(math.floor(math.log(self.min_alpha_per_s / self.alpha0_per_s)
                              / math.log(self.gain_factor) + 1e-9))

    def alpha(self, level: torch.Tensor) -> torch.Tensor:
        """Gain (1/s, float64) for integer levels (B,)."""
        return self.alpha0_per_s * torch.pow(_float64_scalar(self.gain_factor), level.to(torch.float64))


@functools.lru_cache(maxsize=64)
def _float64_scalar(value: float) -> torch.Tensor:
    """A 0-d float64 CPU tensor of ``value``, made once (``torch.tensor`` costs more than the
    ``pow`` it feeds; callers only read it)."""
    return torch.tensor(value, dtype=torch.float64)


def update_curriculum(params: CurriculumParams, half_width_m: torch.Tensor, gain_level: torch.Tensor,
                      window_hit: torch.Tensor, too_high: torch.Tensor, floor_m: float
                      ) -> tuple[torch.Tensor, torch.Tensor]:
    """New (half_width_m, gain_level) for each learner, (B,) each; inputs are not modified."""
    lo = params.min_half_width_m if params.min_half_width_m is not None else floor_m
    # both products in the window's own dtype (a Python float takes the tensor's), then the one wanted
    new_width = torch.where(window_hit, half_width_m * params.shrink_factor,
                            half_width_m * params.growth_factor).clamp(min=lo, max=params.max_half_width_m)
    new_level = torch.where(too_high, (gain_level + 1).clamp(max=params.max_level), gain_level)
    return new_width, new_level


def check_levels(name: str, level: int, params: CurriculumParams) -> None:
    check_int(name, level, 0, params.max_level)
