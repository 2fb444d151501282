"""Reading run files written by older versions: each shim in one place, named by what changed.

(The task's checkpoint shim, ``_upgrade_state_dict`` in :mod:`cerebtorch.task.throwing`, is a
``load_state_dict`` hook of the task itself and stays with it: the task is a lower layer.)
"""

from __future__ import annotations

from collections.abc import Callable


def upgrade_trials(df, config: Callable[[], object]):
    """A ``trials.csv`` DataFrame in today's columns.

    Runs written before several target heights had no ``target_height_m``: every trial aimed at
    the one configured target, ``config().target.height_m`` (``config`` reads the run's
    config.yaml, only when needed).
    """
    if "target_height_m" not in df.columns and "release_pc_spikes" in df.columns:
        df["target_height_m"] = config().target.height_m
    return df
