"""``cerebtorch window``: the exact good release window of a swing, a sweep over the gain, and
the plots of the good region (the paper's Fig. 3B) and of the two-link window.

The physics is :mod:`cerebtorch.physics.window` and the plots are :mod:`cerebtorch.analysis.good_region`;
this module only parses and prints, and loads them (torch, scipy, matplotlib) once the command line
is read, so that ``cerebtorch window --help`` and a refused option answer at once.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys


def __getattr__(name: str):
    """The plots, importable from here as before (loaded on first use)."""
    if name in ("plot_good_region", "plot_two_link_window"):
        from cerebtorch.analysis import good_region

        return getattr(good_region, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str):
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _finite(option: str, value: float, low: float | None = 0.0, allow_equal: bool = False) -> None:
    ok = math.isfinite(value) and (low is None or value > low or (allow_equal and value == low))
    if not ok:
        bound = "" if low is None else f" {'>=' if allow_equal else '>'} {low:g}"
        raise _UsageError(f"{option} must be a finite number{bound}, got {value!r}")


def window_command(argv: list[str] | None = None) -> int:
    """``cerebtorch window``: print the exact good window, a sweep over α, or the Fig. 3B plot."""
    p = _OneLineParser(prog="cerebtorch window", description="Exact good release window of the paper's swing.")
    p.add_argument("--alpha-per-s", type=float, default=30.0, help="torque gain α (1/s, > 0), default 30")
    p.add_argument("--target-height", type=float, default=3.0, help="target centre height (m, > 0), default 3")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--sweep", action="store_true", help="table of window width vs α = α0·factor^k")
    p.add_argument("--alpha0", type=float, default=30.0, help="sweep start α0 (1/s, > 0), default 30")
    p.add_argument("--factor", type=float, default=0.95, help="sweep factor (> 0), default 0.95")
    p.add_argument("--steps", type=int, default=14, help="sweep steps k = 0..steps (0..1000), default 14")
    p.add_argument("--save", metavar="PATH", help="with --sweep: write the table to PATH.csv or PATH.json")
    p.add_argument("--plot", metavar="PATH.png", help="write the state-space good region figure")
    p.add_argument("--two-link", action="store_true",
                   help="the two-link arm's swing (shoulder gain --alpha-per-s, the default elbow of "
                        "cerebtorch.physics.swings.TwoLinkSwing): the window in release time along it")
    try:
        args = p.parse_args(argv)
        _finite("--alpha-per-s", args.alpha_per_s)
        _finite("--target-height", args.target_height)
        _finite("--alpha0", args.alpha0)
        _finite("--factor", args.factor)
        if not 0 <= args.steps <= 1000:
            raise _UsageError(f"--steps must be an integer in [0, 1000], got {args.steps}")
        if args.save and not args.save.endswith((".csv", ".json")):
            raise _UsageError(f"--save must name a .csv or .json file, got {args.save!r}")
        if args.save and not args.sweep:
            raise _UsageError("--save needs --sweep")
        if args.plot and not args.plot.lower().endswith((".png", ".svg", ".pdf")):
            raise _UsageError(f"--plot must name a .png, .svg or .pdf file, got {args.plot!r}")
        for option, path in (("--save", args.save), ("--plot", args.plot)):
            folder = os.path.dirname(path or "") or "."
            if path and not os.path.isdir(folder):
                raise _UsageError(f"{option} {path!r}: the folder {folder!r} does not exist")
    except _UsageError as err:
        print(f"cerebtorch window: error: {err}", file=sys.stderr)
        return 2
    from cerebtorch.physics.arm import ArmParams
    from cerebtorch.physics.swings import PaperSwing, TwoLinkSwing
    from cerebtorch.physics.target import TargetParams
    from cerebtorch.physics.two_link import two_link_arm
    from cerebtorch.physics.window import release_max_height, release_window, window_sweep

    target = TargetParams(height_m=args.target_height)
    swing, arm = (TwoLinkSwing(), two_link_arm()) if args.two_link else (PaperSwing(), ArmParams())
    if args.plot:
        from cerebtorch.analysis.good_region import plot_good_region, plot_two_link_window

        if args.two_link:
            plot_two_link_window(args.plot, swing, args.alpha_per_s, target, arm)
        else:
            plot_good_region(args.plot, target=target)
        print(f"wrote {args.plot}")
        return 0
    if args.sweep:
        rows = []
        windows = window_sweep(args.alpha0, args.factor, args.steps, target, swing=swing, arm=arm)
        for k, w in enumerate(windows):
            h_max = release_max_height(swing, arm, w.alpha_per_s, target)
            rows.append({"k": k, "alpha_per_s": round(w.alpha_per_s, 6), "window_ms": round(w.width_ms, 6),
                         "n_intervals": len(w.intervals_s), "max_height_at_wall_m": round(h_max, 6),
                         "can_go_too_high": h_max > target.top_m})
        if args.save:
            with open(args.save, "w", newline="") as fh:
                if args.save.endswith(".json"):
                    json.dump(rows, fh, indent=1)
                else:
                    writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
                    writer.writeheader()
                    writer.writerows(rows)
        if args.json:
            print(json.dumps(rows))
        else:
            print(f"target centre {target.height_m:g} m, diameter {target.diameter_m:g} m, wall at {target.distance_m:g} m")
            print(f"{'k':>3} {'alpha_per_s':>12} {'window_ms':>10} {'intervals':>9} {'max_h_m':>8} {'too_high?':>9}")
            for r in rows:
                print(f"{r['k']:>3} {r['alpha_per_s']:>12.4f} {r['window_ms']:>10.4f} {r['n_intervals']:>9} "
                      f"{r['max_height_at_wall_m']:>8.4f} {'yes' if r['can_go_too_high'] else 'no':>9}")
            best = max(rows, key=lambda r: r["window_ms"])
            print(f"widest window: {best['window_ms']:.4f} ms at alpha = {best['alpha_per_s']:.4f} 1/s (k = {best['k']})")
        return 0
    w = release_window(swing, arm, args.alpha_per_s, target)
    if args.json:
        print(json.dumps(w.to_json()))
        return 0
    which = "two-link arm, shoulder" if args.two_link else "the paper's arm,"
    print(f"good release window ({which} alpha = {w.alpha_per_s:g} 1/s), target centre {w.target_height_m:g} m "
          f"(diameter {target.diameter_m:g} m, wall at {target.distance_m:g} m)")
    print(f"total width: {w.width_ms:.4f} ms in {len(w.intervals_s)} interval(s)")
    for t0, t1 in w.intervals_ms:
        print(f"  release t in [{t0:.6f}, {t1:.6f}] ms  ({t1 - t0:.4f} ms)")
    return 0
