"""The one YAML reader of every config file the project reads: strict and bounded.

:func:`install` makes it jsonargparse's ``yaml`` loader (``jsonargparse.set_loader``, the
supported hook), so ``cerebtorch fit`` (LightningCLI) and :mod:`cerebtorch.task.config_io` read
YAML through it; :func:`load_yaml_file` reads a file with it directly. On top of jsonargparse's own
loader (which keeps YAML 1.2 numbers such as ``1e-3`` and bounds alias expansion) it refuses

- a duplicate key in a mapping (YAML would silently keep the last one);
- a text over :data:`MAX_YAML_BYTES` (a config is a few kilobytes; a huge file is refused
  before it is parsed);
- a list over :data:`MAX_LIST_ITEMS` items (no config list is near it; parsing cost grows
  faster than the list, so long lists are refused instead of parsed for minutes).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from cerebtorch.runfiles.trials import RunFileError
from cerebtorch.runfiles.upgrades import upgrade_fit_yaml

MAX_YAML_BYTES = 1_000_000
"""largest config text read (bytes)"""
MAX_LIST_ITEMS = 256
"""longest list in a config (the longest documented one, targets.heights_m, holds at most 64)"""

_original_loader = None


def _strict_loader_class():
    from jsonargparse._loaders_dumpers import get_yaml_default_loader

    base = get_yaml_default_loader()

    class StrictLoader(base):
        def construct_mapping(self, node, deep=False):
            seen = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    continue
                if key in seen:
                    raise yaml.YAMLError(f"duplicate key {key!r} at line {key_node.start_mark.line + 1} "
                                         f"(first at line {seen[key] + 1})")
                seen[key] = key_node.start_mark.line
            return super().construct_mapping(node, deep=deep)

        def construct_sequence(self, node, deep=False):
            if len(node.value) > MAX_LIST_ITEMS:
                raise yaml.YAMLError(f"a list of {len(node.value)} items at line {node.start_mark.line + 1}; "
                                     f"config lists hold at most {MAX_LIST_ITEMS}")
            return super().construct_sequence(node, deep=deep)

    return StrictLoader


def check_yaml_text(text: str) -> None:
    """Raise ``yaml.YAMLError`` for an oversized text, a duplicate key or an overlong list."""
    if len(text) > MAX_YAML_BYTES:
        raise yaml.YAMLError(f"{len(text)} bytes, more than the {MAX_YAML_BYTES} a config may hold")
    if "\n" in text or ":" in text or "[" in text or "-" in text:
        loader = _strict_loader_class()(text)
        try:
            loader.get_single_data()
        finally:
            loader.dispose()


def strict_yaml_load(stream: str):
    """jsonargparse's YAML loader with :func:`check_yaml_text` first; a fit YAML written by an
    earlier version comes back in today's keys (:func:`cerebtorch.runfiles.upgrades.upgrade_fit_yaml`)."""
    check_yaml_text(stream)
    return upgrade_fit_yaml(_original_loader(stream))


def install() -> None:
    """Make :func:`strict_yaml_load` jsonargparse's YAML loader (idempotent)."""
    global _original_loader
    from jsonargparse import get_loader, set_loader

    current = get_loader("yaml")
    if current is strict_yaml_load:
        return
    _original_loader = current
    set_loader("yaml", strict_yaml_load, exceptions=(yaml.YAMLError,))


def load_yaml_file(path: str | Path, what: str = "config"):
    """A YAML file through the strict reader; RunFileError naming the file when it is missing,
    too large, not UTF-8, not valid YAML, or breaks the limits above."""
    path = Path(path)
    if path.is_dir():
        raise RunFileError(f"{path}: is a directory, not a {what} file")
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise RunFileError(f"{path}: {size} bytes, more than the {MAX_YAML_BYTES} a {what} file may hold")
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise RunFileError(f"{path}: no such {what} file") from None
    except UnicodeDecodeError as e:
        raise RunFileError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except OSError as e:
        raise RunFileError(f"{path}: cannot be read ({e.strerror or e})") from None
    install()
    try:
        return strict_yaml_load(text)
    except yaml.YAMLError as e:
        raise RunFileError(f"{path}: not a valid {what} file ({' '.join(str(e).split())})") from None
