"""``cerebtorch window`` against the window functions; physics itself neither plots nor parses."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import cerebtorch.physics
from cerebtorch.commands.window import plot_good_region, plot_two_link_window, window_command
from cerebtorch.physics.swings import TwoLinkSwing
from cerebtorch.physics.swings import TwoLinkSwing
from cerebtorch.physics.two_link import two_link_arm
from cerebtorch.physics.window import release_window
from cerebtorch.physics.window import good_window, release_max_height, window_sweep
from cerebtorch.physics.two_link import two_link_arm

PHYSICS = Path(cerebtorch.physics.__file__).parent


def _imports(path: Path) -> set[str]:
    """Top-level module names imported anywhere in ``path`` (function bodies included)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_physics_imports_no_plotting_and_no_command_line():
    for path in PHYSICS.glob("*.py"):
        for name in _imports(path):
            root = name.split(".")[0]
            assert root not in ("matplotlib", "argparse"), (path.name, name)
            assert not name.startswith("cerebtorch.") or name.startswith(
                ("cerebtorch.physics", "cerebtorch.validation", "cerebtorch.plugins")), (path.name, name)


def test_window_and_two_link_do_not_import_each_other():
    assert "cerebtorch.physics.two_link" not in _imports(PHYSICS / "window.py")


def test_plot_writes_png(tmp_path):
    path = tmp_path / "good_region.png"
    fig = plot_good_region(path, n_theta=40, n_theta_dot=40)
    assert path.stat().st_size > 1000 and len(fig.axes) == 1


def test_two_link_plot_writes_png(tmp_path):
    path = tmp_path / "two_link.png"
    fig = plot_two_link_window(path, TwoLinkSwing(), 30.0)
    assert path.stat().st_size > 1000 and len(fig.axes) == 2


def test_cli_json_matches_good_window(capsys):
    assert window_command(["--alpha-per-s", "30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"alpha_per_s", "target_height_m", "window_ms", "intervals_ms"}
    w = good_window(30.0)
    assert out["alpha_per_s"] == 30.0 and out["target_height_m"] == 3.0
    assert out["window_ms"] == pytest.approx(w.width_ms, abs=1e-6)
    assert len(out["intervals_ms"]) == len(w.intervals_ms)
    for got, want in zip(out["intervals_ms"], w.intervals_ms):
        assert got == pytest.approx(list(want), abs=1e-6)


def test_cli_two_link_json_matches_the_two_link_window(capsys):
    assert window_command(["--two-link", "--alpha-per-s", "25", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    w = release_window(TwoLinkSwing(), two_link_arm(), 25.0)
    assert out["window_ms"] == pytest.approx(w.width_ms, abs=1e-6) and len(out["intervals_ms"]) == len(w.intervals_s)


def test_cli_sweep_saves_table(tmp_path, capsys):
    path = tmp_path / "sweep.json"
    assert window_command(["--sweep", "--steps", "2", "--save", str(path)]) == 0
    assert "widest window" in capsys.readouterr().out
    rows = json.loads(path.read_text())
    assert [r["k"] for r in rows] == [0, 1, 2] and rows[0]["can_go_too_high"] is True
    for row, w in zip(rows, window_sweep(30.0, 0.95, 2)):
        assert row["window_ms"] == pytest.approx(w.width_ms, abs=1e-6)


def test_cli_two_link_sweep(capsys):
    assert window_command(["--two-link", "--sweep", "--steps", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    h = release_max_height(TwoLinkSwing(), two_link_arm(), 30.0 * 0.95)
    assert rows[1]["max_height_at_wall_m"] == pytest.approx(h, abs=1e-6)


@pytest.mark.parametrize("argv, option", [
    (["--alpha-per-s", "0"], "--alpha-per-s"),
    (["--alpha-per-s", "nan"], "--alpha-per-s"),
    (["--target-height", "-3"], "--target-height"),
    (["--sweep", "--factor", "inf"], "--factor"),
    (["--sweep", "--save", "table.txt"], "--save"),
])
def test_cli_bad_arguments_exit_2_naming_the_option(argv, option, capsys):
    assert window_command(argv) == 2
    err = capsys.readouterr().err
    assert option in err and len(err.strip().splitlines()) == 1


def test_cli_entry_point_in_subprocess():
    run = subprocess.run([sys.executable, "-m", "cerebtorch", "window", "--alpha-per-s", "-1"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--alpha-per-s" in run.stderr and "Traceback" not in run.stderr
