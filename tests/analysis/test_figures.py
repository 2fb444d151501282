"""The paper's figures of a real (tiny, 32-learner) run: every text inside the canvas, legends
short enough to read, 200 dpi PNG and vector SVG / PDF, and 4D's histogram over the throws that
reached the wall only."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.legend import Legend

from cerebtorch.analysis.figures import FORMATS, fig_4d, paper_figures, write_paper_figures
from cerebtorch.physics.target import TargetParams
from cerebtorch.validation import ConfigError
from inprocess import ROOT, cerebtorch

N_LEARNERS = 32


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("figures")
    proc = cerebtorch("fit", "--config", str(ROOT / "configs" / "tiny.yaml"), "--run.root", str(root),
                      "--run.figures", "false", "--model.n_learners", str(N_LEARNERS), "--model.n_trials", "12",
                      "--trainer.callbacks", '[{"class_path": "cerebtorch.training.callbacks.Snapshots",'
                                             ' "init_args": {"learners": 32}}]', cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root / "tiny" / "version_0"


@pytest.fixture(scope="module")
def figures(run_dir):
    return paper_figures(run_dir)


def test_every_panel_is_drawn(figures):
    assert sorted(figures) == [f"fig_{n}" for n in ("3a", "3b", "3c", "3d", "3e", "3f", "4a", "4b", "4c", "4d")]


def test_no_text_extends_past_the_canvas(figures):
    """Every drawn text (titles, labels, tick labels within the view, legends) inside the figure:
    matplotlib's tight bounding box of what it draws, against the canvas."""
    for name, fig in figures.items():
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        width, height = fig.canvas.get_width_height()
        boxes = [ax.get_tightbbox(renderer) for ax in fig.get_axes()]
        boxes += [t.get_window_extent(renderer) for t in fig.texts if t.get_visible() and t.get_text().strip()]
        for box in boxes:
            assert box.x0 >= -0.5 and box.y0 >= -0.5 and box.x1 <= width + 0.5 and box.y1 <= height + 0.5, \
                (name, box.bounds, (width, height))


def test_every_panel_has_a_title_and_a_short_legend(figures):
    for name, fig in figures.items():
        axes = fig.get_axes()
        assert fig.get_suptitle() or any(ax.get_title() for ax in axes), name
        for legend in fig.findobj(Legend):
            assert len(legend.get_texts()) <= 8, (name, len(legend.get_texts()))    # no legend entry per learner


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_png_is_200_dpi_and_vector_formats_are_written(run_dir, tmp_path):
    png = write_paper_figures(run_dir, tmp_path / "png")
    fig_width_in = paper_figures(run_dir)["fig_3a"].get_figwidth()
    assert _png_size(next(p for p in png if p.name == "fig_3a.png"))[0] == pytest.approx(200 * fig_width_in, abs=2)
    for fmt, magic in (("pdf", b"%PDF"),):      # svg: test_the_figures_command_writes_the_format_asked_for
        paths = write_paper_figures(run_dir, tmp_path / fmt, format=fmt)
        assert len(paths) == 10 and all(p.suffix == f".{fmt}" for p in paths)
        assert all(p.read_bytes()[:5].startswith(magic) for p in paths)
    assert set(FORMATS) == {"png", "svg", "pdf"}
    with pytest.raises(ConfigError, match="format"):
        write_paper_figures(run_dir, tmp_path / "bad", format="jpg")


def test_4d_draws_only_throws_that_reached_the_wall():
    """A made-up run: half the throws short (height 0), half at 3 m; the 0 m bin must stay empty and
    the drawn fraction be one half of all throws."""
    target = TargetParams()
    n = 200
    df = pd.DataFrame({"learner": np.zeros(n, int), "trial": np.arange(n),
                       "outcome": ["short", "hit"] * (n // 2),
                       "height_at_wall_m": [0.0, 3.0] * (n // 2)})
    fig = fig_4d(df, target)
    ax = fig.get_axes()[0]
    for patch in ax.patches[:2]:            # the two step histograms
        xy = patch.get_xy()
        tops = xy[:, 1]
        assert tops.max() == pytest.approx(0.5)
        assert all(y == 0 for x, y in xy if x < 0.1)      # nothing drawn in the 0 m bin


def test_the_figures_command_writes_the_format_asked_for(run_dir, tmp_path):
    """``cerebtorch figures RUN --format svg`` writes SVG files (XML with an <svg> root), one per panel."""
    out = tmp_path / "svg"
    proc = cerebtorch("figures", str(run_dir), "--out", str(out), "--format", "svg", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    files = sorted(out.iterdir())
    assert files and all(f.suffix == ".svg" and b"<svg" in f.read_bytes()[:2000] for f in files)
    bad = cerebtorch("figures", str(run_dir), "--format", "gif", cwd=tmp_path)
    assert bad.returncode == 2 and "--format" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
