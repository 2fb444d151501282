"""The package as a user installs it: a wheel built from this checkout, installed into a fresh
virtual environment outside it, runs ``cerebtorch fit --config paper`` (a packaged config, by
name) and ``cerebtorch window`` from another folder.

The environment reuses the installed dependencies (a ``.pth`` naming this interpreter's
site-packages, ``--no-deps``), so
nothing is downloaded and torch is not resolved again; the packaging metadata is checked instead
(scipy among the core dependencies, the configs and ``py.typed`` in the wheel, the LICENSE).
About 45 s on 2 cores (the wheel build is shared by both tests; the contents test alone is fast).
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

import cerebtorch

from conftest import ROOT


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                           "-w", str(out), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return next(out.glob("cerebtorch-*.whl"))


def test_the_wheel_holds_the_configs_the_licence_and_its_dependencies(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    configs = sorted(Path(n).relative_to("cerebtorch/configs").as_posix() for n in names
                     if n.startswith("cerebtorch/configs/") and n.endswith(".yaml"))
    in_repo = sorted(p.relative_to(ROOT / "cerebtorch" / "configs").as_posix()
                     for p in (ROOT / "cerebtorch" / "configs").rglob("*.yaml"))
    assert configs == in_repo and "paper.yaml" in configs and "compare/gradient.yaml" in configs
    assert "cerebtorch/py.typed" in names
    assert {"cerebtorch/testing/__main__.py", "cerebtorch/testing/learners.py"} <= set(names)   # the contract checks
    assert any(n.endswith("licenses/LICENSE") or n.endswith("/LICENSE") for n in names)
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    requires = [line.split(":", 1)[1].strip() for line in meta.splitlines() if line.startswith("Requires-Dist:")]
    core = [r for r in requires if "extra ==" not in r]
    assert any(r.startswith("scipy") for r in core), core       # physics/window.py imports it


def test_an_installed_wheel_trains_and_answers_from_another_folder(wheel, tmp_path):
    env_dir = tmp_path / "env"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONWARNINGS")}
    env["OMP_NUM_THREADS"] = "1"
    site_dir = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                   env=env, capture_output=True, text=True, check=True).stdout.strip())
    # the dependencies this test runs with, after the new environment's own packages (no download)
    deps = [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]
    (site_dir / "dependencies.pth").write_text("\n".join(deps) + "\n")
    proc = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q",
                           str(wheel)], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = subprocess.run([str(python), "-c", "import cerebtorch; print(cerebtorch.__file__)"], cwd=elsewhere,
                           env=env, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0 and str(env_dir) in where.stdout, where.stdout + where.stderr   # not the checkout
    cli = env_dir / "bin" / "cerebtorch"
    run = subprocess.run([str(cli), "fit", "--config", "paper", "--model.n_trials", "3", "--model.n_learners", "2",
                          "--run.root", "runs"], cwd=elsewhere, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    run_dir = elsewhere / "runs" / "paper" / "version_0"
    assert len((run_dir / "trials.csv").read_text().splitlines()) == 1 + 2 * 3
    assert (run_dir / "run_info.json").is_file() and not list(Path(where.stdout.strip()).parent.rglob("runs"))
    window = subprocess.run([str(cli), "window", "--alpha-per-s", "30"], cwd=elsewhere, env=env,
                            capture_output=True, text=True, timeout=300)
    assert window.returncode == 0 and "ms" in window.stdout, window.stderr[-2000:]
    version = subprocess.run([str(cli), "--version"], cwd=elsewhere, env=env, capture_output=True, text=True)
    assert version.stdout.strip() == f"cerebtorch {cerebtorch.__version__}"      # no commit: not a checkout
