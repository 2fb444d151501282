"""Numerical guard: NaN injected into one learner's weights mid-run is reported by index and trial;
that learner is dropped and the others go on exactly as without it, or the run stops (by config)."""

from __future__ import annotations

import pandas as pd
import pytest
import pytorch_lightning as pl
import torch

from cerebtorch.task.throwing import NonFiniteError, NonFiniteWarning, ThrowingConfig, ThrowingTask
from cerebtorch.training.callbacks import FigureImages, Health, RunCheckpoint, Snapshots, ThrowScalars, WeightHistograms
from cerebtorch.training.data import TrialDataModule
from cerebtorch.training.lit_module import ThrowingModule


def _run(task: ThrowingTask, n: int, inject_at: int | None = None, learner: int = 1):
    results = []
    for k in range(n):
        if k == inject_at:
            task.learner.w_exc[learner, 3, 0] = float("nan")
        results.append(task.trial())
    return results


def test_a_nan_learner_is_dropped_and_the_others_are_untouched():
    clean = _run(ThrowingTask(ThrowingConfig(), n_learners=3, seed=5), 6)
    task = ThrowingTask(ThrowingConfig(), n_learners=3, seed=5)
    with pytest.warns(NonFiniteWarning, match=r"learner 1 \(seed 6\).*non-finite.*at trial 3"):
        dirty = _run(task, 6, inject_at=3)
    assert task.nonfinite_events == [(1, 3, "state")]
    assert task.active.tolist() == [True, False, True]
    for c, d in zip(clean, dirty):
        for name in ("release_time_s", "height_at_wall_m", "hit", "window_half_width_m", "gain_level"):
            a, b = getattr(c, name), getattr(d, name)
            assert torch.equal(a[[0, 2]], b[[0, 2]]), name
    assert dirty[2].active is None and dirty[3].active.tolist() == [True, False, True]
    restored = ThrowingTask(ThrowingConfig(), n_learners=3, seed=5)
    restored.load_state_dict(task.state_dict())          # the checkpoint carries who was dropped
    assert restored.active.tolist() == [True, False, True] and restored.nonfinite_events == [(1, 3, "state")]


def test_stop_policy_raises_naming_learner_and_trial():
    task = ThrowingTask(ThrowingConfig(), n_learners=2, seed=0, on_nonfinite="stop")
    with pytest.raises(NonFiniteError, match=r"learner 0 \(seed 0\).*at trial 2") as info:
        _run(task, 4, inject_at=2, learner=0)
    assert info.value.learners == [0] and info.value.trial == 2


def test_on_nonfinite_is_validated():
    with pytest.raises(ValueError, match="on_nonfinite"):
        ThrowingTask(ThrowingConfig(), n_learners=1, on_nonfinite="ignore")


class _Inject(pl.Callback):
    def __init__(self, at: int, learner: int):
        self.at, self.learner = at, learner

    def on_train_batch_start(self, trainer, module, batch, batch_idx):
        if int(module.task.trial_count) == self.at:
            # NaN, not inf: the self-timed rule clips its weights to their bounds, which turns an inf
            # into a bound before the check; a NaN passes through a clip and must be caught
            module.task.learner.w_inh[self.learner, 0, 0] = float("nan")


def _fit(tmp_path, policy: str):
    module = ThrowingModule(n_learners=3, seed=0, n_trials=8, on_nonfinite=policy)
    logging = [ThrowScalars(2), Health(2), WeightHistograms(4), FigureImages(1000, learners=3), Snapshots(3),
               RunCheckpoint(4)]
    trainer = pl.Trainer(max_epochs=1, logger=pl.loggers.TensorBoardLogger(str(tmp_path), name="nan"),
                         enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                         num_sanity_val_steps=0, callbacks=[_Inject(at=5, learner=2), *logging])
    trainer.fit(module, datamodule=TrialDataModule(8))
    return module, tmp_path / "nan" / "version_0"


@pytest.mark.timeout(120)
def test_fit_drops_the_learner_its_rows_stop_the_others_go_on(tmp_path, capsys):
    module, run = _fit(tmp_path, "drop_learner")
    assert "learner 2 (seed 2): state became non-finite (NaN or inf) at trial 5" in capsys.readouterr().err
    df = pd.read_csv(run / "trials.csv")
    assert sorted(df[df.learner == 2].trial) == list(range(5))
    assert sorted(df[df.learner == 0].trial) == list(range(8)) == sorted(df[df.learner == 1].trial)
    assert df.height_at_wall_m.notna().all()


@pytest.mark.timeout(120)
def test_fit_stops_with_the_message_when_asked(tmp_path):
    with pytest.raises(NonFiniteError, match=r"learner 2 \(seed 2\).*at trial 5"):
        _fit(tmp_path, "stop")
    ckpt = torch.load(tmp_path / "nan" / "version_0" / "checkpoints" / "last.ckpt", weights_only=False)
    assert int(ckpt["state_dict"]["task.trial_count"]) == 4          # the last good state, not the NaN one


def test_compiled_finiteness_scans_only_after_a_write_the_kernel_did_not_check(monkeypatch):
    """On the compiled backend the full weight scan runs on the first trial and again only after a
    write the LTP kernel did not check (a torch op, or a NumPy write that advances the version);
    at every trial the verdict equals torch.isfinite of the weights."""
    import cerebtorch.learners.cerebellar as cerebellar

    task = ThrowingTask(ThrowingConfig(), n_learners=3, seed=5)
    learner = task.learner
    scans = []
    real = cerebellar.all_finite
    monkeypatch.setattr(cerebellar, "all_finite", lambda *w: scans.append(1) or real(*w))

    def by_torch():
        return torch.isfinite(learner.w_exc).flatten(1).all(1) & torch.isfinite(learner.w_inh).flatten(1).all(1)

    for _ in range(4):
        task.trial()
        assert torch.equal(learner.finite(), by_torch())
    assert len(scans) == 1                                   # the first trial's; then the kernel's own checks
    learner.w_inh[2, 5, 1] = float("inf")                    # a torch write: the next check scans
    assert learner.finite().tolist() == [True, True, False] and len(scans) == 2
    learner.w_inh[2, 5, 1] = 0.5
    assert learner.finite().tolist() == [True, True, True] and len(scans) == 3
    learner.w_exc.numpy()[0, 7, 3] = float("nan")            # a NumPy write, declared as the kernels do
    torch.autograd.graph.increment_version(learner.w_exc)
    assert learner.finite().tolist() == [False, True, True] and len(scans) == 4
