r"""The model learning the release of a two-link arm, with and without the release command's lead.

``python -m cerebtorch.studies.two_link --config configs/two_link.yaml --out DIR`` runs the config's
learners for ``--trials`` trials twice: as configured (``learner.purkinje.release_ab_lead_s``, 3 ms in
``configs/two_link.yaml``) and with the lead set to 0 (the paper's setting). It reports the hit rate
per 100 trials, the final gain levels, and where the learned releases sit in the exact good window
of each learner's final swing (:func:`cerebtorch.task.throwing.release_window`), against the rate
of a uniform release over the swing (chance). Writes ``two_link.json`` and ``two_link.png`` (hit rate
vs trial; height at the wall vs release time along the final swing with the good window and the
last releases) to DIR. The two runs are the conditions ``configured`` and ``no_lead`` of the study's
executor, each stored in DIR/conditions/ as it finishes.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from cerebtorch.studies.study_cli import add_run_options, executor_of, run_study, study_parser


def load_config(path):
    """``model.config`` of a ``cerebtorch fit`` YAML file (a :class:`~cerebtorch.task.config.ThrowingConfig`)."""
    from cerebtorch.runfiles.configs import read_config_file

    return read_config_file(path)


def with_lead(config, lead_s: float):
    purkinje = dataclasses.replace(config.learner.purkinje, release_ab_lead_s=lead_s)
    return dataclasses.replace(config, learner=dataclasses.replace(config.learner, purkinje=purkinje))


def run(config, n_learners: int, n_trials: int, seed: int = 0, last: int = 100) -> dict:
    """One condition: hit rate per block of ``last`` trials, final gains, the last releases."""
    import torch

    from cerebtorch.task.throwing import ThrowingTask, release_window

    task = ThrowingTask(config, n_learners=n_learners, seed=seed)
    hits, releases = [], []
    start = time.perf_counter()
    for _ in range(n_trials):
        r = task.trial()
        hits.append(r.hit.cpu())
        releases.append(r.release_time_s.cpu())
    seconds = time.perf_counter() - start
    hits = torch.stack(hits).double().numpy()                                 # (n_trials, B)
    releases = torch.stack(releases).numpy()
    final_alpha = task.alpha_per_s.cpu().tolist()
    windows = {a: release_window(config, a) for a in set(final_alpha)}
    inside = [float(np.mean([any(t0 <= t <= t1 for t0, t1 in windows[a].intervals_s) for t in releases[-last:, b]]))
              for b, a in enumerate(final_alpha)]
    final = hits[-last:].mean(0)
    chance = np.array([windows[a].width_s / 0.5 for a in final_alpha])
    blocks = hits[: n_trials // last * last].reshape(-1, last, n_learners).mean((1, 2))
    return {"lead_s": config.learner.purkinje.release_ab_lead_s, "seconds": seconds,
            "hit_rate_per_block": blocks.tolist(), "block_trials": last,
            "final_hit_rate_median": float(np.median(final)),
            "final_hit_rate_iqr": [float(q) for q in np.percentile(final, [25, 75])],
            "final_hit_rate_min": float(final.min()),
            "chance_median": float(np.median(chance)),
            "final_gain_levels": task.gain_level.cpu().tolist(), "final_alpha_per_s": final_alpha,
            "final_window_ms": {f"{a:.6g}": windows[a].width_ms for a in windows},
            "releases_inside_good_window": float(np.mean(inside)),
            "last_releases_s": releases[-last:].tolist()}


def condition(config: dict, learners: int, trials: int, seed: int, last: int) -> dict:
    """:func:`run` on ``config`` given as a mapping (the executor's unit)."""
    from cerebtorch.task.config_io import config_from_dict

    return run(config_from_dict(config), learners, trials, seed, last)


def plot(summary: dict, config, path) -> None:
    import torch
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from cerebtorch.task.arm_swings import joint_state
    from cerebtorch.task.throwing import ThrowingTask, release_window

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax_rate, ax_window = fig.subplots(1, 2)
    for name, colour in (("configured", "tab:blue"), ("no_lead", "tab:orange")):
        data = summary.get(name)
        if data is None:
            continue
        x = (np.arange(len(data["hit_rate_per_block"])) + 0.5) * data["block_trials"]
        ax_rate.plot(x, data["hit_rate_per_block"], "-o", ms=3, color=colour,
                     label=f"release command lead {data['lead_s'] * 1e3:g} ms")
    ax_rate.set_xlabel("trial")
    ax_rate.set_ylabel(f"hit rate (mean of {summary['n_learners']} learners)")
    ax_rate.set_ylim(0, 1)
    ax_rate.legend(fontsize=8)
    ax_rate.grid(alpha=0.3)
    ax_rate.set_title("two-link arm: learning the release")
    data = summary.get("configured") or summary["no_lead"]
    alpha = float(np.median(data["final_alpha_per_s"]))
    task = ThrowingTask(config, n_learners=1)
    t = torch.linspace(-0.05, 0.02, 3501, dtype=torch.float64)
    flight = task.throw(joint_state(task.kinematics(t[:, None], torch.tensor([[alpha]], dtype=torch.float64))[:, 0]))
    ax_window.plot(t.numpy() * 1e3, flight.height_at_wall_m.numpy(), color="k", lw=1)
    target = config.target
    ax_window.axhspan(target.bottom_m, target.top_m, color="tab:red", alpha=0.25, label="target")
    for n, (t0, t1) in enumerate(release_window(config, alpha).intervals_ms):
        ax_window.axvspan(t0, t1, color="tab:green", alpha=0.35, label="good window" if n == 0 else None)
    releases = np.asarray(data["last_releases_s"]).ravel() * 1e3
    ax_twin = ax_window.twinx()
    ax_twin.hist(releases[(releases >= -50) & (releases <= 20)], bins=70, range=(-50, 20), color="tab:blue",
                 alpha=0.5)
    ax_twin.set_ylabel(f"last {data['block_trials']} releases of every learner")
    ax_window.set_xlabel("release time (ms)")
    ax_window.set_ylabel("height at the wall (m; 0: does not reach)")
    ax_window.set_title(f"final swing (shoulder α = {alpha:.2f} 1/s): "
                        f"window {release_window(config, alpha).width_ms:.1f} ms")
    ax_window.legend(fontsize=8, loc="upper right")
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = study_parser("cerebtorch study two_link", __doc__)
    p.add_argument("--config", default="configs/two_link.yaml", help="a two-link fit config (YAML)")
    p.add_argument("--out", required=True, help="folder for the stored conditions, two_link.json and two_link.png")
    p.add_argument("--learners", type=int, default=16, help="learners (1..1024)")
    p.add_argument("--trials", type=int, default=1000, help="trials (>= 20)")
    p.add_argument("--seed", type=int, default=0, help="learner b uses seed + b")
    p.add_argument("--quick", action="store_true", help="2 learners x 40 trials (a smoke run)")
    add_run_options(p)
    args = p.parse_args(argv)
    if args.quick:
        args.learners, args.trials = 2, 40
    if not 1 <= args.learners <= 1024:
        p.error(f"--learners must be in [1, 1024], got {args.learners}")
    if args.trials < 20:
        p.error(f"--trials must be >= 20, got {args.trials}")
    executor = executor_of(args)
    from cerebtorch.studies.conditions import Condition
    from cerebtorch.task.config_io import config_to_dict

    config = load_config(args.config)
    if config.n_joints != 2:
        p.error(f"--config {args.config}: arm.links has {config.n_joints} link(s); this study needs two")
    last = min(100, args.trials // 2)
    summary = {"config": str(args.config), "n_learners": args.learners, "n_trials": args.trials, "seed": args.seed}
    conditions = [Condition(name, "cerebtorch.studies.two_link:condition",
                            {"config": config_to_dict(cfg), "learners": args.learners, "trials": args.trials,
                             "seed": args.seed, "last": last})
                  for name, cfg in (("configured", config), ("no_lead", with_lead(config, 0.0)))]
    describe = lambda r: (f"lead {r['lead_s'] * 1e3:g} ms, final hit rate median {r['final_hit_rate_median']:.3f} "
                          f"(chance {r['chance_median']:.4f})")
    for record in run_study(conditions, args, describe, executor=executor):
        summary[record["condition"]] = record["result"]
    out = Path(args.out)
    (out / "two_link.json").write_text(json.dumps(summary, indent=1))
    plot(summary, config, out / "two_link.png")
    print(f"wrote {out / 'two_link.json'} and {out / 'two_link.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
