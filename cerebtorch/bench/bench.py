r"""``cerebtorch bench``: trial rate of the paper model, and of the reference network beside its peers.

Paper model (default :class:`~cerebtorch.task.throwing.ThrowingConfig`): for each B a fresh
worker process builds a :class:`~cerebtorch.task.throwing.ThrowingTask`, fills the swing cache for
every gain level the timed trials can reach (a learner rises at most one level per trial) and
runs ``--warmup`` trials (the first compiles or loads the numba kernels); both one-time costs are
reported apart. It then times ``--trials`` trials one by one and reports the median. A process
per B makes the peak memory clean: on the CPU it is the peak resident set (``ru_maxrss``) minus
the resident set before the task was built; on CUDA ``torch.cuda.max_memory_allocated``.

``--peers`` runs the reference network (:mod:`cerebtorch.bench.reference`) in this
process: cerebtorch's event-driven path and its eager dense-torch path, Brian2 and BindsNET
(:mod:`cerebtorch.bench.peers`) on the same work, and prints the ratios. A peer that is not
installed is reported as such (``scripts/peers_env.sh`` sets them up in their own venv).
``--startup`` times the commands' start-up instead (:mod:`cerebtorch.bench.startup`).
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

from cerebtorch.cli_args import OneLineParser
from cerebtorch.validation import ConfigError, check_int, check_memory, check_range

DEFAULT_BATCH_SIZES = (1, 32, 256, 1024, 4096)
PEER_BATCH_SIZES = (1, 32, 256)
NOISE_BATCH_SIZES = (1, 16, 256)


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure_paper_model(n_learners: int, trials: int, warmup: int, device: str, max_seconds: float,
                        seed: int = 0, case: str = "none") -> dict:
    """One B: one-time costs, median ms per trial (wall and process CPU), learner-trials/s and peak
    memory, for the benchmark case ``case`` (:mod:`cerebtorch.bench.cases`)."""
    import torch

    from cerebtorch.bench.cases import bench_config
    from cerebtorch.task.throwing import ThrowingTask

    config = bench_config(case)
    cuda = device.startswith("cuda")
    if cuda:
        torch.cuda.reset_peak_memory_stats()
        base = torch.cuda.memory_allocated()
    base_rss = _rss_mb()
    task = ThrowingTask(config, n_learners=n_learners, seed=seed, device=device)
    levels = min(config.curriculum.max_level, warmup + trials) + 1
    start = time.perf_counter()
    saved = task.gain_level.clone()
    if not config.noise.swing_is_noisy:   # noisy swings are never cached: nothing to fill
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
    times, cpu, begin = [], [], time.perf_counter()
    for _ in range(trials):
        t0, c0 = time.perf_counter(), time.process_time()
        task.trial()
        _sync(device)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if time.perf_counter() - begin > max_seconds:
            break
    ms = 1000.0 * statistics.median(times)
    peak = ((torch.cuda.max_memory_allocated() - base) / 2**20 if cuda else _peak_rss_mb() - base_rss)
    return {"B": n_learners, "case": case, "ms_per_trial": ms, "ms_per_learner_trial": ms / n_learners,
            "learner_trials_per_s": n_learners / (ms / 1000.0),
            "cpu_ms_per_learner_trial": 1000.0 * statistics.median(cpu) / n_learners,
            "peak_mem_mb": peak, "peak_mem_mb_per_learner": peak / n_learners,
            "trials_timed": len(times), "ms_per_trial_min": 1000.0 * min(times),
            "swing_cache_fill_s": fill_s, "swing_levels_filled": levels if not config.noise.swing_is_noisy else 0,
            "first_trial_s": warm[0] if warm else None,
            "groups_at_end": len(set(task.gain_level.tolist()))}


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        import torch

        torch.cuda.synchronize()


def _worker(argv: list[str]) -> int:
    n, trials, warmup, device, max_seconds, threads, case = argv
    from cerebtorch.network.threads import apply_threads

    used = apply_threads(int(n), None if threads == "auto" else int(threads), device)
    row = measure_paper_model(int(n), int(trials), int(warmup), device, float(max_seconds), case=case)
    print(json.dumps({**row, "threads_requested": threads, "threads": used}))
    return 0


def _run_worker(n: int, threads: str, args) -> dict:
    cmd = [sys.executable, "-m", "cerebtorch.bench.bench", "--worker", str(n), str(args.trials),
           str(args.warmup), args.device, str(args.max_seconds), threads, args.noise]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        return {"B": n, "threads_requested": threads, "ms_per_trial": None, "learner_trials_per_s": None,
                "peak_mem_mb": None, "error": f"worker exited {proc.returncode}: {' | '.join(tail)}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _threads_list(text: str) -> list[str]:
    """``--threads``: ``auto`` or a positive integer, or several separated by commas."""
    out = []
    for part in (x.strip().lower() for x in text.split(",")):
        if part in ("auto", "0"):
            out.append("auto")
        elif part.isdigit() and 1 <= int(part) <= 1024:
            out.append(str(int(part)))
        else:
            raise argparse.ArgumentTypeError(f"--threads must be 'auto' or integers in [1, 1024] separated "
                                             f"by commas, got {text!r}")
    if not out or len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"--threads must list each setting once, got {text!r}")
    return out


def _batch_sizes(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--batch-sizes must be integers separated by commas, got {text!r}") from None
    if not sizes or any(b < 1 or b > 1 << 20 for b in sizes):
        raise argparse.ArgumentTypeError(f"--batch-sizes must be in [1, 1048576], got {text!r}")
    return sizes


def check_args(args) -> None:
    """Refuse, naming the option, a value the benchmark cannot run with (ConfigError)."""
    import torch

    from cerebtorch.task.config import ThrowingConfig

    check_int("--trials", args.trials, 1, 100_000)
    check_int("--warmup", args.warmup, 0, 10_000)
    check_int("--repeat", args.repeat, 1, 100)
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
    from cerebtorch.bench.cases import CASES

    p = OneLineParser(prog="cerebtorch bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--batch-sizes", type=_batch_sizes, default=None,
                   help="learners per run, comma-separated (default 1,32,256,1024,4096; with --noise 1,16,256)")
    p.add_argument("--trials", type=int, default=10, help="timed trials per B (default 10)")
    p.add_argument("--warmup", type=int, default=2, help="untimed trials per B after the cache fill")
    p.add_argument("--max-seconds", type=float, default=120.0,
                   help="stop timing a B after this many seconds (at least one trial is timed)")
    p.add_argument("--device", default=os.environ.get("CEREBTORCH_DEVICE", "cpu"),
                   help="torch device (default: $CEREBTORCH_DEVICE or cpu)")
    p.add_argument("--threads", type=_threads_list, default=["auto"],
                   help="kernel threads: 'auto' (chosen from B, or $CEREBTORCH_THREADS), N, or several "
                        "to compare side by side, e.g. auto,1,2 (torch itself runs on one thread)")
    p.add_argument("--noise", choices=CASES, default="none",
                   help="the paper model noise-free (default), with sensory (0.01) or motor (1 N m) noise, "
                        "or the two-link arm with motor noise")
    p.add_argument("--repeat", type=int, default=1,
                   help="run every setting this many times, alternating, and report medians (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--startup", action="store_true",
                   help="instead: the start-up times of --version, --help, window and fit to its first "
                        "trial, beside the bare imports of torch and Lightning (cerebtorch.bench.startup)")
    p.add_argument("--peers", action="store_true",
                   help="also run the reference network: cerebtorch, Brian2, BindsNET, in this run")
    p.add_argument("--peer-batch-sizes", type=_batch_sizes, default=list(PEER_BATCH_SIZES))
    p.add_argument("--peer-trials", type=int, default=5, help="timed trials per system and B")
    return p


def bench_command(argv: list[str]) -> int:
    if argv[:1] == ["--worker"]:
        return _worker(argv[1:])
    args = _parser().parse_args(argv)
    if args.startup:
        from cerebtorch.bench.startup import startup_command

        return startup_command(args)
    import torch

    from cerebtorch.bench.repeat import median_peers, median_rows, relative_to_best

    if args.batch_sizes is None:
        args.batch_sizes = list(DEFAULT_BATCH_SIZES if args.noise == "none" else NOISE_BATCH_SIZES)
    check_args(args)                # ConfigError: one line, exit 2 (cerebtorch.commands.errors)
    device_name = (torch.cuda.get_device_name(args.device) if args.device.startswith("cuda")
                   else f"cpu ({os.cpu_count()} cores)")
    report = {"device": device_name, "torch": torch.__version__, "threads": ",".join(args.threads),
              "noise": args.noise, "repeat": args.repeat, "load_average": list(os.getloadavg()), "results": []}
    for n in args.batch_sizes:
        runs: dict = {t: [] for t in args.threads}
        for _ in range(args.repeat):          # settings alternate, so load drifts hit each alike
            for t in args.threads:
                runs[t].append(_run_worker(n, t, args))
        for t in args.threads:
            report["results"].append(median_rows(runs[t]))
        if not args.json:
            print(f"  B={n}: done", file=sys.stderr, flush=True)
    if len(args.threads) > 1:
        report["relative_to_best"] = relative_to_best(report["results"])
    if args.peers:
        from cerebtorch.bench.peers import run_peers

        say = None if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
        # every system on the first setting's thread count (auto: one, as torch's own ops want)
        torch.set_num_threads(1 if args.threads[0] == "auto" else int(args.threads[0]))
        peer_runs = [run_peers(args.peer_batch_sizes, args.peer_trials, log=say) for _ in range(args.repeat)]
        report["peers"] = median_peers(peer_runs) if args.repeat > 1 else peer_runs[0]
    report["load_average_end"] = list(os.getloadavg())
    if args.json:
        print(json.dumps(report))
    else:
        print(format_report(report))
    return 0


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def format_report(report: dict) -> str:
    load = "/".join(f"{x:.1f}" for x in report.get("load_average", []))
    end = "/".join(f"{x:.1f}" for x in report.get("load_average_end", []))
    lines = [f"cerebtorch bench: paper model, noise {report.get('noise', 'none')} | device {report['device']} | "
             f"torch {report['torch']} | threads {report['threads']} | repeat {report.get('repeat', 1)} "
             f"(medians) | load average {load} -> {end}",
             "peak memory: CPU peak RSS minus RSS before the task was built (CUDA: allocator peak); "
             "CPU ms: the worker's process CPU time (all its threads)", "",
             "| B | threads | ms / trial | ms / learner-trial | learner-trials / s | CPU ms / learner-trial "
             "| peak mem (MB) | MB / learner | swing cache fill (s) | first trial (s) |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in report["results"]:
        label = f"{r.get('threads_requested', '-')}" + (f" ({r['threads']})" if "threads" in r else "")
        if r.get("error"):
            lines.append(f"| {r['B']} | {label} | error: {r['error']} | | | | | | | |")
            continue
        lines.append(f"| {r['B']} | {label} | {r['ms_per_trial']:.2f} | {r['ms_per_learner_trial']:.3f} | "
                     f"{r['learner_trials_per_s']:.0f} | {_fmt(r.get('cpu_ms_per_learner_trial'), '.3f')} | "
                     f"{r['peak_mem_mb']:.0f} | {r['peak_mem_mb_per_learner']:.2f} | "
                     f"{r['swing_cache_fill_s']:.2f} ({r['swing_levels_filled']} levels) | "
                     f"{_fmt(r.get('first_trial_s'), '.2f')} |")
    if "relative_to_best" in report:
        settings = list(dict.fromkeys(r.get("threads_requested") for r in report["results"]))
        lines += ["", "ms per trial / the best setting's at the same B:", "",
                  "| B | " + " | ".join(f"threads {t}" for t in settings) + " |",
                  "| ---: |" + " ---: |" * len(settings)]
        for B, row in report["relative_to_best"].items():
            lines.append(f"| {B} | " + " | ".join(_fmt(row.get(t), ".2f") for t in settings) + " |")
    if "peers" in report:
        from cerebtorch.bench.peers import format_peers

        lines += ["", format_peers(report["peers"])]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(bench_command(sys.argv[1:]))
