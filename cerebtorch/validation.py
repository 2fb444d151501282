"""Checks for configuration values: each error names the field, the value and the allowed range.

Every parameter dataclass calls these from ``__post_init__``, so a bad value is rejected where it
enters, before any tensor is built or any file is written. :func:`check_memory` refuses, before
anything is allocated, a number of learners that cannot fit in the memory available.
"""

from __future__ import annotations

import math
import os
from numbers import Integral, Real


class ConfigError(ValueError):
    """A configuration value outside its allowed range (the message names field and range)."""


def _is_real(value) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def check_finite(name: str, value) -> None:
    if not _is_real(value) or not math.isfinite(float(value)):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")


def check_range(name: str, value, lower: float, upper: float, *, lower_open: bool = False,
                upper_open: bool = False, reason: str = "") -> None:
    """``lower <= value <= upper`` (open ends where asked), finite, a real number."""
    lo, hi = ("(" if lower_open else "["), (")" if upper_open else "]")
    allowed = f"{lo}{lower:g}, {upper:g}{hi}" + (f" ({reason})" if reason else "")
    if not _is_real(value) or not math.isfinite(float(value)):
        raise ConfigError(f"{name} must be a finite number in {allowed}, got {value!r}")
    v = float(value)
    bad_lo = v <= lower if lower_open else v < lower
    bad_hi = v >= upper if upper_open else v > upper
    if bad_lo or bad_hi:
        raise ConfigError(f"{name} must be in {allowed}, got {value!r}")


def check_positive(name: str, value, upper: float = math.inf, *, allow_zero: bool = False,
                   upper_reason: str = "") -> None:
    """``0 < value <= upper`` (``0 <= value`` with ``allow_zero``)."""
    if upper == math.inf:
        if not _is_real(value) or not math.isfinite(float(value)):
            raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if float(value) < 0 or (float(value) == 0 and not allow_zero):
            raise ConfigError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
        return
    check_range(name, value, 0.0, upper, lower_open=not allow_zero, reason=upper_reason)


def check_int(name: str, value, lower: int, upper: int) -> None:
    """An integer (not a bool, not a float) with ``lower <= value <= upper``."""
    if not isinstance(value, Integral) or isinstance(value, bool):
        raise ConfigError(f"{name} must be an integer in [{lower}, {upper}], got {value!r}")
    if not lower <= int(value) <= upper:
        raise ConfigError(f"{name} must be an integer in [{lower}, {upper}], got {value!r}")


def check_choice(name: str, value, choices) -> None:
    if value not in tuple(choices):
        raise ConfigError(f"{name} must be one of {list(choices)}, got {value!r}")


def available_memory_bytes() -> int | None:
    """``MemAvailable`` from /proc/meminfo (None where the system does not say)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def minimum_bytes(config, n_learners: int) -> int:
    """Bytes a run needs at the least: the swing cache all learners share (one gain level's
    float32 parallel-fibre traces, steps x fibres) and, per learner, its weights (excitatory and
    inhibitory float32 rows for about six Purkinje cells) twice over (the weights and the trial's
    change) plus a few float32 values per step. On the paper's config this gives 0.4 MiB per
    learner, what a trial measured (peak resident set at 1 and 64 learners, docs/reliability.md)."""
    n_pf = config.encoding.n_granule + config.encoding.n_stellate
    steps = round(0.5 / config.dt_s)
    per_learner = 2 * (2 * 4 * n_pf * 6) + steps * 16 * 4
    return steps * n_pf * 4 + n_learners * per_learner


def check_memory(config, n_learners: int, available: int | None = None, field: str = "model.n_learners") -> None:
    """Refuse (ConfigError naming ``field``) ``n_learners`` learners of ``config`` (a
    ThrowingConfig) that cannot fit in memory (``CEREBTORCH_SKIP_MEMORY_CHECK=1`` skips it)."""
    available = available_memory_bytes() if available is None else available
    if available is None or os.environ.get("CEREBTORCH_SKIP_MEMORY_CHECK") == "1":
        return
    need = minimum_bytes(config, n_learners)
    if need > available:
        per = need / n_learners
        raise ConfigError(f"{field}={n_learners} needs at least {need / 2**30:.1f} GiB "
                          f"({per / 2**20:.1f} MiB per learner), this machine has {available / 2**30:.1f} GiB "
                          f"available: at most about {int(available // per)} learners fit")


def find_cause(error: BaseException, kinds: tuple[type, ...]) -> BaseException | None:
    """The first exception of ``kinds`` in ``error``'s chain (itself, then its ``__cause__`` or
    ``__context__``, as far as they go), or None: a library that wraps a
    :class:`ConfigError` raised inside it (jsonargparse building a plug-in) still lets it be
    reported as its one line."""
    seen: set[int] = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, kinds):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None
