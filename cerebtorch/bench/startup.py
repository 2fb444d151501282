"""``cerebtorch bench --startup``: how long the commands take to start, beside the bare imports.

Every command runs as a fresh process (as a user starts it), ``--repeat`` times, the commands
alternating so that a change of load hits each alike; the median wall time of each is printed.
The rows: ``python -c "import torch"`` and ``python -c "import torch, pytorch_lightning"`` (what
no command that trains can go below), ``cerebtorch --version``, ``--help``, ``fit --help``,
``window --alpha-per-s 30 --json``, and ``fit --config paper --model.n_trials 1``: to its first
trial (the process stops as the first trial starts) and whole (one trial, figures off).

The first-trial row also counts the numba kernels the process loaded from numba's on-disk cache
and those it compiled (``NUMBA_DEBUG_CACHE``): on a warm cache, none compiled.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

FIRST_TRIAL_PROBE = """
import os, sys
import cerebtorch.task.throwing as throwing

def first_trial(self, *args, **kwargs):
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)

throwing.ThrowingTask.trial = first_trial
from cerebtorch.commands import main
sys.argv = ["cerebtorch", *sys.argv[1:]]
raise SystemExit(main(sys.argv[1:]))
"""
"""``python -c`` this with ``fit ...``: the fit, stopped (exit 0) as its first trial starts"""


def _cerebtorch(*args: str) -> list[str]:
    return [sys.executable, "-m", "cerebtorch", *args]


def rows(run_root: str) -> dict[str, list[str]]:
    """The commands timed, by row name (``run_root``: where the fits write)."""
    fit = ["fit", "--config", "paper", "--model.n_trials", "1", "--run.figures", "false", "--run.root", run_root]
    return {
        "import torch": [sys.executable, "-c", "import torch"],
        "import torch, pytorch_lightning": [sys.executable, "-c", "import torch, pytorch_lightning"],
        "cerebtorch --version": _cerebtorch("--version"),
        "cerebtorch --help": _cerebtorch("--help"),
        "cerebtorch window --help": _cerebtorch("window", "--help"),
        "cerebtorch fit --help": _cerebtorch("fit", "--help"),
        "cerebtorch window --alpha-per-s 30 --json": _cerebtorch("window", "--alpha-per-s", "30", "--json"),
        "fit paper, to its first trial": [sys.executable, "-c", FIRST_TRIAL_PROBE, *fit],
        "fit paper, 1 trial, whole": _cerebtorch(*fit),
    }


def time_command(cmd: list[str], env: dict | None = None) -> tuple[float, subprocess.CompletedProcess]:
    """Wall seconds of ``cmd`` as a fresh process, and the process (it must exit 0)."""
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        tail = " | ".join((proc.stderr or proc.stdout).strip().splitlines()[-3:])
        raise RuntimeError(f"{' '.join(cmd[:4])}... exited {proc.returncode}: {tail}")
    return seconds, proc


def numba_cache_counts(stderr: str) -> dict[str, int]:
    """Kernels loaded from numba's cache and kernels compiled (and saved), from the lines
    ``NUMBA_DEBUG_CACHE=1`` prints."""
    return {"loaded": stderr.count("[cache] data loaded"), "compiled": stderr.count("[cache] data saved")}


def measure_startup(repeat: int = 3) -> dict:
    """Median wall seconds of every row over ``repeat`` alternating rounds, the numba cache counts
    of the first-trial row (its last round) and the load average before and after."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    env.setdefault("OMP_NUM_THREADS", "1")
    report = {"repeat": repeat, "load_average": list(os.getloadavg()), "python": sys.version.split()[0]}
    times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="cerebtorch-startup-") as root:
        commands = rows(root)
        for _ in range(repeat):
            for name, cmd in commands.items():
                probe = name.endswith("first trial")
                seconds, proc = time_command(cmd, {**env, "NUMBA_DEBUG_CACHE": "1"} if probe else env)
                times.setdefault(name, []).append(seconds)
                if probe:
                    report["numba_cache"] = numba_cache_counts(proc.stdout + proc.stderr)
    report["median_s"] = {name: statistics.median(t) for name, t in times.items()}
    report["runs_s"] = times
    report["load_average_end"] = list(os.getloadavg())
    return report


def format_startup(report: dict) -> str:
    """The report as a table, each cerebtorch row beside the bare import it cannot go below."""
    med = report["median_s"]
    bare = med["import torch, pytorch_lightning"]
    lines = [f"cerebtorch bench --startup: median wall seconds of {report['repeat']} fresh processes each "
             f"(load {' '.join(f'{x:.2f}' for x in report['load_average'])} at start, "
             f"{' '.join(f'{x:.2f}' for x in report['load_average_end'])} at end)"]
    width = max(map(len, med))
    for name, seconds in med.items():
        extra = f"   ({seconds - bare:+.2f} s over import torch, pytorch_lightning)" if name.startswith("fit") \
            or name.endswith("fit --help") else ""
        lines.append(f"  {name:<{width}}  {seconds:7.2f}{extra}")
    cache = report.get("numba_cache", {})
    lines.append(f"  numba kernels at fit start: {cache.get('loaded', 0)} loaded from the cache, "
                 f"{cache.get('compiled', 0)} compiled")
    return "\n".join(lines)


def startup_command(args) -> int:
    """``cerebtorch bench --startup [--repeat N] [--json]``."""
    from cerebtorch.validation import check_int

    check_int("--repeat", args.repeat, 1, 100)
    report = measure_startup(args.repeat)
    print(json.dumps(report) if args.json else format_startup(report))
    return 0
