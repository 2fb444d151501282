r"""``cerebtorch bench``: trial rate of the paper model, and of the reference network beside its peers.

Paper model (default :class:`~cerebtorch.task.throwing.ThrowingConfig`): for each B a fresh
worker process builds a :class:`~cerebtorch.task.throwing.ThrowingTask`, fills the swing cache for
every gain level the timed trials can reach (a learner rises at most one level per trial) and
runs ``--warmup`` trials (the first compiles or loads the numba kernels); both one-time costs are
reported apart. It then times ``--trials`` trials one by one and reports the median. A process
per B makes the peak memory clean: on the CPU it is the peak resident set (``ru_maxrss``) minus
the resident set before the task was built; on CUDA ``torch.cuda.max_memory_allocated``.

``--peers`` runs the issue's reference network (:mod:`cerebtorch.bench.reference`) in this
process: cerebtorch's event-driven path and its eager dense-torch path, Brian2 and BindsNET
(:mod:`cerebtorch.bench.peers`) on the same work, and prints the ratios. A peer that is not
installed is reported as such (``scripts/peers_env.sh`` sets them up in their own venv).
Speed is measured here, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

import torch

from cerebtorch.validation import ConfigError, check_int, check_memory, check_range

DEFAULT_BATCH_SIZES = (1, 32, 256, 1024, 4096)
PEER_BATCH_SIZES = (1, 32, 256)


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure_paper_model(n_learners: int, trials: int, warmup: int, device: str, max_seconds: float,
                        seed: int = 0) -> dict:
    """One B: one-time costs, median ms per trial, learner-trials/s and peak memory."""
    from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

    config = ThrowingConfig()
    cuda = device.startswith("cuda")
    if cuda:
        torch.cuda.reset_peak_memory_stats()
        base = torch.cuda.memory_allocated()
    base_rss = _rss_mb()
    task = ThrowingTask(config, n_learners=n_learners, seed=seed, device=device)
    levels = min(config.curriculum.max_level, warmup + trials) + 1
    start = time.perf_counter()
    saved = task.gain_level.clone()
    for level in range(levels):       # the swings every timed trial can reach: one-time work
        task.gain_level.fill_(level)
        task.learner.groups(task.swing_batch())
    task.gain_level.copy_(saved)
    fill_s = time.perf_counter() - start
    warm = []
    for _ in range(warmup):
        t0 = time.perf_counter()
        task.trial()
        _sync(device)
        warm.append(time.perf_counter() - t0)
    times, begin = [], time.perf_counter()
    for _ in range(trials):
        t0 = time.perf_counter()
        task.trial()
        _sync(device)
        times.append(time.perf_counter() - t0)
        if time.perf_counter() - begin > max_seconds:
            break
    ms = 1000.0 * statistics.median(times)
    peak = ((torch.cuda.max_memory_allocated() - base) / 2**20 if cuda else _peak_rss_mb() - base_rss)
    return {"B": n_learners, "ms_per_trial": ms, "learner_trials_per_s": n_learners / (ms / 1000.0),
            "peak_mem_mb": peak, "peak_mem_mb_per_learner": peak / n_learners,
            "trials_timed": len(times), "ms_per_trial_min": 1000.0 * min(times),
            "swing_cache_fill_s": fill_s, "swing_levels_filled": levels,
            "first_trial_s": warm[0] if warm else None,
            "groups_at_end": len(set(task.gain_level.tolist()))}


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _worker(argv: list[str]) -> int:
    n, trials, warmup, device, max_seconds, threads = argv
    if int(threads) > 0:
        torch.set_num_threads(int(threads))
    print(json.dumps(measure_paper_model(int(n), int(trials), int(warmup), device, float(max_seconds))))
    return 0


def _run_worker(n: int, args) -> dict:
    cmd = [sys.executable, "-m", "cerebtorch.bench.bench", "--worker", str(n), str(args.trials),
           str(args.warmup), args.device, str(args.max_seconds), str(args.threads)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        return {"B": n, "ms_per_trial": None, "learner_trials_per_s": None, "peak_mem_mb": None,
                "error": f"worker exited {proc.returncode}: {' | '.join(tail)}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _batch_sizes(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--batch-sizes must be integers separated by commas, got {text!r}") from None
    if not sizes or any(b < 1 or b > 1 << 20 for b in sizes):
        raise argparse.ArgumentTypeError(f"--batch-sizes must be in [1, 1048576], got {text!r}")
    return sizes


class _OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one :class:`ConfigError` line (no usage block)."""

    def error(self, message: str):
        raise ConfigError(f"{message} (cerebtorch bench --help lists the options)")


