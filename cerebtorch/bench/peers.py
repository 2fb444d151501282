r"""The reference network (:mod:`cerebtorch.bench.reference`) in Brian2 and BindsNET, timed in one run
beside cerebtorch's own event-driven and eager paths.

Each system gets the same work per learner-trial: 4280 Poisson inputs at 20 Hz, 6 adaptive-
threshold cells, dense weights, 500 steps of 1 ms, a trace-based Hebbian update; input
generation is inside every timed region. What differs, by each tool's design:

- Brian2 2.9 ``cpp_standalone`` (compile excluded: ``device._last_run_time``, the generated
  program's own timing of its run). B learners are B block-diagonal copies (own inputs, own
  weights). The input spike adds ``(1 - d_m) g w`` to the membrane (the exact discrete form of
  cerebtorch's ``v <- d_m v + (1 - d_m) u``); the Hebbian sum ``sum_t x_i z_j`` is accumulated
  on post spikes and applied every 500 ms by ``run_regularly`` (one update per trial).
- BindsNET 0.3.4: ``Input`` -> ``AdaptiveLIFNodes`` with a ``Connection`` learning by its
  ``Hebbian`` rule (online, every step); one weight matrix is shared by the batch (BindsNET's
  batching), so B = 256 there is less work than 256 independent learners.

A peer that does not import is reported with its error; nothing here is a dependency.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import math
import statistics
import sys
import tempfile
import time
import types

import torch

from cerebtorch.bench import reference as ref

CEREBTORCH_FAST = "cerebtorch (event-driven, numba)"
CEREBTORCH_EAGER = "cerebtorch eager (dense torch)"
BRIAN2 = "Brian2 cpp_standalone"
BINDSNET = "BindsNET (shared weights)"
OUTPUT_RATE: dict = {}
"""(system, B) -> output spikes per cell-step seen in the timed trials (a check that every system
does the same work: the cells fire at about the same rate)"""
EAGER_MAX_B = 32
"""the eager dense path is timed up to this B (the dense straightforward form, slow by design)"""


def _time(fn, trials: int) -> float:
    """Median seconds of ``fn()`` over ``trials`` calls, after one untimed call."""
    fn()
    out = []
    for _ in range(trials):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def time_cerebtorch(B: int, trials: int, event_driven: bool, params=ref.ReferenceParams()) -> float:
    """ms per learner-trial of cerebtorch's reference network: its event-driven numba kernel
    (:func:`~cerebtorch.bench.reference.run_fast`), or the dense torch loop it is tested against."""
    w = ref.initial_weights(params, B)
    g = torch.Generator().manual_seed(1)

    counts = []

    def trial():
        seeds = ref.trial_seeds(B, g)
        if event_driven:
            counts.append(float(ref.run_fast(params, w, seeds).mean()))
        else:
            events = ref.poisson_events(params, seeds)
            counts.append(float(ref.run_eager(params, w, ref.dense_inputs(params, events)).mean()))

    ms = 1000.0 * _time(trial, trials) / B
    OUTPUT_RATE[CEREBTORCH_FAST if event_driven else CEREBTORCH_EAGER, B] = statistics.mean(counts)
    return ms


# ---------------------------------------------------------------------------- Brian2
def time_brian2(B: int, trials: int, params=ref.ReferenceParams()) -> float:
    """ms per learner-trial of Brian2 cpp_standalone (compile and set-up excluded)."""
    import brian2 as b2

    p, dt = params.neuron, params.dt_s
    d_m, _ = p.decays(dt)
    b2.device.reinit()
    b2.device.activate()
    b2.set_device("cpp_standalone", build_on_run=False, directory=tempfile.mkdtemp(prefix="brian2_"))
    b2.defaultclock.dt = dt * b2.second
    n_in, n = params.n_inputs, params.n_cells
    cells = b2.NeuronGroup(
        n * B, """dv/dt = -v / tau_m : 1
                  dth/dt = (rest - th) / tau_th : 1
                  count : 1
                  total : 1""",
        threshold="v >= th", reset="th += jump\ncount += 1\ntotal += 1", method="exact",
        namespace={"tau_m": p.tau_membrane_s * b2.second, "tau_th": p.tau_threshold_s * b2.second,
                   "rest": p.threshold_rest, "jump": p.threshold_jump})
    cells.th = p.threshold_rest
    inputs = b2.PoissonGroup(n_in * B, params.rate_hz * b2.Hz)
    syn = b2.Synapses(inputs, cells, """w : 1
                                        hebb : 1
                                        dx/dt = -x / tau_x : 1 (event-driven)""",
                      on_pre="v_post += kick * w\nx += 1 - d_x", on_post="hebb += x",
                      namespace={"kick": (1.0 - d_m) * params.drive_gain,
                                 "tau_x": params.trace_tau_s * b2.second,
                                 "d_x": math.exp(-dt / params.trace_tau_s)})
    syn.connect(j=f"k for k in range({n} * (i // {n_in}), {n} * (i // {n_in}) + {n})")
    syn.w = "rand()"
    trial_s = params.n_steps * dt * b2.second
    syn.run_regularly(f"w = clip(w + {params.learning_rate} * (hebb - count_post * w), 0, 1)\nhebb = 0",
                      dt=trial_s, when="end", order=0)
    cells.run_regularly("count = 0", dt=trial_s, when="end", order=1)
    b2.run(trials * trial_s)
    b2.device.build(run=True)
    OUTPUT_RATE[BRIAN2, B] = float(cells.total[:].sum()) / (trials * B * n * params.n_steps)
    return 1000.0 * b2.device._last_run_time / (trials * B)


# ---------------------------------------------------------------------------- BindsNET
class _Meta(type):
    def __getattr__(cls, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return _Meta(name, (_Any,), {})


class _Any(metaclass=_Meta):
    def __init__(self, *args, **kwargs):
        pass


class _StubModule(types.ModuleType):
    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return _Meta(name, (_Any,), {})


class _StandIns:
    """Import hook: stand-in modules for BindsNET's imports that are missing here (torchvision,
    whose wheel does not import beside torch 2.13 CPU, and the gym/tensorboardX extras); the
    benchmark uses none of them."""

    def __init__(self, names):
        self.names = tuple(names)

    def find_spec(self, fullname, path=None, target=None):
        if fullname.split(".")[0] not in self.names:
            return None
        import importlib.machinery

        return importlib.machinery.ModuleSpec(fullname, self, is_package=True)

    def create_module(self, spec):
        module = _StubModule(spec.name)
        module.__path__ = []
        return module

    def exec_module(self, module):
        pass


def import_bindsnet():
    """``bindsnet``, with stand-ins for what it imports but the benchmark never uses."""
    missing = []
    for name in ("torchvision", "gymnasium", "ale_py", "cv2", "tensorboardX"):
        try:
            importlib.import_module(name)
        except Exception:           # noqa: BLE001 - torchvision fails with a RuntimeError, not ImportError
            sys.modules.pop(name, None)
            missing.append(name)
    if missing:
        sys.meta_path.insert(0, _StandIns(missing))
    return importlib.import_module("bindsnet")


def time_bindsnet(B: int, trials: int, params=ref.ReferenceParams()) -> float:
    """ms per learner-trial of BindsNET (batch of B sharing one weight matrix)."""
    import_bindsnet()
    from bindsnet.learning import Hebbian
    from bindsnet.network import Network
    from bindsnet.network.nodes import AdaptiveLIFNodes, Input
    from bindsnet.network.topology import Connection

    p = params.neuron
    ms = 1000.0 * params.dt_s
    net = Network(dt=ms, batch_size=B)
    inp = Input(n=params.n_inputs, traces=True, tc_trace=1000.0 * params.trace_tau_s)
    out = AdaptiveLIFNodes(n=params.n_cells, traces=True, rest=0.0, reset=0.0, thresh=p.threshold_rest,
                           refrac=0, tc_decay=1000.0 * p.tau_membrane_s, theta_plus=p.threshold_jump,
                           tc_theta_decay=1000.0 * p.tau_threshold_s)
    g = params.drive_gain * (1.0 - p.decays(params.dt_s)[0])
    conn = Connection(inp, out, w=g * torch.rand(params.n_inputs, params.n_cells), update_rule=Hebbian,
                      nu=(1e-4, 1e-4), wmin=0.0, wmax=g)
    net.add_layer(inp, name="X")
    net.add_layer(out, name="Y")
    net.add_connection(conn, source="X", target="Y")

    def trial():
        spikes = torch.rand(params.n_steps, B, params.n_inputs) < params.p_spike
        net.run(inputs={"X": spikes}, time=params.n_steps)
        net.reset_state_variables()

    return 1000.0 * _time(trial, trials) / B


# ---------------------------------------------------------------------------- the run
def run_peers(batch_sizes, trials: int, log=None, eager_max_b: int = EAGER_MAX_B) -> dict:
    """Every system at every B, in this process: ms per learner-trial (or the error), and ratios."""
    say = log or (lambda s: None)
    systems = {CEREBTORCH_FAST: lambda B: time_cerebtorch(B, trials, event_driven=True),
               CEREBTORCH_EAGER: lambda B: (time_cerebtorch(B, max(1, min(trials, 2)), event_driven=False)
                                            if B <= eager_max_b else None),
               BRIAN2: lambda B: time_brian2(B, trials),
               BINDSNET: lambda B: time_bindsnet(B, trials)}
    ms = {name: {} for name in systems}
    errors = {}
    versions = {}
    for module, name in (("brian2", BRIAN2), ("bindsnet", BINDSNET)):
        try:
            mod = import_bindsnet() if module == "bindsnet" else importlib.import_module(module)
            versions[name] = getattr(mod, "__version__", None) or importlib.metadata.version(module)
        except Exception as e:      # noqa: BLE001 - any import failure means: not installed here
            errors[name] = (f"not installed or not importable: {type(e).__name__}: {e}".splitlines()[0]
                            + " (set up: bash scripts/peers_env.sh; run: .venv/peers/bin/cerebtorch bench --peers)")
    for B in batch_sizes:
        for name, fn in systems.items():
            if name in errors:
                continue
            say(f"  peers: {name}, B={B} ...")
            try:
                ms[name][B] = fn(B)
            except Exception as e:  # noqa: BLE001 - a peer failing must not stop the benchmark
                ms[name][B] = None
                errors.setdefault(name, f"B={B}: {type(e).__name__}: {e}".splitlines()[0])
    ratios = {name: {B: (ms[name][B] / ms[CEREBTORCH_FAST][B]
                         if ms[name].get(B) and ms[CEREBTORCH_FAST].get(B) else None)
                     for B in batch_sizes}
              for name in systems if name != CEREBTORCH_FAST}
    return {"batch_sizes": list(batch_sizes), "trials": trials, "ms_per_learner_trial": ms,
            "ratio_to_cerebtorch": ratios, "errors": errors, "versions": versions,
            "output_spikes_per_cell_step": {f"{name} B={B}": r for (name, B), r in OUTPUT_RATE.items()},
            "threads": torch.get_num_threads()}


def format_peers(peers: dict) -> str:
    Bs = peers["batch_sizes"]
    head = " | ".join(f"B = {B}" for B in Bs)
    lines = ["reference network (4280 Poisson 20 Hz -> 6 adaptive-threshold cells, 500 x 1 ms, Hebbian), "
             "ms per learner-trial, " + (f"median of {peers['repeats']} runs:" if peers.get("repeats", 1) > 1
                                         else "one run:"), "", f"| system | {head} |", "| --- |" + " ---: |" * len(Bs)]
    for name, row in peers["ms_per_learner_trial"].items():
        label = name + (f" {peers['versions'][name]}" if name in peers.get("versions", {}) else "")
        if name in peers["errors"] and not any(v for v in row.values()):
            lines.append(f"| {label} | " + " | ".join("n/a" for _ in Bs) + " |")
            continue
        lines.append(f"| {label} | " + " | ".join("-" if row.get(B) is None else f"{row[B]:.3f}" for B in Bs) + " |")
    lines += ["", "ratio (system's time / cerebtorch event-driven time" +
              (f", median over {peers['repeats']} runs of each run's ratio" if peers.get("repeats", 1) > 1 else "")
              + "):", "",
              f"| system | {head} |", "| --- |" + " ---: |" * len(Bs)]
    for name, row in peers["ratio_to_cerebtorch"].items():
        lines.append(f"| {name} | " + " | ".join("-" if row.get(B) is None else f"{row[B]:.1f}x" for B in Bs) + " |")
    for name, err in peers["errors"].items():
        lines.append(f"\n{name}: {err}")
    return "\n".join(lines)
