"""Where a study's conditions run: ``--executor local`` (this machine's processes) or ``--executor ray``.

Both run a condition as :func:`run_in_worker` does: the condition's function on one CPU thread
(torch and the compiled kernels; the condition's cost is measured in that single-thread process)
and give back an envelope, ``{"result", "wall_s", "cpu_s", "host", "code"}``, as each condition
finishes (``map_unordered``), in whatever order they finish.

- :class:`LocalExecutor`: ``--jobs 1`` runs the conditions one after another in this process;
  ``--jobs N`` in N spawned worker processes.
- :class:`RayExecutor`: one Ray task per condition, asking for one CPU (and one GPU where the
  condition asks for one). ``--ray-address none`` starts a private local Ray of ``--jobs`` CPUs
  bound to 127.0.0.1; ``auto`` or ``HOST:PORT`` joins a running cluster (``ray start --head``).
  Ray runs with usage reporting off (``RAY_USAGE_STATS_ENABLED=0`` unless set) and no dashboard.

Ray is an optional extra (``pip install 'cerebtorch[scale]'``); without it ``--executor ray`` is
refused in one line (``RAY_HINT``).
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import re
import socket
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from unittest import mock

from cerebtorch.validation import ConfigError

RAY_HINT = ("--executor ray needs Ray, an optional extra: pip install 'cerebtorch[scale]' "
            "(or pip install ray optuna)")
EXECUTORS = ("local", "ray")
RAY_ADDRESS = re.compile(r"^(auto|none|(ray://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5})$")
LOCAL_OBJECT_STORE_BYTES = 256 * 2**20
"""object store of a private local Ray: conditions' results are small"""
SINGLE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "CEREBTORCH_THREADS": "1"}


def _one_thread() -> None:
    """torch (if loaded) and the compiled kernels on one thread."""
    os.environ.update(SINGLE_THREAD)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def run_in_worker(function: str, args: dict) -> dict:
    """``function(**args)`` on one thread; the envelope of the module docstring."""
    from cerebtorch.studies.result_store import code_version

    os.environ.update(SINGLE_THREAD)
    module, name = function.split(":")
    call = getattr(importlib.import_module(module), name)
    _one_thread()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = call(**args)
    return {"result": result, "wall_s": time.perf_counter() - wall0, "cpu_s": time.process_time() - cpu0,
            "host": socket.gethostname(), "code": code_version()}


def _run_here(function: str, args: dict) -> dict:
    """:func:`run_in_worker` in this process, its thread settings restored afterwards."""
    threads = sys.modules["torch"].get_num_threads() if "torch" in sys.modules else None
    try:
        with mock.patch.dict(os.environ, SINGLE_THREAD):        # the variables as they were afterwards
            return run_in_worker(function, args)
    finally:
        if threads is not None:
            sys.modules["torch"].set_num_threads(threads)


class LocalExecutor:
    """This machine: ``jobs`` worker processes (spawned), or this process for ``jobs == 1``."""

    def __init__(self, jobs: int = 1):
        self.jobs = jobs
        self._pool = None
        self._here = threading.Lock()      # one condition at a time in this process

    def describe(self) -> str:
        return "this process" if self.jobs == 1 else f"{self.jobs} local processes"

    def __enter__(self) -> "LocalExecutor":
        if self.jobs > 1:
            self._pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_one_thread)
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def map_unordered(self, conditions):
        """(condition, envelope) for each condition, as each finishes."""
        if self._pool is None:
            for cond in conditions:
                with self._here:
                    envelope = _run_here(cond.function, cond.args)
                yield cond, envelope
            return
        futures = {self._pool.submit(run_in_worker, c.function, c.args): c for c in conditions}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        finally:
            for future in futures:
                future.cancel()


class RayExecutor:
    """One Ray task per condition (module docstring); ``address`` None: a private local Ray."""

    def __init__(self, address: str | None = None, jobs: int = 1):
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            import ray  # noqa: F401  (refused here, before a study starts, when the extra is missing)
        except ImportError:
            raise ConfigError(RAY_HINT) from None
        self.address = address
        self.jobs = jobs
        self._ray = None

    def describe(self) -> str:
        where = f"a local Ray of {self.jobs} CPU(s)" if self.address is None else f"the Ray cluster at {self.address}"
        return f"{where}, one task per condition"

    def __enter__(self) -> "RayExecutor":
        import ray

        options = dict(configure_logging=True, logging_level="warning", log_to_driver=False)
        if self.address is None:
            ray.init(address="local", num_cpus=self.jobs, include_dashboard=False, _node_ip_address="127.0.0.1",
                     object_store_memory=LOCAL_OBJECT_STORE_BYTES, **options)
        else:
            try:
                ray.init(address=self.address, **options)
            except (ConnectionError, ValueError, RuntimeError) as e:
                raise ConfigError(f"--ray-address {self.address}: cannot join a Ray cluster there "
                                  f"({' '.join(str(e).split())[:200]})") from None
        self._ray = ray
        return self

    def __exit__(self, *exc) -> None:
        if self._ray is not None:
            self._ray.shutdown()
            self._ray = None

    def map_unordered(self, conditions):
        """(condition, envelope) for each condition, as each Ray task finishes."""
        ray = self._ray
        if any(c.gpus for c in conditions) and not ray.cluster_resources().get("GPU", 0):
            raise ConfigError("the conditions ask for a GPU and this Ray cluster has none "
                              "(run them on the CPU, or join a cluster with GPUs: --ray-address)")
        remote = ray.remote(run_in_worker)
        pending = {remote.options(num_cpus=1, num_gpus=c.gpus).remote(c.function, c.args): c for c in conditions}
        try:
            while pending:
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                cond = pending.pop(ref)
                try:
                    envelope = ray.get(ref)
                except ray.exceptions.RayTaskError as e:
                    cause = getattr(e, "cause", None)
                    raise (cause if isinstance(cause, Exception) else e) from None
                yield cond, envelope
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)


def check_executor_options(executor: str, ray_address: str, jobs: int) -> str | None:
    """The Ray address to use (None: a private local Ray), after checking the three options."""
    from cerebtorch.validation import check_choice, check_int

    check_choice("--executor", executor, EXECUTORS)
    check_int("--jobs", jobs, 1, 1024)
    if not isinstance(ray_address, str) or not RAY_ADDRESS.match(ray_address):
        raise ConfigError(f"--ray-address must be auto, none or HOST:PORT (ray://HOST:PORT for a Ray client), "
                          f"got {ray_address!r}")
    if executor != "ray" and ray_address != "none":
        raise ConfigError(f"--ray-address {ray_address} needs --executor ray")
    return None if ray_address == "none" else ray_address


def make_executor(executor: str = "local", ray_address: str = "none", jobs: int = 1):
    """The executor the three command-line options ask for (use it as a context manager)."""
    address = check_executor_options(executor, ray_address, jobs)
    return RayExecutor(address, jobs) if executor == "ray" else LocalExecutor(jobs)
