"""Comparator learners for the throwing task: same protocol as the cerebellar learner
(``observes``, ``release_probability``, ``learn``), so they run in the same trial loop, Lightning
module, ``trials.csv`` and TensorBoard tags, on the same seeds.

- :class:`GradientComparator` (``learner: gradient``): MLP release distribution, backpropagation
  through the arm and ballistics; told the miss distance (more than the CF).
- :class:`ReinforceComparator` (``learner: reinforce``): the same MLP, REINFORCE with a baseline;
  told only the CF error and too-high.

The cerebellar ablations are options of the cerebellar learner (``plasticity.rule: cf_ltd``,
``plasticity.cf_forgets: false``). ``python -m cerebtorch.studies.compare`` runs them all.
"""

from __future__ import annotations

import torch

from cerebtorch.learners.gradient import GradientComparator
from cerebtorch.learners.reinforce import ReinforceComparator

COMPARATORS = {"gradient": GradientComparator, "reinforce": ReinforceComparator}


def build_comparator(config, n_learners: int, seed: int, device) -> torch.nn.Module:
    """The comparator ``config.learner`` names, for learners seeded ``seed .. seed + n_learners - 1``."""
    if config.learner not in COMPARATORS:
        raise ValueError(f"learner {config.learner!r} is not a comparator; choose from {sorted(COMPARATORS)}")
    return COMPARATORS[config.learner](config, n_learners, seed, device)


__all__ = ["COMPARATORS", "GradientComparator", "ReinforceComparator", "build_comparator"]
