"""A ``trainer.callbacks`` list replaces the default one: say so when it drops what makes a run
resumable and analysable.

:data:`ESSENTIAL` are the callbacks whose files other commands need: ``RunCheckpoint``
(``checkpoints/last.ckpt``, for ``--ckpt_path``), ``Snapshots`` (``snapshots.pt``, for
``cerebtorch figures``) and ``RunInfo`` (``run_info.json``, which code made the run). A list
without them is allowed (a quick experiment may want none), and :func:`dropped_note` gives the
one line ``cerebtorch fit`` prints at the start, naming them and how to keep them.
"""

from __future__ import annotations

ESSENTIAL = {"RunCheckpoint": "checkpoints/last.ckpt (resume)", "Snapshots": "snapshots.pt (cerebtorch figures)",
             "RunInfo": "run_info.json (which code made the run)"}
"""callback class name -> the file it writes and what needs it"""


def _class_name(entry) -> str:
    path = entry.get("class_path") if isinstance(entry, dict) else getattr(entry, "class_path", None)
    if path is None:
        return type(entry).__name__
    return str(path).rsplit(".", 1)[-1]


def dropped_note(callbacks) -> str | None:
    """The note for a ``trainer.callbacks`` value (a list of class_path entries or instances)
    that lacks any of :data:`ESSENTIAL`; None when it holds them all."""
    listed = {_class_name(c) for c in (callbacks or [])}
    missing = [name for name in ESSENTIAL if name not in listed]
    if not missing:
        return None
    files = ", ".join(ESSENTIAL[name] for name in missing)
    return (f"note: trainer.callbacks (a list replaces the default one) has no {', '.join(missing)}, so this run "
            f"writes no {files}; list them too (cerebtorch.training.callbacks.{missing[0]}, ...), or add your "
            "callback to the default list with --trainer.callbacks+=CLASS_PATH instead of giving a list")
