r"""Contract of every neuron model found (the package's and the test-only one in
``tests/network/neuron_models/``), and proof that a model that lives outside the package plugs
into the encoder and the Purkinje layer unchanged.

Models are discovered, not listed: every module of :mod:`cerebtorch.network` and of the fixture
directory is imported, then every :class:`~cerebtorch.network.neuron_model.NeuronParams`
dataclass with a model is collected.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import math
import pkgutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import cerebtorch.network
from cerebtorch.network.backend import Backend, choose_backend
from cerebtorch.network.purkinje import PurkinjeParams, purkinje_spikes
from cerebtorch.network.encoding import EncodingParams
from cerebtorch.network.mossy_fibres import MossyFibreEncoder
from cerebtorch.network.neuron_model import neuron_params_classes
from cerebtorch.network.pf_traces import exponential_filter
from cerebtorch.testing import NEURON_MODEL_CHECKS, NotApplicable
from cerebtorch.validation import ConfigError

DT = 1e-3
FIXTURES = Path(__file__).parent / "neuron_models"


def _import_fixture_models() -> None:
    for path in sorted(FIXTURES.glob("*.py")):
        if path.stem not in sys.modules:
            spec = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[path.stem] = module          # importable by name, as a class_path needs
            spec.loader.exec_module(module)


def _all_models() -> list[type]:
    for info in pkgutil.walk_packages(cerebtorch.network.__path__, "cerebtorch.network."):
        importlib.import_module(info.name)
    _import_fixture_models()
    return neuron_params_classes()


MODELS = _all_models()
lif = sys.modules["fixed_threshold_lif"]


def test_discovery_finds_the_package_model_and_the_fixture_model():
    names = {cls.__name__ for cls in MODELS}
    assert {"AdaptiveThresholdParams", "FixedThresholdLIFParams"} <= names


@pytest.mark.parametrize("name,check", NEURON_MODEL_CHECKS, ids=[n for n, _ in NEURON_MODEL_CHECKS])
@pytest.mark.parametrize("cls", MODELS, ids=lambda c: c.__name__)
def test_every_neuron_model_keeps_the_contract(cls, name, check):
    """:mod:`cerebtorch.testing.neuron_models` (the checks a user runs on a model of their own):
    run is step looped and margin decides the spike; every backend gives the reference; batch
    equals one neuron at a time; a continued run equals one run; the closed-form interval where
    the model states one (each model's closed form is derived in its module; the adaptive
    threshold's is also checked exactly in test_neurons.py, the LIF's below)."""
    try:
        check(cls)
    except NotApplicable as e:
        pytest.skip(str(e))


def test_choose_backend_follows_the_switch_and_the_device(caplog):
    """``auto`` is compiled on the CPU and grouped elsewhere; ``reference`` and ``grouped`` hold on
    every device; ``compiled`` on a GPU runs grouped and says so once, in one line."""
    for device in ("cpu", "cuda", torch.device("cuda", 0)):
        assert choose_backend(device, "reference") is Backend.REFERENCE
        assert choose_backend(device, "grouped") is Backend.GROUPED
    assert choose_backend("cpu") is Backend.COMPILED and choose_backend("cpu", "compiled") is Backend.COMPILED
    assert choose_backend("cuda", "auto") is Backend.GROUPED
    assert not caplog.records                               # no fallback so far: every setting was served
    with caplog.at_level(logging.WARNING, logger="cerebtorch"):
        assert choose_backend("cuda:1", "compiled") is Backend.GROUPED
        assert choose_backend("cuda:1", "compiled") is Backend.GROUPED
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 1 and "\n" not in said[0] and said[0].startswith("backend: 'compiled' runs on the CPU only")
    with pytest.raises(ConfigError, match="backend must be one of"):
        choose_backend("cpu", "fast")


# --------------------------------------------------------------------------- the test-only model
def _lif_spike_steps(u: float, p, n_steps: int, first_from_settled: bool) -> list[int] | None:
    """Steps at which the LIF fires under constant ``u``, from its closed form: the interval is
    ``K = ceil(T / dt)``, T = tau ln(u / (u - theta)) (None where T/dt is within 1e-6 of a whole
    number, where rounding could go either way). From rest the first spike is at step K - 1;
    from the settled state (v = u >= theta) at step 0."""
    T = p.tau_membrane_s * math.log(u / (u - p.threshold))
    if abs(T / DT - round(T / DT)) < 1e-6:
        return None
    K = math.ceil(T / DT)
    first = 0 if first_from_settled else K - 1
    return list(range(first, n_steps, K))


def test_fixture_lif_plugs_into_the_encoder_with_its_closed_form_interval():
    """Granule and stellate cells as fixed-threshold LIFs: under a constant mossy state each cell
    has a constant drive u_i, and fires at the steps the LIF's closed form gives (the compiled
    backend's spike lists), its traces on the reference backend are those spikes filtered."""
    neuron = lif.FixedThresholdLIFParams(tau_membrane_s=0.008, threshold=1.0)
    params = EncodingParams(granule_neuron=neuron, stellate_neuron=neuron)
    enc = MossyFibreEncoder(params, DT)
    T = 200
    mossy = torch.tensor([1.3, 20.0, 100.0, 10.0], dtype=torch.float64)[None, None].expand(1, T, 4).contiguous()
    u = enc.drive(mossy)[0, 0]                                                     # (n_pf,) constant
    expected = torch.zeros(T, params.n_parallel_fibres, dtype=torch.float64)
    checked = []
    for i in range(params.n_parallel_fibres):
        if u[i] > neuron.threshold * (1 + 1e-9):
            steps = _lif_spike_steps(float(u[i]), neuron, T, first_from_settled=False)
            if steps is None:
                continue
            expected[steps, i] = 1.0
            checked.append(i)
    assert len(checked) > 50
    compiled = enc.population_traces(mossy, Backend.COMPILED)
    n_gc = params.n_granule
    for events, offset in ((compiled.events[0][0], 0), (compiled.events[1][0], n_gc)):
        got = torch.zeros(T, params.n_parallel_fibres, dtype=torch.float64)
        for t in range(T):
            got[t, offset + events.index[events.ptr[t]:events.ptr[t + 1]]] = 1.0
        cols = [i for i in checked if (offset == 0) == (i < n_gc)]
        assert torch.equal(got[:, cols], expected[:, cols])
    ref = enc.population_traces(mossy, Backend.REFERENCE)
    want = exponential_filter(expected[None], params.trace_tau_s, DT)[0]
    torch.testing.assert_close(ref.granule[0][:, [i for i in checked if i < n_gc]],
                               want[:, [i for i in checked if i < n_gc]], rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(compiled.granule, ref.granule, rtol=1e-9, atol=1e-12)


def test_fixture_lif_runs_noisy_swings_without_a_product_kernel():
    """A model without ``compiled_product_swing_spikes`` (the fixture LIF) still runs one-off
    swings: the encoder materialises the product drive and runs the model, and in float64 its
    spikes are those of the encoder's own drive."""
    neuron = lif.FixedThresholdLIFParams(tau_membrane_s=0.008, threshold=1.0)
    enc = MossyFibreEncoder(EncodingParams(granule_neuron=neuron, stellate_neuron=neuron), DT)
    T = 300
    t = torch.arange(T, dtype=torch.float64)[:, None]
    mossy = (torch.tensor([1.3, 20.0, 100.0, 10.0], dtype=torch.float64)
             * (1 + 0.3 * torch.sin(t / 40 + torch.arange(4)))).expand(2, T, 4).contiguous()
    factors = enc.product_factors(mossy, "granule")
    assert neuron.model.compiled_product_swing_spikes(factors, neuron, DT) is None
    one_off = enc.one_off_spikes(mossy)
    exact = enc.population_traces(mossy, Backend.COMPILED).events
    for k in range(2):
        assert sum(int(e.ptr[-1]) for e in one_off[k]) > 50
        for mine, ref in zip(one_off[k], exact[k]):
            assert np.array_equal(mine.ptr, ref.ptr) and np.array_equal(mine.index, ref.index)


def test_fixture_lif_plugs_into_the_purkinje_layer():
    """Release and state PCs as LIFs, constant drive: spikes from step 0 (the trial starts with the
    membrane settled at the first drive) every K steps, on every backend."""
    neuron = lif.FixedThresholdLIFParams(tau_membrane_s=0.006, threshold=1.0)
    p = PurkinjeParams(neuron=neuron, state_neuron=neuron)
    levels = torch.tensor([1.2, 1.5, 2.0, 2.7, 3.3, 4.1], dtype=torch.float64)
    drive = levels[None, None, :].expand(2, 150, -1).contiguous()                # (B, T, n_pc)
    for backend in Backend:
        spikes, margin = purkinje_spikes(drive, p, DT, backend)
        assert torch.equal(spikes, (margin >= 0).to(spikes.dtype))
        for j, u in enumerate(levels.tolist()):
            steps = _lif_spike_steps(u, neuron, 150, first_from_settled=True)
            assert steps is not None
            for b in range(2):
                assert torch.nonzero(spikes[b, :, j]).flatten().tolist() == steps, (backend, u)


def test_a_config_names_the_model_by_class_path():
    """A YAML mapping with class_path + init_args selects the model (through the run-file reader
    and through jsonargparse, which the CLI uses); a plain mapping is the adaptive threshold; a
    class_path that is not a neuron model is refused naming the field."""
    from jsonargparse import ArgumentParser

    from cerebtorch.task.config_io import config_from_dict

    path = "fixed_threshold_lif.FixedThresholdLIFParams"
    data = {"granule_neuron": {"class_path": path, "init_args": {"threshold": 1.5}},
            "stellate_neuron": {"tau_membrane_s": 0.004, "tau_threshold_s": 0.02, "threshold_jump": 0.5}}
    enc = config_from_dict({"encoding": data}).encoding
    assert enc.granule_neuron == lif.FixedThresholdLIFParams(threshold=1.5)
    assert type(enc.stellate_neuron).__name__ == "AdaptiveThresholdParams"
    # jsonargparse (4.x) carries init_args of the default class over to the new class_path where
    # the names agree (tau_membrane_s here), so a config gives every field of the new model
    parser = ArgumentParser()
    parser.add_argument("--encoding", type=EncodingParams, default=EncodingParams())
    cfg = parser.instantiate(parser.parse_object({"encoding": {"granule_neuron": {
        "class_path": path, "init_args": {"threshold": 1.5, "tau_membrane_s": 0.01}}}}))
    assert cfg.encoding.granule_neuron == lif.FixedThresholdLIFParams(threshold=1.5, tau_membrane_s=0.01)
    with pytest.raises(ConfigError, match="encoding.granule_neuron.class_path"):
        EncodingParams(granule_neuron={"class_path": "cerebtorch.network.encoding.FieldGrid"})
    with pytest.raises(ConfigError, match="encoding.granule_neuron: unknown key"):
        EncodingParams(granule_neuron={"class_path": path, "init_args": {"jump": 1.0}})
    with pytest.raises(ConfigError, match="purkinje.neuron"):
        PurkinjeParams(neuron=3.0)
