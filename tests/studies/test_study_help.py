"""What a user of the studies sees: ``study --help`` lists them, every study's and compare's
``--help`` shows the defaults and where output goes (without loading torch), the report states
its learners, trials, seeds and what each column means, the figure's lines are labelled and it has
a panel per grid, ``--docs`` regenerates only the page's generated part, compare writes into
--out unless --docs is given, and a notebook run as a script saves its figures."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cerebtorch.studies import STUDIES, robustness
from studies.conftest import TINY_GRID

ROOT = Path(__file__).resolve().parents[2]

HELP_PROBE = """
import contextlib, importlib, io, json, sys
from cerebtorch.studies import usage
texts = {}
for argv in %r:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            code = importlib.import_module("cerebtorch.studies." + argv[1]).main(argv[2:]) if argv[1:] else print(usage())
        except SystemExit as e:
            code = e.code
    texts[" ".join(argv)] = [code or 0, out.getvalue()]
heavy = [m for m in ("torch", "numba", "matplotlib", "pytorch_lightning") if m in sys.modules]
print(json.dumps({"texts": texts, "heavy": heavy}))
"""


def help_texts(argvs: list[list[str]]) -> dict:
    proc = subprocess.run([sys.executable, "-c", HELP_PROBE % (argvs,)], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.splitlines()[-1])


def test_study_help_lists_every_study_without_loading_torch(capsys):
    from cerebtorch.commands import main

    assert main(["study", "--help"]) == 0 and main(["study"]) == 0
    texts = [capsys.readouterr().out, help_texts([["study"]])]
    assert texts[1]["heavy"] == []
    for text in (texts[0], texts[1]["texts"]["study"][1]):
        for name, line in STUDIES.items():
            assert name in text and line[:30] in " ".join(text.split())


def test_each_studys_help_shows_its_defaults_and_where_output_goes():
    from cerebtorch.studies import heights, noise, robustness as rb, tune, two_link

    for module in (rb, heights, two_link, noise, tune):
        name = module.__name__.rsplit(".", 1)[-1]
        with pytest.raises(SystemExit) as stop:
            module.main(["--help"])
        assert stop.value.code == 0, name
    data = help_texts([["study", name, "--help"] for name in STUDIES])
    assert data["heavy"] == []
    for argv, (code, text) in data["texts"].items():
        flat = " ".join(text.split())
        assert code == 0 and "--out" in text and "--executor" in text and "--conditions" in text, argv
        assert "(default: local)" in flat and "(default: 1)" in flat, argv
    flat = lambda name: " ".join(data["texts"][f"study {name} --help"][1].split())
    assert "--learners LEARNERS learners per condition (1..1024) (default: 16)" in flat("heights")
    assert "heights.json and heights.png" in flat("heights")
    assert "robustness.json/.csv/.md/.png" in flat("robustness")
    assert "tune.json/.md/.png, best_grid.yaml, best_fit.yaml" in flat("tune")


def test_compare_help_shows_its_defaults_and_that_it_writes_into_out(capsys):
    from cerebtorch.studies import compare

    with pytest.raises(SystemExit):
        compare.main(["--help"])
    flat = " ".join(capsys.readouterr().out.split())
    assert "--n-learners N_LEARNERS learners per model (default: 32)" in flat
    assert "--n-trials N_TRIALS trials per learner (default: 1000)" in flat
    assert "(default: runs/compare)" in flat and "without --docs, the report (comparators.md, figures/)" in flat


def test_compare_writes_into_out_unless_docs_names_a_page(tiny_run, tmp_path):
    from cerebtorch.studies import compare

    configs = tmp_path / "set"
    configs.mkdir()
    shutil.copy(ROOT / "configs" / "tiny.yaml", configs)
    out = tiny_run.parents[1]
    page = tmp_path / "page.md"
    page.write_text("# kept\n\n<!-- results -->\nold\n<!-- /results -->\n")
    try:
        assert compare.main(["--configs", str(configs), "--out", str(out), "--report-only", "--docs", str(page)]) == 0
        assert not (out / "comparators.md").exists() and "old" not in page.read_text()
        assert page.read_text().startswith("# kept") and (tmp_path / "figures").is_dir()
        assert compare.main(["--configs", str(configs), "--out", str(out), "--report-only"]) == 0
        text = (out / "comparators.md").read_text()
        assert "<!-- results -->" in text and "2 learners" in text
        assert (out / "figures" / "comparators_learning_curves.png").is_file()
    finally:
        (out / "comparators.md").unlink(missing_ok=True)
        shutil.rmtree(out / "figures", ignore_errors=True)


def test_the_report_says_what_ran_and_what_each_column_means(reference_study):
    text = (reference_study / "robustness.md").read_text()
    assert "2 learners (seeds 3–4) × 25 trials" in text
    assert "2 conditions × 2 mechanisms" in text
    for column in ("**final hit**", "**trials to 50 %**", "**drift**", "**cost**"):
        assert column in text
    header = next(line for line in text.splitlines() if line.startswith("| condition | mechanism"))
    assert "trials to 50 %" in header and "drift ms / kept trial" in header and "cost ms / learner-trial" in header


def test_two_grids_give_a_section_and_a_figure_panel_each_and_docs_keeps_the_prose(tiny_grid, reference_study,
                                                                                    tmp_path):
    from cerebtorch.studies.robustness_figure import THRESHOLDS, build_figure
    from cerebtorch.studies.robustness_report import with_cost_ratios

    wide = tmp_path / "wide.yaml"
    wide.write_text(TINY_GRID.replace("[3.5]", "[3.5, 2.5]"))
    out = tmp_path / "both"
    shutil.copytree(reference_study / "conditions", out / "conditions")      # the shared conditions
    page = tmp_path / "docs" / "robustness.md"
    page.parent.mkdir()
    page.write_text("# Robustness\n\nprose before\n\n<!-- results -->\nold table\n<!-- /results -->\n\nprose after\n")
    assert robustness.main(["--grid", str(tiny_grid), "--grid", str(wide), "--out", str(out),
                            "--docs", str(page)]) == 0
    text = page.read_text()
    assert text.startswith("# Robustness\n\nprose before") and text.rstrip().endswith("prose after")
    assert "old table" not in text and "### Grid `tiny.yaml`" in text and "### Grid `wide.yaml`" in text
    assert (page.parent / "figures" / "robustness.png").stat().st_size > 10_000
    assert (page.parent / "figures" / "robustness.csv").read_text().count("wide.yaml,") == 6
    study = json.loads((out / "robustness.json").read_text())
    fig = build_figure(with_cost_ratios(study), study["grids"], study["mechanisms"])
    assert len(fig.axes) == 2
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    for value, meaning, _ in THRESHOLDS:
        assert f"{value:.2f}: {meaning}" in labels
    assert {"paper: median, IQR", "matched: median, IQR", "baseline (defaults)"} <= set(labels)
    # matched against paper on the same condition: the cost ratio is the ratio of the two costs
    by = {(r["grid"], r["condition"], r["mechanism"]): r for r in with_cost_ratios(study)}
    r, base = by[("wide.yaml", "height_m=2.5", "matched")], by[("wide.yaml", "height_m=2.5", "paper")]
    assert r["cost_ratio"] == pytest.approx(r["cost_ms_per_learner_trial"] / base["cost_ms_per_learner_trial"])


def test_a_notebook_run_as_a_script_saves_its_figures(tmp_path, monkeypatch, capsys):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from cerebtorch.analysis.script_figures import figures_to_files

    monkeypatch.delitem(sys.modules, "ipykernel", raising=False)
    monkeypatch.setattr(plt, "show", plt.show)                         # restored after the test
    shown = []
    display = figures_to_files(str(tmp_path / "notebooks" / "09_x.py"), shown.append)
    plt.plot([0, 1])
    plt.show()
    display(Figure(), "a table")
    folder = tmp_path / "runs" / "notebooks" / "09_x"
    assert sorted(p.name for p in folder.iterdir()) == ["figure_01.png", "figure_02.png"]
    assert shown == ["a table"] and f"figure saved: {folder / 'figure_01.png'}" in capsys.readouterr().out
    assert figures_to_files(None, print) is print                          # no script: unchanged
