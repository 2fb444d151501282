"""``cerebtorch figures`` draws, for a run of every config in ``configs/compare/``, each figure
whose data the run has and names in one line those it skips and why; ``fit``'s closing note then
suggests only commands that work on that run."""

from __future__ import annotations

from pathlib import Path

import pytest

from inprocess import cerebtorch

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / "configs" / "compare").glob("*.yaml"))
ALL = {"fig_3a", "fig_3b", "fig_3c", "fig_3d", "fig_3e", "fig_3f", "fig_4a", "fig_4b", "fig_4c", "fig_4d"}
# what each kind of learner lacks, from what it is: the cerebellar learner has a spiking release
# PC and state PCs; the surrogate learners a spiking release cell only; gradient and REINFORCE
# learners no spiking cell at all
LACKS = {"CerebellarParams": set(), "SurrogateParams": {"fig_3f"}, "SurrogateCfParams": {"fig_3f"},
         "GradientParams": {"fig_3c", "fig_3d", "fig_3f"}, "ReinforceParams": {"fig_3c", "fig_3d", "fig_3f"}}

pytestmark = pytest.mark.usefixtures("one_thread")


def _learner(config: Path) -> str:
    text = config.read_text()
    line = next(ln for ln in text.splitlines() if "learners." in ln and "Params" in ln and "rule" not in ln)
    return line.split("class_path:")[1].split("}")[0].strip().rsplit(".", 1)[1]


def test_every_compare_config_names_a_known_learner():
    assert {_learner(c) for c in CONFIGS} <= set(LACKS) and len(CONFIGS) >= 9


@pytest.mark.parametrize("config", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_figures_for_every_learner(tmp_path, config):
    ran = cerebtorch("fit", "--config", str(config), "--model.n_learners", "2", "--model.n_trials", "4",
                     "--run.root", str(tmp_path), "--run.name", "r", "--run.figures", "false")
    assert ran.returncode == 0, ran.stderr[-3000:]
    run = tmp_path / "r" / "version_0"
    assert f"figures {run}" in ran.stdout or "figures " in ran.stdout      # suggested: the run holds what it reads
    drawn = cerebtorch("figures", str(run), "--out", str(tmp_path / "figs"))
    assert drawn.returncode == 0, drawn.stderr[-3000:]
    lacks = LACKS[_learner(config)]
    assert {p.stem for p in (tmp_path / "figs").iterdir()} == ALL - lacks
    notes = [line for line in drawn.stderr.splitlines() if line.strip()]
    if not lacks:
        assert notes == []
    else:
        assert len(notes) == 1 and notes[0].startswith("cerebtorch figures: skipped "), notes
        for name in lacks:
            assert name[4:].upper() in notes[0], notes[0]


def test_the_closing_note_suggests_figures_only_when_the_run_can_make_them(tmp_path):
    """A callback list without Snapshots leaves no snapshots.pt: no `figures` suggestion, and why."""
    ran = cerebtorch("fit", "--config", str(ROOT / "configs" / "tiny.yaml"), "--model.n_trials", "2",
                     "--run.root", str(tmp_path), "--trainer.callbacks",
                     '[{"class_path": "cerebtorch.training.callbacks.RunCheckpoint"}]')
    assert ran.returncode == 0, ran.stderr[-3000:]
    assert " figures " not in ran.stdout
    assert "no `cerebtorch figures`: the run has no snapshots.pt" in ran.stdout
