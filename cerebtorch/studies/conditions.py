"""A study's unit of work, the condition, and how a study runs its conditions.

A :class:`Condition` names a function (``module:function``) and the JSON-able keyword arguments
that are its whole input: the resolved config, learners, trials, seed. Its fingerprint
(:func:`~cerebtorch.studies.result_store.fingerprint`) is a digest of exactly those plus the code
version, so :func:`run_conditions` can take a stored result instead of computing it again, and
sends the others to the executor (:mod:`cerebtorch.studies.executors`), storing each result the
moment it comes back and printing one progress line per condition.

``--conditions`` (:func:`select`) picks part of a study by names or shell-style patterns.
"""

from __future__ import annotations

import fnmatch
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

from cerebtorch.validation import ConfigError


@dataclass(frozen=True)
class Condition:
    """One condition: ``function(**args)`` in a worker; its result is a JSON mapping."""

    name: str
    """what ``--conditions`` matches and the report calls it"""
    function: str
    """``package.module:function``, imported where the condition runs"""
    args: dict = field(hash=False)
    """the condition's whole input, JSON-able (the resolved config, learners, trials, seed, ...)"""
    label: str = ""
    """the progress line's name (default: ``name``); ``--conditions`` matches it too"""
    gpus: int = 0
    """GPUs the condition asks of the executor (0 or 1)"""

    @property
    def shown(self) -> str:
        return self.label or self.name


_SPLIT = re.compile(r",(?!\s)")   # a name's own ", " (condition names join their parts with it) is kept


def select(conditions: list[Condition], spec: str | None, option: str = "--conditions") -> list[Condition]:
    """The conditions whose name or label matches one of ``spec``'s comma-separated names or shell
    patterns (``*``, ``?``, ``[...]``), in study order; all of them for None. A part that matches
    nothing is refused, naming the study's conditions."""
    if spec is None:
        return list(conditions)
    parts = [p.strip() for p in _SPLIT.split(spec) if p.strip()]
    if not parts:
        raise ConfigError(f"{option}: give one or more condition names or patterns, got {spec!r}")
    names = list(dict.fromkeys(c.name for c in conditions))
    for part in parts:
        if not any(fnmatch.fnmatchcase(c.name, part) or fnmatch.fnmatchcase(c.shown, part) for c in conditions):
            shown = ", ".join(names[:40]) + (f", ... ({len(names)} in all)" if len(names) > 40 else "")
            raise ConfigError(f"{option}: {part!r} matches no condition of this study; its conditions: {shown}")
    return [c for c in conditions
            if any(fnmatch.fnmatchcase(c.name, p) or fnmatch.fnmatchcase(c.shown, p) for p in parts)]


def run_conditions(conditions: list[Condition], executor, store, describe: Callable[[dict], str] | None = None,
                   log=None, prefix: str = "", keep: Callable[[dict], bool] | None = None) -> list[dict]:
    """Every condition's result, in the order given: stored ones read from ``store``
    (:class:`~cerebtorch.studies.result_store.ResultStore`), the others run on ``executor`` and
    stored as each finishes, with a progress line ``[k/n] label: describe(result) · wall s · host``.

    Conditions with the same fingerprint run once; a stored record that ``keep`` refuses (e.g. one
    whose run directory was deleted) is run again. Each result comes back as the executor's
    envelope: ``{"result": ..., "wall_s", "cpu_s", "host", "code"}``; a worker whose code version
    differs from this process's is refused (a cluster node with another cerebtorch)."""
    from cerebtorch.studies.result_store import code_version, fingerprint

    log = log or sys.stderr
    code = code_version()
    prints = [fingerprint(c, code) for c in conditions]
    found: dict[str, dict] = {}
    todo: dict[str, Condition] = {}
    for cond, fp in zip(conditions, prints):
        if fp in found or fp in todo:
            continue
        stored = store.load(fp)
        if stored is not None and (keep is None or keep(stored)):
            found[fp] = stored
        else:
            todo[fp] = cond
    print(f"{prefix}{len(set(prints))} condition(s): {len(found)} stored in {store.folder}, {len(todo)} to run "
          f"on {executor.describe()}", file=log, flush=True)
    by_condition = {id(c): fp for fp, c in todo.items()}
    for k, (cond, envelope) in enumerate(executor.map_unordered(list(todo.values())), 1):
        fp = by_condition[id(cond)]
        if envelope.get("code") != code:
            raise ConfigError(f"condition {cond.shown!r} ran on {envelope.get('host')} with other cerebtorch code "
                              f"(code version {envelope.get('code')}, here {code}): install the same cerebtorch "
                              "on every node")
        found[fp] = store.save(fp, cond, envelope)
        text = describe(found[fp]["result"]) if describe else "done"
        print(f"{prefix}[{k}/{len(todo)}] {cond.shown}: {text} · {envelope['wall_s']:.0f} s on {envelope['host']}",
              file=log, flush=True)
    return [found[fp] for fp in prints]
