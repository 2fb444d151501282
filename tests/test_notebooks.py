"""The analysis notebooks: each is a jupytext percent script paired with its ``.ipynb``, the two
in sync; each runs top to bottom on a fresh kernel, and none is committed with outputs.

A notebook is edited as ``notebooks/NN_name.py`` (``# %%`` cells) or in Jupyter with jupytext, then
``jupytext --sync notebooks/*.ipynb`` writes the other half of the pair. The sync test reads both
halves with jupytext and compares the cells (type, source, tags), so a change made to one and not
to the other fails here.

Every notebook is executed with nbclient on its default parameters, in a temporary copy of
``notebooks/`` (so nothing is written into the repository), by a ``python3`` kernel that is this
interpreter: the session fixture writes a kernelspec pointing at ``sys.executable`` into a
temporary Jupyter data folder, so the test does not depend on which kernels happen to be
installed (a fresh venv, a CI runner, a developer's own Jupyter).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
jupytext = pytest.importorskip("jupytext")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = ["01_physics_and_good_region.ipynb", "02_one_trial_by_hand.ipynb",
             "03_analyse_a_run.ipynb", "04_comparators.ipynb"]
PAIRING = "ipynb,py:percent"
"""the jupytext formats every notebook is paired in"""
CELL_TIMEOUT_S = 540
"""per cell; the slowest default cell (a small run through the CLI) takes about a minute"""


@pytest.fixture(scope="session")
def kernel_env(tmp_path_factory):
    """A ``python3`` kernelspec for this interpreter, first on JUPYTER_PATH, for the session."""
    data = tmp_path_factory.mktemp("jupyter")
    spec = data / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (cerebtorch tests)", "language": "python",
        "env": {"PYTHONWARNINGS": "ignore", "MPLBACKEND": "module://matplotlib_inline.backend_inline"},
    }))
    saved = {k: os.environ.get(k) for k in ("JUPYTER_PATH", "JUPYTER_PLATFORM_DIRS")}
    os.environ["JUPYTER_PATH"] = os.pathsep.join([str(data)] + ([saved["JUPYTER_PATH"]] if saved["JUPYTER_PATH"] else []))
    try:
        from jupyter_client.kernelspec import KernelSpecManager

        found = KernelSpecManager().get_kernel_spec("python3")
        assert found.argv[0] == sys.executable, found.argv
        yield data
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="session")
def notebook_copy(tmp_path_factory) -> Path:
    """A temporary copy of notebooks/ to execute in."""
    dest = tmp_path_factory.mktemp("notebooks")
    for name in NOTEBOOKS:
        shutil.copy(NOTEBOOK_DIR / name, dest / name)
    return dest


def cells(nb) -> list[tuple[str, str, tuple]]:
    """(cell type, source, tags) of every cell: what the two halves of a pair must agree on."""
    return [(c.cell_type, c.source, tuple(c.metadata.get("tags", ()))) for c in nb.cells]


def pair_differences(ipynb: Path, script: Path) -> list[str]:
    """How the notebook and its percent script differ, read with jupytext (empty: in sync)."""
    a, b = cells(jupytext.read(ipynb)), cells(jupytext.read(script))
    out = [f"cell {i}: {x[:2]!r} in {ipynb.name}, {y[:2]!r} in {script.name}"
           for i, (x, y) in enumerate(zip(a, b)) if x != y]
    if len(a) != len(b):
        out.append(f"{len(a)} cells in {ipynb.name}, {len(b)} in {script.name}")
    return out


def test_the_notebooks_are_there():
    present = sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb"))
    assert set(NOTEBOOKS) <= set(present), f"missing: {sorted(set(NOTEBOOKS) - set(present))}"


def test_every_notebook_has_its_script_and_nothing_else_is_there():
    notebooks = {p.stem for p in NOTEBOOK_DIR.glob("*.ipynb")}
    scripts = {p.stem for p in NOTEBOOK_DIR.glob("*.py")}
    assert notebooks == scripts, (f"notebooks without a script: {sorted(notebooks - scripts)}, scripts "
                                  f"without a notebook: {sorted(scripts - notebooks)} (jupytext --sync)")


@pytest.mark.parametrize("path", sorted(NOTEBOOK_DIR.glob("*.ipynb")), ids=lambda p: p.name)
def test_notebook_and_script_are_paired_and_in_sync(path):
    script = path.with_suffix(".py")
    for half in (path, script):
        formats = jupytext.read(half).metadata.get("jupytext", {}).get("formats")
        assert formats == PAIRING, f"{half.name}: jupytext formats {formats!r}, expected {PAIRING!r}"
    assert script.read_text().startswith("# ---\n# jupyter:\n"), f"{script.name}: no jupytext header"
    assert "# %%" in script.read_text(), f"{script.name} is not in the percent format"
    diff = pair_differences(path, script)
    assert not diff, f"out of sync (run: jupytext --sync notebooks/{path.name}):\n" + "\n".join(diff)


def test_the_sync_check_sees_an_edit_to_either_half(tmp_path):
    """A changed line, a changed cell type and an extra cell are each reported, from either side."""
    ipynb, script = NOTEBOOK_DIR / NOTEBOOKS[0], NOTEBOOK_DIR / (Path(NOTEBOOKS[0]).stem + ".py")
    text = script.read_text()
    first_code = text.index("\n# %%\n") + len("\n# %%\n")
    edits = {
        "line": text[:first_code] + "x_added_by_the_test = 1\n" + text[first_code:],
        "type": text.replace("\n# %%\n", "\n# %% [markdown]\n", 1),
        "cell": text + "\n# %%\nprint('an extra cell')\n",
    }
    for what, edited in edits.items():
        changed = tmp_path / f"{what}.py"
        changed.write_text(edited)
        assert pair_differences(ipynb, changed), f"an edited {what} went unnoticed"
        assert pair_differences(changed, ipynb), f"an edited {what} went unnoticed"
    same = tmp_path / "same.py"
    same.write_text(text)
    assert not pair_differences(ipynb, same)


@pytest.mark.parametrize("path", sorted(NOTEBOOK_DIR.glob("*.ipynb")), ids=lambda p: p.name)
def test_committed_notebooks_have_no_outputs(path):
    """Outputs are stripped in git: no outputs, no execution counts (clear them in Jupyter, or
    ``jupyter nbconvert --clear-output --inplace``, before committing)."""
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, cell in enumerate(nb.cells) if cell.cell_type == "code"
             and (cell.get("outputs") or cell.get("execution_count") is not None)]
    assert not dirty, f"{path.name}: code cells {dirty} carry outputs or execution counts"


@pytest.mark.timeout(900)
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_top_to_bottom(name, kernel_env, notebook_copy):
    from nbclient import NotebookClient

    path = notebook_copy / name
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3", allow_errors=False,
                            resources={"metadata": {"path": str(notebook_copy)}})
    t0 = time.time()
    client.execute()                         # raises CellExecutionError on the first failing cell
    elapsed = time.time() - t0
    errors = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs
              if o.output_type == "error"]
    assert not errors
    n_images = sum("image/png" in o.get("data", {}) for cell in nb.cells if cell.cell_type == "code"
                   for o in cell.outputs)
    assert n_images > 0 or name == "04_comparators.ipynb", f"{name} displayed no figures"
    print(f"{name}: {elapsed:.0f} s, {n_images} figures")
