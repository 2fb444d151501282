"""Trial conditions for Lightning's loop: a finite, sized dataset of trial indices.

The trial loop needs no data: each "batch" is the index of one trial run by all learners at once.
The dataset is finite and sized, so an epoch ends by itself (with manual optimisation and no
optimiser ``trainer.global_step`` never advances, so ``max_steps`` could never stop a run). The
module's own trial counter, restored from a checkpoint, decides which trial actually runs.
"""

from __future__ import annotations

import pytorch_lightning as pl
import torch
from torch.utils.data import DataLoader, Dataset

from cerebtorch.validation import check_int

MAX_TRIALS = 10_000_000


class TrialIndices(Dataset):
    """Indices ``0 .. n_trials - 1``; item ``k`` stands for trial ``k``."""

    def __init__(self, n_trials: int):
        check_int("n_trials", n_trials, 1, MAX_TRIALS)
        self.n_trials = n_trials

    def __len__(self) -> int:
        return self.n_trials

    def __getitem__(self, k: int) -> torch.Tensor:
        return torch.tensor(k)


class TrialDataModule(pl.LightningDataModule):
    """One epoch of ``n_trials`` trial indices (linked to ``model.n_trials`` by the CLI)."""

    def __init__(self, n_trials: int = 1000):
        """
        Args:
            n_trials: trials per learner in this run (set from ``model.n_trials``).
        """
        super().__init__()
        check_int("n_trials", n_trials, 1, MAX_TRIALS)
        self.n_trials = n_trials

    def train_dataloader(self) -> DataLoader:
        return DataLoader(TrialIndices(self.n_trials), batch_size=None, shuffle=False, num_workers=0)
