r"""Several target heights: which height each learner aims at, trial by trial.

The paper has one target (centre 3 m). ``ThrowingConfig.targets`` lets each learner, or each
trial, have its own height, drawn from a set (``heights_m``) or a range (``range_m``). Each
height has its own *curriculum slot*: its own target window and its own torque-gain level, so the
gain heuristic works per target (a high target is never made unreachable by the gain a low
target needed). A range is split into ``range_slots`` equal bins, one slot each.

The height reaches the learner only as a mossy-fibre variable, ``target_height`` (constant over
the swing): list it in ``encoding.variables`` and pair it in granule grids, and the same Purkinje
cells can learn height-specific release states. Without it the network cannot tell the targets
apart (the ablation).

Draws come from each learner's own stream: ``per: learner`` draws one uniform per learner when
the task is built; ``per: trial`` draws one at the start of every trial (before the trial's other
draws), so a learner's targets do not depend on the batch it runs in. A single fixed target
draws nothing, so the paper's runs are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from typing import Literal

import torch

from cerebtorch.validation import ConfigError, check_choice, check_int, check_range

MAX_HEIGHT_M = 100.0
"""highest target centre (m)"""


@dataclass(frozen=True)
class TargetHeights:
    """Which target heights the learners aim at (default: the single ``target.height_m``)."""

    heights_m: list[float] = field(default_factory=list)
    """a set of target centre heights (m); empty: the one height ``target.height_m``"""
    range_m: tuple[float, float] | None = None
    """instead of a set: heights drawn uniformly from [low, high] (m)"""
    range_slots: int = 3
    """with ``range_m``: how many equal bins the range is split into, each with its own window and
    gain (1..64)"""
    per: Literal["learner", "trial"] = "learner"
    """'learner': each learner draws its height once; 'trial': every trial draws anew"""

    def __post_init__(self) -> None:
        check_choice("targets.per", self.per, ("learner", "trial"))
        check_int("targets.range_slots", self.range_slots, 1, 64)
        if self.heights_m and self.range_m is not None:
            raise ConfigError("targets: give heights_m (a set) or range_m (a range), not both")
        if len(self.heights_m) > 64:
            raise ConfigError(f"targets.heights_m: {len(self.heights_m)} heights, allowed at most 64")
        for k, h in enumerate(self.heights_m):
            check_range(f"targets.heights_m[{k}]", h, 0.0, MAX_HEIGHT_M, lower_open=True)
        if len(set(self.heights_m)) != len(self.heights_m):
            raise ConfigError(f"targets.heights_m has repeated heights: {list(self.heights_m)}")
        if self.range_m is not None:
            if len(self.range_m) != 2:
                raise ConfigError(f"targets.range_m must be [low, high], got {self.range_m!r}")
            low, high = self.range_m
            check_range("targets.range_m[0]", low, 0.0, MAX_HEIGHT_M, lower_open=True)
            check_range("targets.range_m[1]", high, low, MAX_HEIGHT_M, lower_open=True,
                        reason="above targets.range_m[0]")

    @property
    def is_range(self) -> bool:
        return self.range_m is not None

    @property
    def n_slots(self) -> int:
        """Curriculum slots: one per height of the set, one per bin of the range, else 1."""
        if self.is_range:
            return self.range_slots
        return max(1, len(self.heights_m))

    @property
    def draws(self) -> bool:
        """True when heights are drawn at all (more than one possible height)."""
        return self.is_range or len(self.heights_m) > 1

    @property
    def per_trial(self) -> bool:
        """True when every trial draws a height (one uniform per learner per trial)."""
        return self.draws and self.per == "trial"

    def pick(self, u: torch.Tensor, default_height_m: float) -> tuple[torch.Tensor, torch.Tensor]:
        """Uniforms ``u`` (B,) in [0, 1) -> (heights (B,) float64 m, slots (B,) int64)."""
        K = self.n_slots
        slot = (u * K).floor().long().clamp(0, K - 1)
        if self.is_range:
            low, high = self.range_m
            return low + u.to(torch.float64) * (high - low), slot
        heights = torch.tensor(self.heights_m or [default_height_m], dtype=torch.float64, device=u.device)
        return heights[slot], slot

    def slot_of(self, heights_m: torch.Tensor, default_height_m: float) -> torch.Tensor:
        """The curriculum slot (int64, same shape) each height belongs to, as :meth:`pick` assigns
        it; -1 for a height that is not one of the targets."""
        if self.is_range:
            low, high = self.range_m
            u = (heights_m.to(torch.float64) - low) / (high - low)
            slot = (u * self.range_slots).floor().long().clamp(0, self.range_slots - 1)
            return torch.where((u >= 0) & (u <= 1), slot, torch.full_like(slot, -1))
        slot = torch.full(heights_m.shape, -1, dtype=torch.int64, device=heights_m.device)
        for k, h in enumerate(self.heights_m or [default_height_m]):
            slot = torch.where(heights_m == h, k, slot)
        return slot

    def slot_heights(self, default_height_m: float) -> list[float]:
        """A representative height per slot: the set's heights, or each bin's centre."""
        if self.is_range:
            low, high = self.range_m
            step = (high - low) / self.range_slots
            return [low + (k + 0.5) * step for k in range(self.range_slots)]
        return list(self.heights_m) or [default_height_m]


def aimed_heights(targets: TargetHeights, default_height_m: float) -> list[float]:
    """Every height a run can aim at, for the entry point's reachability check (a range: its ends)."""
    if targets.is_range:
        return [float(h) for h in targets.range_m]
    return [float(h) for h in (targets.heights_m or [default_height_m])]
