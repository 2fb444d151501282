"""Studies: scripted experiments beyond the paper, each over the same model and task, writing their raw
numbers and figures (docs/extensions.md, docs/noise.md, docs/robustness.md).

Every study is a list of conditions (:class:`~cerebtorch.studies.conditions.Condition`) run by one
executor (:mod:`cerebtorch.studies.executors`: a local process pool or Ray), each condition's
result stored in ``--out`` as it finishes, keyed by its fingerprint
(:mod:`cerebtorch.studies.result_store`), so a rerun computes only what is missing.

This module imports nothing heavy: ``cerebtorch study --help`` reads :data:`STUDIES` from it.
"""

STUDIES = {
    "first_trials": "the first trials of the paper's, the matched and the self-timed release rules: hit rate, "
                    "window, gain, concentration (docs/robustness.md)",
    "heights": "three target heights learned together against each alone (docs/extensions.md)",
    "noise": "sensory, motor and release-timing noise at several levels (docs/noise.md)",
    "robustness": "conditions x release mechanisms from one or more grids: final hit, trials to 50 %, "
                  "drift, cost (docs/robustness.md)",
    "two_link": "the two-link arm's release, with and without the release command's lead (docs/extensions.md)",
    "tune": "an Optuna search of rule parameters over a grid's conditions: the Pareto front of final hit "
            "and trials to 50 %",
}
"""``cerebtorch study NAME``: each name is the module :mod:`cerebtorch.studies`.NAME, whose ``main(argv)``
runs it; the text is the one-line description ``cerebtorch study --help`` lists"""


def usage() -> str:
    """What ``cerebtorch study --help`` prints."""
    width = max(map(len, STUDIES))
    lines = ["usage: cerebtorch study NAME [options]     ('cerebtorch study NAME --help': its options and defaults)",
             "", "studies:"]
    lines += [f"  {name:<{width}}  {text}" for name, text in STUDIES.items()]
    lines += ["", "Every study takes --out DIR (where it writes; a rerun into the same DIR computes only the "
              "conditions not stored there yet),",
              "--executor local|ray (--jobs N, --ray-address auto|HOST:PORT|none) and --conditions NAME,... "
              "(names or shell patterns).",
              "'cerebtorch compare --help': the learners compared on one task."]
    return "\n".join(lines)
