"""The training part of ``cerebtorch fit``: ``Trainer.fit`` on a parsed, placed and locked run,
SIGINT and SIGTERM turned into a save at the next trial boundary, and the exit status
(:func:`cerebtorch.training.cli.fit_command` documents the statuses)."""

from __future__ import annotations

import signal
import sys

from cerebtorch.network.threads import apply_threads
from cerebtorch.runfiles.trials import RunFileError
from cerebtorch.task.throwing import NonFiniteError
from cerebtorch.training.callbacks import RunCheckpoint
from cerebtorch.validation import ConfigError


def run_fit(cli, model, ckpt, write_figures) -> int:
    """``Trainer.fit`` with the stop-at-a-trial-boundary signal handlers; the exit status."""
    def on_signal(signum, frame):
        model.request_stop(signal.Signals(signum).name)
        signal.signal(signum, previous[signum])         # a second one acts at once

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in previous:
        signal.signal(s, on_signal)
    try:
        apply_threads(model.n_learners, device=model.task.device)   # torch 1 thread, kernels by the work
        cli.trainer.fit(model, datamodule=cli.datamodule, ckpt_path=ckpt, weights_only=True)
    except SystemExit:                      # Lightning's SIGTERMException / second Ctrl-C after our stop
        if model.stop_requested is None:
            raise
    except NonFiniteError as e:
        if cli.trainer.is_global_zero:      # under DDP every rank raises it; one message
            print(f"cerebtorch fit: stopped: {e} (on_nonfinite={model.on_nonfinite}); checkpoints/last.ckpt "
                  "holds the last state saved before it", file=sys.stderr)
        return 3
    except (RunFileError, ConfigError) as e:  # a run file found wrong while resuming (not other bugs)
        print(f"cerebtorch fit: {e}", file=sys.stderr)
        return 2
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if model.csv is not None:
            model.csv.close()
    if model.stop_requested is not None:
        reason = model.stop_requested
        saved = next((c.saved_at_stop for c in cli.trainer.callbacks if isinstance(c, RunCheckpoint)), None)
        last = model.run_dir / "checkpoints" / "last.ckpt"
        where = (f"checkpoints/last.ckpt saved at trial {saved}" if saved is not None
                 else "the last periodic checkpoint is intact" if last.is_file() else "no checkpoint yet")
        hint = f"; resume with --ckpt_path {last}" if last.is_file() else ""
        if cli.trainer.is_global_zero:
            print(f"cerebtorch fit: stopped by {reason} after trial {int(model.task.trial_count)}; {where}{hint}",
                  file=sys.stderr)
        return 128 + int(getattr(signal, reason, signal.SIGINT))
    cli.after_fit(write_figures)
    return 0
