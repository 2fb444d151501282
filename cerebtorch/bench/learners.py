r"""What each learner of a comparison costs: CPU time per learner-trial and memory per learner,
all learners side by side in one run.

    python -m cerebtorch.bench.learners configs/compare/*.yaml [--n-learners 32] [--n-trials 10] [--warmup 3]

Time: every config's :class:`~cerebtorch.task.throwing.ThrowingTask` (its ``model.config``,
``--n-learners`` learners) is built in this process and warmed up (``--warmup`` trials, at least
the three that fill swing caches and load numba kernels; more time the learners as they are once
trained); then, ``--repeats`` times, each runs ``--n-trials`` trials in turn, so that every
learner sees the same load; the process CPU time of a repeat over (trials x learners) is one
sample, the median over repeats is reported (ms per learner-trial, one torch thread).

Memory: per config, two fresh processes build the task and run its first trial (all learners on
the same swing) with 1 and with ``--memory-learners`` (256) learners, each measuring its peak resident-set
growth from before the task was built (Linux's peak counter reset after a warm-up task,
:func:`peak_rss_mib`); the difference
over the extra learners is the marginal memory of one learner (MiB: its weights, optimiser state
and its share of the trial's working memory; what learners share, such as a swing's PF traces,
is not in it). The learner's checkpointed state per learner (``state_dict`` tensors, extra state
included) is reported beside it. Speed is measured here, never asserted.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch

WARMUP_TRIALS = 3


def task_from_config(path: Path, n_learners: int, seed: int = 0):
    """The :class:`ThrowingTask` of a ``cerebtorch fit`` YAML's ``model.config``."""
    import yaml

    from cerebtorch.task.config_io import config_from_dict
    from cerebtorch.task.throwing import ThrowingTask

    data = yaml.safe_load(Path(path).read_text()) or {}
    config = config_from_dict((data.get("model") or {}).get("config"), f"{Path(path).name}: model.config")
    return ThrowingTask(config, n_learners=n_learners, seed=seed)


def state_bytes_per_learner(task) -> float:
    """Bytes of the learner's checkpointed state (``state_dict``, extra state included) per learner."""
    buffer = io.BytesIO()
    torch.save(task.learner.state_dict(), buffer)
    return buffer.tell() / task.n_learners


def cpu_times(tasks: dict, n_trials: int, repeats: int) -> dict[str, list[float]]:
    """Name -> ms of process CPU per learner-trial, one sample per repeat, learners in turn."""
    samples: dict[str, list[float]] = {name: [] for name in tasks}
    for _ in range(repeats):
        for name, task in tasks.items():
            start = time.process_time()
            for _ in range(n_trials):
                task.trial()
            samples[name].append(1e3 * (time.process_time() - start) / (n_trials * task.n_learners))
    return samples


def peak_rss_mib(config: Path, n_learners: int, n_trials: int) -> float:
    """Peak resident-set growth (MiB) of building and running ``n_trials`` trials of ``config``
    with ``n_learners`` learners, in a fresh process: a one-learner task first runs two trials
    (imports, numba kernels: their peak would hide everything else), then Linux's peak counter
    is reset (``/proc/self/clear_refs``) and the peak is read after the measured task's trials."""
    code = ("import gc, sys, torch; torch.set_num_threads(1);"
            "from cerebtorch.bench.learners import task_from_config, _status_kib;"
            "w = task_from_config(sys.argv[1], 1); [w.trial() for _ in range(2)]; del w; gc.collect();"
            "open('/proc/self/clear_refs', 'w').write('5'); base = _status_kib('VmRSS');"
            f"t = task_from_config(sys.argv[1], {int(n_learners)});"
            f"[t.trial() for _ in range({int(n_trials)})];"
            "print(_status_kib('VmHWM') - base)")
    out = subprocess.run([sys.executable, "-c", code, str(config)], capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1]) / 1024.0


def _status_kib(field: str) -> int:
    """A ``/proc/self/status`` memory field (kB), e.g. VmRSS (now) or VmHWM (peak since reset)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def benchmark(configs: dict[str, Path], n_learners: int = 32, n_trials: int = 10, repeats: int = 3,
              memory: bool = True, memory_learners: int = 256, warmup: int = WARMUP_TRIALS) -> dict:
    """Name -> {cpu_ms_per_learner_trial (median), samples, state_kib_per_learner,
    marginal_mib_per_learner}, and the conditions under ``"_conditions"``."""
    saved = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        tasks = {name: task_from_config(path, n_learners) for name, path in configs.items()}
        for task in tasks.values():
            for _ in range(max(warmup, WARMUP_TRIALS)):
                task.trial()
        samples = cpu_times(tasks, n_trials, repeats)
        out = {name: {"cpu_ms_per_learner_trial": statistics.median(samples[name]), "samples": samples[name],
                      "state_kib_per_learner": state_bytes_per_learner(task) / 1024.0}
               for name, task in tasks.items()}
    finally:
        torch.set_num_threads(saved)
    for name, path in configs.items():
        if memory and memory_learners > 1:
            # one trial: every learner is on the first swing, so what learners share (a swing's PF
            # traces) is counted once in both processes; later trials spread the learners over
            # gain levels, and the cache of their swings would grow with B
            grow = peak_rss_mib(path, memory_learners, 1) - peak_rss_mib(path, 1, 1)
            out[name]["marginal_mib_per_learner"] = grow / (memory_learners - 1)
        else:
            out[name]["marginal_mib_per_learner"] = None
    first = next(iter(configs))
    for name in configs:
        out[name]["ratio_to_first"] = out[name]["cpu_ms_per_learner_trial"] / out[first]["cpu_ms_per_learner_trial"]
    out["_conditions"] = {"n_learners": n_learners, "n_trials": n_trials, "repeats": repeats,
                          "warmup": max(warmup, WARMUP_TRIALS),
                          "memory_learners": memory_learners if memory else None,
                          "torch_threads": 1, "load_average": os.getloadavg()[0],
                          "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cerebtorch.bench.learners", allow_abbrev=False,
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("configs", nargs="+", type=Path, help="cerebtorch fit YAMLs, one learner each")
    parser.add_argument("--n-learners", type=int, default=32)
    parser.add_argument("--n-trials", type=int, default=10, help="timed trials per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=WARMUP_TRIALS,
                        help=f"untimed trials before timing (at least {WARMUP_TRIALS}; more: trained learners)")
    parser.add_argument("--no-memory", action="store_true", help="skip the two processes per config")
    parser.add_argument("--memory-learners", type=int, default=256,
                        help="learners of the larger memory process (many: the allocator's granularity "
                             "is spread over more learners)")
    parser.add_argument("--json", type=Path, default=None, help="also write the result here")
    args = parser.parse_args(argv)
    result = benchmark({p.stem: p for p in args.configs}, args.n_learners, args.n_trials, args.repeats,
                       memory=not args.no_memory, memory_learners=args.memory_learners, warmup=args.warmup)
    print(json.dumps(result, indent=1))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
