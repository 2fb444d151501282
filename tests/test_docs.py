"""The documentation builds: docs/*.md (MyST) and the API reference generated from every module's
docstrings (docs/conf.py), with every warning an error, so a broken cross-reference to
cerebtorch's own objects, or a docstring that does not parse, fails here. The ``dummy`` builder
reads, parses and resolves every page as the ``html`` build does (README: "Documentation"), and
writes nothing; ~20-30 s on 2 cores, most of it importing the package."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _sphinx(source: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    return subprocess.run([sys.executable, "-m", "sphinx", "-b", "dummy", "-E", "-W", "--keep-going", "-q",
                           "-c", str(DOCS), "-d", str(out / "doctrees"), *extra, str(source), str(out / "dummy")],
                          capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)


def test_the_docs_and_the_api_reference_build_without_a_warning(tmp_path):
    proc = _sphinx(DOCS, tmp_path)
    assert proc.returncode == 0, proc.stderr[-6000:]


def test_a_broken_reference_to_the_package_fails_the_build_and_another_librarys_does_not(tmp_path):
    """The gate is not vacuous: with the project's configuration, a page that documents one module
    and refers to an object of the package that does not exist fails, naming it and nothing else:
    references to torch's or a builtin's objects, and a unique short name of one of the package's
    objects, pass."""
    source = tmp_path / "src"
    source.mkdir()
    (source / "index.rst").write_text("\n".join([
        "Probe", "=====", "", ".. automodule:: cerebtorch.validation", "",
        "See :class:`torch.Tensor`, :class:`int`, :func:`check_choice`, :func:`cerebtorch.validation.check_range`",
        "and :func:`cerebtorch.validation.no_such_function`.", ""]))
    proc = _sphinx(source, tmp_path)
    warnings = [line for line in proc.stderr.splitlines() if "WARNING" in line]
    assert proc.returncode != 0 and len(warnings) == 1 and "no_such_function" in warnings[0], proc.stderr[-3000:]
