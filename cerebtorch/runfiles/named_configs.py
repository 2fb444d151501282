"""Configs by name: ``cerebtorch fit --config paper`` from any folder.

The YAML configs ship inside the package (``cerebtorch/configs/``; the repository's top-level
``configs`` is a link to that folder, so ``--config configs/paper.yaml`` works in a checkout
too). A ``--config`` value that is an existing file is used as given; otherwise a name
(``paper``, ``compare/gradient``; ``configs/paper.yaml`` and ``paper.yaml`` are the same name)
is looked up among the packaged configs, and anything else is refused with the names listed.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from cerebtorch.validation import ConfigError

SUFFIX = ".yaml"


def config_dir() -> Path:
    """The folder of the packaged configs (inside the installed package)."""
    return Path(str(files("cerebtorch") / "configs"))


def config_names() -> list[str]:
    """Every packaged config's name, sorted (``paper``, ``compare/gradient``, ...)."""
    root = config_dir()
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob(f"*{SUFFIX}"))


def named_config_path(value: str) -> Path | str:
    """The file a ``--config`` value means: the file itself when it exists, else the packaged config
    of that name; inline YAML (``{...}``, ``key: value``) is returned as it is. Raises
    :class:`ConfigError` naming the value and the known names."""
    path = Path(value).expanduser()
    if any(c in value for c in ":{\n"):                    # YAML given inline
        return value
    if path.exists():               # a file, or something that is not one: the reader says which
        return path
    name = value.removeprefix("./").removeprefix("configs/").removesuffix(SUFFIX)
    packaged = config_dir() / f"{name}{SUFFIX}"
    if name and ".." not in Path(name).parts and packaged.is_file():
        return packaged
    raise ConfigError(f"--config {value}: no such file, and not a packaged config name "
                      f"(one of: {', '.join(config_names())})")


def resolve_config_args(argv: list[str]) -> list[str]:
    """``argv`` with every ``--config X`` / ``--config=X`` value replaced by the file it means (inline
    YAML is left as it is)."""
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--config" and i + 1 < len(argv):
            out += [arg, str(named_config_path(argv[i + 1]))]
            i += 2
            continue
        if arg.startswith("--config="):
            arg = "--config=" + str(named_config_path(arg.split("=", 1)[1]))
        out.append(arg)
        i += 1
    return out
