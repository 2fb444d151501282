"""Where the callbacks' numbers go: every logger of the Trainer, through Lightning's Logger API.

Scalars go to ``logger.log_metrics(metrics, step=trial)`` of each of ``trainer.loggers``, so
TensorBoard, CSV, WandB or MLflow loggers work without a change here; ``self.log`` is not used
because its x axis is ``trainer.global_step``, which never advances without an optimiser. Images
and histograms have no logger-neutral API in Lightning: they go to the TensorBoard loggers only
(:func:`tensorboard_writers`), and other loggers simply do not get them.
"""

from __future__ import annotations

from pytorch_lightning.loggers import TensorBoardLogger


def log_metrics(trainer, metrics: dict, step: int) -> None:
    """``{tag: number}`` at ``step`` (the trial count) to every logger (call on rank 0)."""
    values = {tag: float(value) for tag, value in metrics.items()}
    for logger in trainer.loggers:
        logger.log_metrics(values, step=step)


def tensorboard_writers(trainer) -> list:
    """The ``SummaryWriter`` of each TensorBoard logger (on rank 0; empty without one)."""
    return [logger.experiment for logger in trainer.loggers if isinstance(logger, TensorBoardLogger)]
