"""Lightning's checkpoint reads and writes, made safe: :class:`SafeCheckpointIO`.

Installed as the strategy's ``checkpoint_io`` by ``cerebtorch fit`` (so ``Trainer.fit(ckpt_path=)``
and ``Trainer.save_checkpoint`` both go through it):

- **load**: :func:`~cerebtorch.runfiles.safe_load.safe_torch_load` (``weights_only=True``, an
  explicit allow-list; a pickle payload is refused, never run), then the content digest checked;
- **save**: the checkpoint gets ``checkpoint["cerebtorch"] = {"digest", "model"}`` (a SHA-256
  over everything else it holds, and the resolved model config, flattened, for the resume check
  of :mod:`cerebtorch.training.resume`), written to a temporary name unique to this process and
  renamed, after a free-space check.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lightning_fabric.plugins.io.checkpoint_io import CheckpointIO

from cerebtorch.runfiles.rundir import atomic_torch_save, check_free_space
from cerebtorch.runfiles.safe_load import content_digest, safe_torch_load
from cerebtorch.runfiles.trials import RunFileError

META_KEY = "cerebtorch"
"""the checkpoint entry holding ``{"digest": hex, "model": {dotted key: value}}``"""


def add_integrity(checkpoint: dict, model_fingerprint: dict) -> dict:
    """``checkpoint`` with its :data:`META_KEY` entry (digest over the rest, and the model config)."""
    checkpoint[META_KEY] = {"model": dict(model_fingerprint)}
    checkpoint[META_KEY]["digest"] = content_digest(checkpoint)
    return checkpoint


def verify_integrity(checkpoint: dict, path: Path) -> bool:
    """Refuse (RunFileError naming ``path``) a checkpoint whose digest does not match its content.
    False: a checkpoint written before checkpoints carried a digest (nothing to check)."""
    meta = checkpoint.get(META_KEY)
    if meta is None:
        return False
    if not isinstance(meta, dict) or not isinstance(meta.get("digest"), str):
        raise RunFileError(f"{path}: damaged checkpoint (its '{META_KEY}' entry is not a digest record)")
    stored = meta["digest"]
    meta_without = {k: v for k, v in meta.items() if k != "digest"}
    actual = content_digest({**checkpoint, META_KEY: meta_without})
    if actual != stored:
        raise RunFileError(f"{path}: damaged checkpoint: its content does not match the digest it was saved "
                           f"with (sha256 {actual[:12]}..., saved {stored[:12]}...); it was changed or corrupted "
                           "after it was written")
    return True


class SafeCheckpointIO(CheckpointIO):
    """Checkpoints as data: safe loads with a digest check, atomic saves carrying the digest."""

    def __init__(self, model_fingerprint: dict | None = None):
        self.model_fingerprint = dict(model_fingerprint or {})

    def save_checkpoint(self, checkpoint: dict[str, Any], path, storage_options: Any | None = None) -> None:
        path = Path(path)
        add_integrity(checkpoint, self.model_fingerprint)
        check_free_space(path.parent)
        atomic_torch_save(checkpoint, path)

    def load_checkpoint(self, path, map_location: Any | None = None, weights_only: bool | None = None) -> dict:
        # weights_only=False is never honoured: a run file is data whoever asks
        checkpoint = safe_torch_load(path, "checkpoint")
        if not isinstance(checkpoint, dict):
            raise RunFileError(f"{path}: not a Lightning checkpoint (holds a {type(checkpoint).__name__})")
        verify_integrity(checkpoint, Path(path))
        return checkpoint

    def remove_checkpoint(self, path) -> None:
        Path(path).unlink(missing_ok=True)

