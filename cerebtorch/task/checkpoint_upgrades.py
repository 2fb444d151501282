"""Checkpoints written by earlier versions of the task, brought up to the current layout.

Every shim that rewrites an old checkpoint's task state lives here, registered as a
``load_state_dict`` pre-hook of :class:`~cerebtorch.task.throwing.ThrowingTask`.
"""

from __future__ import annotations

import torch


def upgrade_task_state_dict(module, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys,
                            error_msgs) -> None:
    """Checkpoints from before several targets held one window and one gain per learner (B,)."""
    for old, new in (("half_width_m", "half_widths_m"), ("gain_level", "gain_levels")):
        if prefix + old in state_dict and prefix + new not in state_dict:
            state_dict[prefix + new] = state_dict.pop(prefix + old)[:, None]
    if prefix + "target_height_m" not in state_dict and prefix + "half_widths_m" in state_dict:
        B = state_dict[prefix + "half_widths_m"].shape[0]
        state_dict[prefix + "target_height_m"] = torch.full((B,), module.config.target.height_m,
                                                            dtype=torch.float64)
        state_dict[prefix + "target_slot"] = torch.zeros(B, dtype=torch.int64)
