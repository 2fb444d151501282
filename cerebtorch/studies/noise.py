r"""Noise study: hit rate, release spread and release robustness under sensory, motor and timing noise.

``python -m cerebtorch.studies.noise --out DIR`` runs, for each noise kind at each level, B
learners (seeds ``seed .. seed + B - 1``) for N trials of the paper's task (:class:`~cerebtorch.task.throwing.ThrowingTask`
with the default :class:`~cerebtorch.task.config.ThrowingConfig`, only ``config.noise`` changed), and writes
``noise_study.json`` (every learner's numbers, the summaries, the command and its CPU time) and
the figures ``noise_summary.png`` and ``noise_edge_distance.png`` into DIR. The noise-free level
is one run shared by the three kinds (the same config). ``--quick`` is a seconds-long smoke run.

Per learner, over its last ``--last`` trials:

* hit rate (real target);
* release-state spread: sd of the release time (ms), of θ (deg) and of θ̇ (deg/s) at release (the
  arm's real state: under motor noise the real swing, not the ideal one);
* edge distance: for each release at time t on the learner's gain α of that trial, the signed
  distance (ms) from t to the nearest edge of the exact good window of the *noise-free* swing at α
  (:func:`cerebtorch.physics.window.good_window`): positive inside the window, negative outside;
  reported as the mean over all releases and the mean over the releases inside;
* the same mean for a release spread uniformly over that window (:func:`uniform_edge_distance_ms`,
  closed form: an interval of length L contributes L/4, weighted by L / W), and the ratio
  measured-inside / uniform (> 1: the learned releases sit deeper inside the window than a
  uniform release would; < 1: nearer its edges);
* the final gain α and the window width W at it (a lower gain has a wider window).

Medians and inter-quartile ranges across learners are reported per (kind, level).

This module is the command line; the study lives beside it: :mod:`~cerebtorch.studies.noise_conditions`
(kinds, levels, the runner), :mod:`~cerebtorch.studies.noise_metrics` (edge distances, per-learner
numbers), :mod:`~cerebtorch.studies.noise_report` (figures, table, files, ``--combine``) and
:mod:`~cerebtorch.studies.noise_bench` (``--bench``, ``--profile``).
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from statistics import median

from cerebtorch.studies.noise_conditions import DEFAULT_LEVELS, KINDS, QUICK, assemble, conditions
from cerebtorch.studies.study_cli import add_run_options, executor_of, portable, run_study, study_parser
from cerebtorch.validation import ConfigError

BENCH_KINDS = ("sensory", "motor", "jitter", "none")
"""the noise kinds --profile takes (:data:`cerebtorch.studies.noise_bench.BENCH_NOISE`)"""


def _levels(text: str, option: str, upper: float) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{option}: comma-separated numbers expected, got {text!r}") from None
    for v in values:
        if not (math.isfinite(v) and 0 <= v <= upper):
            raise ConfigError(f"{option}: each level must be in [0, {upper:g}], got {v!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = study_parser("cerebtorch study noise", __doc__)
    parser.add_argument("--out", default="runs/noise", help="folder for the stored conditions, noise_study.json, "
                        "noise_table.md and the figures (created)")
    parser.add_argument("--learners", type=int, default=16, help="learners per level (seeds seed..seed+B-1)")
    parser.add_argument("--trials", type=int, default=800, help="trials per learner")
    parser.add_argument("--last", type=int, default=100, help="trials at the end the metrics are taken over")
    parser.add_argument("--seed", type=int, default=0, help="seed of learner 0")
    parser.add_argument("--kinds", default=",".join(KINDS), help=f"noise kinds to run, from {KINDS}")
    parser.add_argument("--sensory-levels", default=None, help="sensory sd levels, fractions of each variable's range")
    parser.add_argument("--motor-levels", default=None, help="motor torque sd levels (N m)")
    parser.add_argument("--jitter-levels", default=None, help="release-time jitter sd levels (ms)")
    parser.add_argument("--quick", action="store_true", help="seconds-long smoke run (2 learners, 20 trials)")
    parser.add_argument("--combine", nargs="+", default=None, metavar="DIR",
                        help="merge the noise_study.json of these runs into --out (no new trials)")
    parser.add_argument("--bench", action="store_true",
                        help="only time task.trial() per noise kind at B = 1 and 16 and print it")
    parser.add_argument("--profile", choices=BENCH_KINDS, default=None,
                        help="only print a cProfile of 5 trials (B = 1) with this noise kind")
    add_run_options(parser)
    args = parser.parse_args(argv)
    if args.profile or args.bench:
        import torch

        from cerebtorch.studies.noise_bench import bench, profile
    if args.profile:
        profile(args.profile)
        return 0
    if args.bench:
        print(f"torch threads {torch.get_num_threads()}, load average {os.getloadavg()}")
        bench()
        print(f"load average at the end {os.getloadavg()}")
        return 0
    try:
        kinds = [k for k in args.kinds.split(",") if k]
        for k in kinds:
            if k not in KINDS:
                raise ConfigError(f"--kinds: {k!r} is not one of {KINDS}")
        if args.quick:
            learners, trials, last = QUICK["learners"], QUICK["trials"], QUICK["last"]
            levels = {k: QUICK["levels"][k] for k in kinds}
        else:
            learners, trials, last = args.learners, args.trials, args.last
            levels = {k: DEFAULT_LEVELS[k] for k in kinds}
        upper = {"sensory": 10.0, "motor": 1000.0, "jitter": 100.0}
        for k, text in (("sensory", args.sensory_levels), ("motor", args.motor_levels), ("jitter", args.jitter_levels)):
            if text is not None and k in levels:
                levels[k] = _levels(text, f"--{k}-levels", upper[k])
        if not 1 <= learners <= 4096:
            raise ConfigError(f"--learners must be in [1, 4096], got {learners}")
        if not 2 <= trials <= 1_000_000:
            raise ConfigError(f"--trials must be in [2, 1000000], got {trials}")
        if not 2 <= last <= trials:
            raise ConfigError(f"--last must be in [2, --trials={trials}], got {last}")
        if not 0 <= args.seed < 2**62:
            raise ConfigError(f"--seed must be in [0, 2**62), got {args.seed}")
    except ConfigError as e:
        print(f"cerebtorch study noise: {e}", file=sys.stderr)
        return 2
    from cerebtorch.studies.noise_report import combine, write_study

    out_dir = Path(args.out)
    if args.combine:
        try:
            study = combine([Path(p) for p in args.combine])
        except (ConfigError, OSError, KeyError, json.JSONDecodeError) as e:
            print(f"cerebtorch study noise: --combine: {e}", file=sys.stderr)
            return 2
        out_dir.mkdir(parents=True, exist_ok=True)
        write_study(study, out_dir)
        print(f"wrote {out_dir / 'noise_study.json'} from {len(args.combine)} runs")
        return 0
    executor = executor_of(args)
    wall0 = time.perf_counter()
    describe = lambda r: (f"{len(r['learners'])} x {trials} trials, {r['cpu_s']:.1f} CPU s, median hit rate "
                          f"{median(m['hit_rate'] for m in r['learners']):.2f}")
    records = run_study(conditions(levels, learners, trials, last, args.seed), args, describe, executor=executor)
    import torch

    study = assemble(levels, records)
    study.update({
        "command": "python -m cerebtorch.studies.noise " + " ".join(portable(sys.argv[1:] if argv is None else argv)),
        "learners": learners, "trials": trials, "last": last, "seed": args.seed,
        "levels": {k: list(v) for k, v in levels.items()},
        "cpu_s": sum(r["result"]["cpu_s"] for r in records), "wall_s": time.perf_counter() - wall0,
        "torch_threads": torch.get_num_threads(), "torch": torch.__version__, "python": platform.python_version(),
        "load_average_at_end": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    })
    write_study(study, out_dir)
    print(f"wrote {out_dir / 'noise_study.json'} ({study['cpu_s']:.0f} CPU s, {study['wall_s']:.0f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
