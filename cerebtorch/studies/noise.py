r"""Noise study: hit rate, release spread and release robustness under sensory, motor and timing noise.

``python -m cerebtorch.studies.noise --out DIR`` runs, for each noise kind at each level, B
learners (seeds ``seed .. seed + B - 1``) for N trials of the paper's task (:class:`ThrowingTask`
with the default :class:`ThrowingConfig`, only ``config.noise`` changed), and writes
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
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from cerebtorch.physics.window import good_window
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask
from cerebtorch.validation import ConfigError

KINDS = ("sensory", "motor", "jitter")
"""noise kinds, each a field of :class:`NoiseParams`"""
UNITS = {"sensory": "fraction of range", "motor": "N m", "jitter": "ms"}
DEFAULT_LEVELS = {"sensory": (0.0, 0.02, 0.05, 0.1), "motor": (0.0, 2.0, 5.0, 10.0),
                  "jitter": (0.0, 1.0, 2.0, 4.0)}
"""levels in the CLI's units: sensory sd as a fraction of each mossy variable's encoder range,
motor sd in N m (held over each 1 ms step), release-time jitter sd in ms"""
QUICK = dict(learners=2, trials=20, last=10, levels={"sensory": (0.0, 0.05), "motor": (0.0, 5.0),
                                                     "jitter": (0.0, 2.0)})


def noise_params(kind: str, level: float) -> NoiseParams:
    """The :class:`NoiseParams` of one kind at one level (CLI units)."""
    if kind == "sensory":
        return NoiseParams(sensory_sd=level)
    if kind == "motor":
        return NoiseParams(motor_sd_nm=level)
    if kind == "jitter":
        return NoiseParams(release_jitter_s=1e-3 * level)
    raise ConfigError(f"noise kind must be one of {KINDS}, got {kind!r}")


# ---------------------------------------------------------------------------- edge distances
def edge_distance_ms(release_ms: np.ndarray, intervals_ms) -> np.ndarray:
    """Signed distance (ms) from each release time to the nearest edge of the union of
    ``intervals_ms`` [(t0, t1)] (disjoint): positive inside an interval, negative outside,
    -inf where there are no intervals. ``release_ms`` (...,) -> (...,)."""
    t = np.asarray(release_ms, dtype=np.float64)
    if len(intervals_ms) == 0:
        return np.full(t.shape, -np.inf)
    edges = np.asarray(intervals_ms, dtype=np.float64)                            # (K, 2)
    lo, hi = edges[:, 0], edges[:, 1]
    inside = np.minimum(t[..., None] - lo, hi - t[..., None])                     # (..., K)
    # inside an interval: min(t - t0, t1 - t) > 0 for that one interval; outside: max over
    # intervals of that min is minus the distance to the nearest edge
    return inside.max(axis=-1)


def uniform_edge_distance_ms(intervals_ms) -> float:
    r"""Mean distance to the nearest edge of a release uniform over the union of intervals:
    :math:`\sum_k L_k^2/4 \,/\, \sum_k L_k` (an interval of length L: mean of min(u, L - u) over
    u uniform on [0, L] is L/4). NaN for an empty window."""
    lengths = np.asarray([t1 - t0 for t0, t1 in intervals_ms], dtype=np.float64)
    total = lengths.sum()
    return float((lengths ** 2).sum() / 4.0 / total) if total > 0 else math.nan


@dataclass
class WindowCache:
    """Good windows of the noise-free swing per gain level (exact intervals, computed once)."""

    config: ThrowingConfig

    def __post_init__(self) -> None:
        self._windows: dict[int, tuple[tuple[float, float], ...]] = {}

    def intervals_ms(self, level: int):
        if level not in self._windows:
            alpha = float(self.config.curriculum.alpha(torch.tensor(level)))
            self._windows[level] = good_window(alpha, self.config.target, self.config.arm).intervals_ms
        return self._windows[level]


# ---------------------------------------------------------------------------- one level
def run_level(kind: str, level: float, learners: int, trials: int, seed: int) -> dict:
    """Run B learners for N trials with one noise setting; per-trial records (N, B) as arrays."""
    config = ThrowingConfig(noise=noise_params(kind, level))
    task = ThrowingTask(config, n_learners=learners, seed=seed)
    names = ("release_time_s", "release_theta_rad", "release_theta_dot_rad_s", "gain_level", "hit",
             "too_high", "window_hit")
    records = {n: [] for n in names}
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for _ in range(trials):
        result = task.trial()
        for n in names:
            records[n].append(getattr(result, n).cpu().numpy())
    out = {n: np.stack(v) for n, v in records.items()}                            # (N, B)
    out["final_gain_level"] = task.gain_level.cpu().numpy()
    out["cpu_s"], out["wall_s"] = time.process_time() - cpu0, time.perf_counter() - wall0
    return out


def learner_metrics(records: dict, windows: WindowCache, last: int) -> list[dict]:
    """Per-learner numbers over the last ``last`` trials (see the module docstring)."""
    curriculum = windows.config.curriculum
    tail = slice(-last, None)
    out = []
    for b in range(records["hit"].shape[1]):
        t_ms = 1e3 * records["release_time_s"][tail, b]
        levels = records["gain_level"][tail, b]
        distance = np.empty_like(t_ms)
        uniform = np.empty_like(t_ms)
        for lv in np.unique(levels):
            at = levels == lv
            intervals = windows.intervals_ms(int(lv))
            distance[at] = edge_distance_ms(t_ms[at], intervals)
            uniform[at] = uniform_edge_distance_ms(intervals)
        inside = distance > 0
        final_level = int(records["final_gain_level"][b])
        final_intervals = windows.intervals_ms(final_level)
        mean_inside = float(distance[inside].mean()) if inside.any() else math.nan
        mean_uniform_inside = float(uniform[inside].mean()) if inside.any() else math.nan
        out.append({
            "hit_rate": float(records["hit"][tail, b].mean()),
            "too_high_rate": float(records["too_high"][tail, b].mean()),
            "release_time_sd_ms": float(t_ms.std(ddof=1)),
            "release_theta_sd_deg": float(np.degrees(records["release_theta_rad"][tail, b]).std(ddof=1)),
            "release_theta_dot_sd_deg_s": float(np.degrees(records["release_theta_dot_rad_s"][tail, b]).std(ddof=1)),
            "edge_distance_ms": float(np.mean(np.maximum(distance, -1e3))),
            "edge_distance_inside_ms": mean_inside,
            "uniform_edge_distance_ms": mean_uniform_inside,
            "edge_distance_ratio": mean_inside / mean_uniform_inside if inside.any() else math.nan,
            "inside_window": float(inside.mean()),
            "final_alpha_per_s": float(curriculum.alpha(torch.tensor(final_level))),
            "final_window_ms": float(sum(t1 - t0 for t0, t1 in final_intervals)),
        })
    return out


def summarise(values) -> dict:
    """Median and inter-quartile range across learners (NaNs left out; ``n`` counts the rest)."""
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=np.float64)
    if v.size == 0:
        return {"median": math.nan, "q25": math.nan, "q75": math.nan, "n": 0}
    q25, med, q75 = np.percentile(v, [25, 50, 75])
    return {"median": float(med), "q25": float(q25), "q75": float(q75), "n": int(v.size)}


# ---------------------------------------------------------------------------- the study
def run_study(levels: dict, learners: int, trials: int, last: int, seed: int, log=print) -> dict:
    """Every (kind, level); the noise-free level runs once and is shared by the kinds."""
    windows = WindowCache(ThrowingConfig())
    results, shared_zero = [], None
    for kind in levels:
        for level in levels[kind]:
            if level == 0 and shared_zero is not None:
                per_learner, cpu_s, wall_s = shared_zero
            else:
                records = run_level(kind, level, learners, trials, seed)
                per_learner = learner_metrics(records, windows, last)
                cpu_s, wall_s = records["cpu_s"], records["wall_s"]
                if level == 0:
                    shared_zero = (per_learner, cpu_s, wall_s)
                log(f"{kind} {level:g} {UNITS[kind]}: {learners} x {trials} trials, {cpu_s:.1f} CPU s, "
                    f"median hit rate {summarise([m['hit_rate'] for m in per_learner])['median']:.2f}")
            summary = {key: summarise([m[key] for m in per_learner]) for key in per_learner[0]}
            results.append({"kind": kind, "level": level, "unit": UNITS[kind], "cpu_s": cpu_s,
                            "wall_s": wall_s, "summary": summary, "learners": per_learner})
    return {"results": results,
            "windows_ms": {str(k): [list(iv) for iv in v] for k, v in windows._windows.items()}}


def plot(study: dict, out_dir: Path) -> list[Path]:
    """``noise_summary.png`` (hit rate, spreads, gain per kind and level) and
    ``noise_edge_distance.png`` (measured vs uniform edge distance); median and IQR bars."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [("hit_rate", "hit rate, last trials"), ("release_time_sd_ms", "sd release time (ms)"),
            ("release_theta_dot_sd_deg_s", "sd release θ̇ (deg/s)"), ("final_alpha_per_s", "final gain α (1/s)")]
    kinds = list(dict.fromkeys(r["kind"] for r in study["results"]))

    def series(kind, key):
        rs = [r for r in study["results"] if r["kind"] == kind]
        x = np.array([r["level"] for r in rs])
        num = lambda v: math.nan if v is None else float(v)                    # None: no value (JSON)
        s = [{k: num(v) for k, v in r["summary"][key].items()} for r in rs]
        med = np.array([v["median"] for v in s])
        err = np.array([[v["median"] - v["q25"] for v in s], [v["q75"] - v["median"] for v in s]])
        return x, med, err

    paths = []
    fig = Figure(figsize=(3.2 * len(kinds), 2.3 * len(rows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(rows), len(kinds), squeeze=False)
    for j, kind in enumerate(kinds):
        for i, (key, label) in enumerate(rows):
            x, med, err = series(kind, key)
            axes[i, j].errorbar(x, med, yerr=err, marker="o", capsize=3)
            axes[i, j].set_ylabel(label)
            if i == len(rows) - 1:
                axes[i, j].set_xlabel(f"{kind} noise ({UNITS[kind]})")
        axes[0, j].set_title(kind)
        axes[0, j].set_ylim(-0.02, 1.02)
    paths.append(out_dir / "noise_summary.png")
    fig.savefig(paths[-1], dpi=110)

    fig = Figure(figsize=(3.2 * len(kinds), 2.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(kinds), squeeze=False)[0]
    for j, kind in enumerate(kinds):
        for key, label in (("edge_distance_inside_ms", "learned releases (inside)"),
                           ("uniform_edge_distance_ms", "uniform over the window")):
            x, med, err = series(kind, key)
            axes[j].errorbar(x, med, yerr=err, marker="o", capsize=3, label=label)
        axes[j].set_xlabel(f"{kind} noise ({UNITS[kind]})")
        axes[j].set_ylabel("distance to window edge (ms)")
        axes[j].set_title(kind)
    axes[0].legend(fontsize=7)
    paths.append(out_dir / "noise_edge_distance.png")
    fig.savefig(paths[-1], dpi=110)
    return paths


BENCH_NOISE = {"sensory": dict(sensory_sd=0.02), "motor": dict(motor_sd_nm=2.0),
               "jitter": dict(release_jitter_s=0.002), "none": {}}
"""the settings :func:`bench` times (the cost does not depend on the level, only on the kind)"""


def bench(sizes=(1, 16), repeats: dict | None = None, log=print) -> list[dict]:
    """CPU and wall ms per learner-trial of ``task.trial()`` for each noise kind and batch size
    (medians over ``repeats[B]`` trials after one warm-up trial; CPU time is this process's)."""
    repeats = repeats or {1: 5, 16: 2}
    rows = []
    for kind, noise in BENCH_NOISE.items():
        for B in sizes:
            task = ThrowingTask(ThrowingConfig(noise=NoiseParams(**noise)), n_learners=B, seed=0)
            task.trial()
            cpu, wall = [], []
            for _ in range(repeats.get(B, 3)):
                c0, w0 = time.process_time(), time.perf_counter()
                task.trial()
                cpu.append(time.process_time() - c0)
                wall.append(time.perf_counter() - w0)
            row = {"kind": kind, "learners": B, "cpu_ms_per_learner_trial": 1e3 * float(np.median(cpu)) / B,
                   "wall_ms_per_learner_trial": 1e3 * float(np.median(wall)) / B, "trials": len(cpu)}
            rows.append(row)
            log(f"{kind:8s} B={B:3d}: {row['cpu_ms_per_learner_trial']:8.1f} CPU ms, "
                f"{row['wall_ms_per_learner_trial']:8.1f} wall ms per learner-trial (median of {len(cpu)})")
    return rows


def combine(parts: list[Path]) -> dict:
    """One study from several runs' ``noise_study.json`` (e.g. one process per noise kind run side
    by side): same learners, trials, ``last`` and seed required; their results are concatenated,
    CPU times added. Each part ran the noise-free level itself; ``zero_levels_identical`` says
    whether those runs gave the same numbers (they must: same config, same seeds)."""
    studies = [json.loads((Path(p) / "noise_study.json").read_text()) for p in parts]
    keys = ("learners", "trials", "last", "seed")
    for key in keys:
        values = {st[key] for st in studies}
        if len(values) != 1:
            raise ConfigError(f"--combine: the runs differ in {key} ({sorted(values)})")
    results, windows = [], {}
    for st in studies:
        results += st["results"]
        windows.update(st["windows_ms"])
    results.sort(key=lambda r: (KINDS.index(r["kind"]), r["level"]))
    zeros = [r["learners"] for r in results if r["level"] == 0]
    combined = {key: studies[0][key] for key in keys}
    combined.update({
        "results": results, "windows_ms": windows,
        "levels": {k: sorted({r["level"] for r in results if r["kind"] == k}) for k in KINDS
                   if any(r["kind"] == k for r in results)},
        "zero_levels_identical": all(z == zeros[0] for z in zeros),
        "parts": [{"command": " ".join(st["command"].split()[:3] + _portable(st["command"].split()[3:])),
                   "cpu_s": st["cpu_s"], "wall_s": st["wall_s"],
                   "torch_threads": st["torch_threads"], "load_average_at_end": st["load_average_at_end"]}
                  for st in studies],
        "cpu_s": float(sum(st["cpu_s"] for st in studies)), "wall_s": float(max(st["wall_s"] for st in studies)),
        "torch": studies[0]["torch"], "python": studies[0]["python"],
    })
    return combined


TABLE_COLUMNS = (("hit_rate", "hit rate", "{:.2f}"), ("release_time_sd_ms", "sd t_rel (ms)", "{:.2f}"),
                 ("release_theta_sd_deg", "sd θ (deg)", "{:.2f}"),
                 ("release_theta_dot_sd_deg_s", "sd θ̇ (deg/s)", "{:.1f}"),
                 ("inside_window", "inside good window", "{:.2f}"),
                 ("edge_distance_inside_ms", "edge dist. inside (ms)", "{:.2f}"),
                 ("uniform_edge_distance_ms", "uniform (ms)", "{:.2f}"),
                 ("edge_distance_ratio", "ratio", "{:.2f}"), ("final_alpha_per_s", "final α (1/s)", "{:.1f}"),
                 ("final_window_ms", "window W (ms)", "{:.1f}"))


def markdown_table(study: dict) -> str:
    """The study's summary as a Markdown table: median [IQR] across learners per (kind, level)."""
    head = "| noise | level | " + " | ".join(label for _, label, _ in TABLE_COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (2 + len(TABLE_COLUMNS))]
    for r in study["results"]:
        cells = []
        for key, _, fmt in TABLE_COLUMNS:
            v = r["summary"][key]
            if v["median"] is None or (isinstance(v["median"], float) and math.isnan(v["median"])):
                cells.append("–")
            else:
                cells.append(f"{fmt.format(v['median'])} [{fmt.format(v['q25'])}, {fmt.format(v['q75'])}]")
        lines.append(f"| {r['kind']} | {r['level']:g} {r['unit']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _write(study: dict, out_dir: Path) -> None:
    """noise_study.json, noise_table.md and the figures into ``out_dir``."""
    study = _strict(study)
    plot(study, out_dir)
    (out_dir / "noise_table.md").write_text(markdown_table(study))
    (out_dir / "noise_study.json").write_text(json.dumps(study, indent=1, allow_nan=False))


def _portable(argv: list[str]) -> list[str]:
    """The command line with the output folder reduced to its name (no machine paths in results)."""
    out = list(argv)
    for k, a in enumerate(out[:-1]):
        if a == "--out":
            out[k + 1] = Path(out[k + 1]).name
    return out


def profile(kind: str, learners: int = 1, trials: int = 5, top: int = 12) -> None:
    """Print cProfile's top functions (by own time) over ``trials`` trials of one noise kind
    (after one warm-up trial that compiles and caches)."""
    import cProfile
    import pstats

    task = ThrowingTask(ThrowingConfig(noise=NoiseParams(**BENCH_NOISE[kind])), n_learners=learners, seed=0)
    task.trial()
    prof = cProfile.Profile()
    c0 = time.process_time()
    prof.enable()
    for _ in range(trials):
        task.trial()
    prof.disable()
    print(f"{kind} noise, B={learners}: {1e3 * (time.process_time() - c0) / (trials * learners):.1f} CPU ms "
          f"per learner-trial under the profiler")
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


def _strict(value):
    """JSON-safe copy: NaN and infinities become None (strict JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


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
    parser = argparse.ArgumentParser(prog="python -m cerebtorch.studies.noise", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="runs/noise", help="output folder (created)")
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
    parser.add_argument("--profile", choices=tuple(BENCH_NOISE), default=None,
                        help="only print a cProfile of 5 trials (B = 1) with this noise kind")
    args = parser.parse_args(argv)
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
        print(f"error: {e}", file=sys.stderr)
        return 2
    out_dir = Path(args.out)
    if args.combine:
        try:
            study = combine([Path(p) for p in args.combine])
        except (ConfigError, OSError, KeyError, json.JSONDecodeError) as e:
            print(f"error: --combine: {e}", file=sys.stderr)
            return 2
        out_dir.mkdir(parents=True, exist_ok=True)
        _write(study, out_dir)
        print(f"wrote {out_dir / 'noise_study.json'} from {len(args.combine)} runs")
        return 0
    out_dir.mkdir(parents=True, exist_ok=True)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    study = run_study(levels, learners, trials, last, args.seed)
    study.update({
        "command": "python -m cerebtorch.studies.noise " + " ".join(_portable(sys.argv[1:] if argv is None else argv)),
        "learners": learners, "trials": trials, "last": last, "seed": args.seed,
        "levels": {k: list(v) for k, v in levels.items()},
        "cpu_s": time.process_time() - cpu0, "wall_s": time.perf_counter() - wall0,
        "torch_threads": torch.get_num_threads(), "torch": torch.__version__, "python": platform.python_version(),
        "load_average_at_end": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    })
    _write(study, out_dir)
    print(f"wrote {out_dir / 'noise_study.json'} ({study['cpu_s']:.0f} CPU s, {study['wall_s']:.0f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