def check_args(args) -> None:
    """Refuse, naming the option, a value the benchmark cannot run with (ConfigError)."""
    from cerebtorch.task.config import ThrowingConfig

    check_int("--trials", args.trials, 1, 100_000)
    check_int("--warmup", args.warmup, 0, 10_000)
    check_int("--threads", args.threads, 0, 4096)
    check_int("--peer-trials", args.peer_trials, 1, 100_000)
    check_range("--max-seconds", args.max_seconds, 0.0, 7 * 86400.0, lower_open=True)
    try:
        device = torch.device(args.device)
    except (RuntimeError, ValueError):
        raise ConfigError(f"--device must be a torch device such as cpu or cuda:0, got {args.device!r}") from None
    if device.type not in ("cpu", "cuda"):
        raise ConfigError(f"--device must be cpu or cuda[:N], got {args.device!r}")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"--device {args.device} but CUDA is not available")
    for n in args.batch_sizes:
        check_memory(ThrowingConfig(), n, field="--batch-sizes B")


def _parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog="cerebtorch bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--batch-sizes", type=_batch_sizes, default=list(DEFAULT_BATCH_SIZES),
                   help="learners per run, comma-separated (default 1,32,256,1024,4096)")
    p.add_argument("--trials", type=int, default=10, help="timed trials per B (default 10)")
    p.add_argument("--warmup", type=int, default=2, help="untimed trials per B after the cache fill")
    p.add_argument("--max-seconds", type=float, default=120.0,
                   help="stop timing a B after this many seconds (at least one trial is timed)")
    p.add_argument("--device", default=os.environ.get("CEREBTORCH_DEVICE", "cpu"),
                   help="torch device (default: $CEREBTORCH_DEVICE or cpu)")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--peers", action="store_true",
                   help="also run the reference network: cerebtorch, Brian2, BindsNET, in this run")
    p.add_argument("--peer-batch-sizes", type=_batch_sizes, default=list(PEER_BATCH_SIZES))
    p.add_argument("--peer-trials", type=int, default=5, help="timed trials per system and B")
    return p


def bench_command(argv: list[str]) -> int:
    if argv[:1] == ["--worker"]:
        return _worker(argv[1:])
    args = _parser().parse_args(argv)
    check_args(args)                # ConfigError: one line, exit 2 (cerebtorch.commands.errors)
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    device_name = (torch.cuda.get_device_name(args.device) if args.device.startswith("cuda")
                   else f"cpu ({os.cpu_count()} cores)")
    report = {"device": device_name, "torch": torch.__version__, "threads": torch.get_num_threads(),
              "results": []}
    for n in args.batch_sizes:
        row = _run_worker(n, args)
        report["results"].append(row)
        if not args.json:
            print(f"  B={n}: done", file=sys.stderr, flush=True)
    if args.peers:
        from cerebtorch.bench.peers import run_peers

        report["peers"] = run_peers(args.peer_batch_sizes, args.peer_trials,
                                    log=None if args.json else lambda s: print(s, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(report))
    else:
        print(format_report(report))
    return 0


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def format_report(report: dict) -> str:
    lines = [f"cerebtorch bench: paper model, default config | device {report['device']} | "
             f"torch {report['torch']} | threads {report['threads']}",
             "peak memory: CPU peak RSS minus RSS before the task was built (CUDA: allocator peak)", "",
             "| B | ms / trial | learner-trials / s | peak mem (MB) | MB / learner | swing cache fill (s) | first trial (s) |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in report["results"]:
        if r.get("error"):
            lines.append(f"| {r['B']} | error: {r['error']} | | | | | |")
            continue
        lines.append(f"| {r['B']} | {r['ms_per_trial']:.2f} | {r['learner_trials_per_s']:.0f} | "
                     f"{r['peak_mem_mb']:.0f} | {r['peak_mem_mb_per_learner']:.2f} | "
                     f"{r['swing_cache_fill_s']:.2f} ({r['swing_levels_filled']} levels) | "
                     f"{_fmt(r.get('first_trial_s'), '.2f')} |")
    if "peers" in report:
        from cerebtorch.bench.peers import format_peers

        lines += ["", format_peers(report["peers"])]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(bench_command(sys.argv[1:]))
