"""The neuron-model contract: what the network relies on of every
:class:`~cerebtorch.network.neuron_model.NeuronParams` and its :class:`~cerebtorch.network.neuron_model.NeuronModel`.

Each check takes the params class (built with its defaults, time step 1 ms): ``run`` is its
``step`` looped, and a spike is exactly where the recorded ``margin`` is >= 0; every backend gives
the reference spikes and leaves the caller's state alone; a batch equals one neuron at a time; a
run continued from its end state equals one run; and, where the model states a closed-form
constant-drive interval, the simulated interval is within one step of it.
"""

from __future__ import annotations

import numpy as np
import torch

from cerebtorch.network.backend import Backend
from cerebtorch.network.neuron_model import NeuronModel

DT = 1e-3
"""the time step of the checks (s)"""


def _random_drive(shape, dtype, seed):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(shape, generator=g, dtype=torch.float64) * 4.0).to(dtype)   # threshold units


def _same_state(a, b) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b))


def run_equals_a_loop_of_step_and_margin_decides_the_spike(cls) -> None:
    p, model = cls(), cls.model
    for dtype in (torch.float32, torch.float64):
        drive = _random_drive((3, 150, 6), dtype, seed=1)
        spikes, state, margin = model.run(drive, p, DT)
        assert 0.01 < float(spikes.mean()) < 0.9, \
            f"{dtype}: a drive of 0..4 threshold units fires a fraction {float(spikes.mean()):.3g} of steps"
        s = model.initial_state(p, (3, 6), dtype)
        for t in range(150):
            m = model.margin(drive[:, t], s, p, DT)
            z, s = model.step(drive[:, t], s, p, DT)
            assert torch.equal(z, spikes[:, t]) and torch.equal(m, margin[:, t]), \
                f"{dtype}: step {t} of run differs from step/margin called by hand"
        assert _same_state(s, state), f"{dtype}: run's final state differs from the stepped one"
        assert torch.equal(spikes, (margin >= 0).to(dtype)), f"{dtype}: a spike where margin < 0, or none where >= 0"


def every_backend_gives_the_reference_spikes(cls) -> None:
    p, model = cls(), cls.model
    drive = _random_drive((4, 200, 9), torch.float32, seed=2)
    start = model.settled_state(p, 0.5 * drive[:, 0])
    before = [x.clone() for x in start]
    ref = model.run(drive, p, DT, start, Backend.REFERENCE)
    for backend in (Backend.GROUPED, Backend.COMPILED):
        out = model.run(drive, p, DT, start, backend)
        assert torch.equal(out[0], ref[0]) and torch.equal(out[2], ref[2]), f"{backend}: spikes or margin differ"
        assert _same_state(out[1], ref[1]), f"{backend}: the final state differs"
    assert _same_state(start, before), "a run changed the caller's start state"
    if type(p.model).compiled_run is not NeuronModel.compiled_run:
        spikes, _, margin = model.run(drive, p, DT, start, Backend.COMPILED, record_margin=False)
        assert margin is None and torch.equal(spikes, ref[0]), "compiled run without margin differs"


def batch_equals_one_neuron_at_a_time(cls) -> None:
    p, model = cls(), cls.model
    drive = _random_drive((3, 120, 5), torch.float64, seed=3)
    for backend in (Backend.REFERENCE, Backend.COMPILED):
        spikes, state, _ = model.run(drive, p, DT, backend=backend)
        for b in range(3):
            for n in range(5):
                alone, st, _ = model.run(drive[b:b + 1, :, n:n + 1].contiguous(), p, DT, backend=backend)
                assert torch.equal(alone[0, :, 0], spikes[b, :, n]), f"{backend}: neuron ({b}, {n}) alone differs"
                assert all(torch.equal(x[0, 0], y[b, n]) for x, y in zip(st, state)), \
                    f"{backend}: neuron ({b}, {n})'s state alone differs"


def a_run_continued_from_its_state_equals_one_run(cls) -> None:
    p, model = cls(), cls.model
    drive = _random_drive((2, 60, 4), torch.float32, seed=4)
    expected, end, _ = model.run(drive, p, DT)
    for backend in (Backend.REFERENCE, Backend.COMPILED):
        first, middle, _ = model.run(drive[:, :25], p, DT, backend=backend)
        kept = [t.clone() for t in middle]
        second, last, _ = model.run(drive[:, 25:], p, DT, middle, backend)
        assert torch.equal(torch.cat([first, second], 1), expected), f"{backend}: two runs in a row differ from one"
        assert _same_state(last, end), f"{backend}: the state after two runs differs from one run's"
        assert _same_state(middle, kept), f"{backend}: the second run changed the state it started from"


def constant_drive_interval_matches_the_closed_form(cls) -> None:
    """Mean steady interval within one step of the model's continuous-time interval, where the
    model states one (``constant_drive_interval_s``)."""
    from cerebtorch.testing import NotApplicable

    p, model = cls(), cls.model
    drives = torch.linspace(1.1, 5.0, 40, dtype=torch.float64)
    intervals = [model.constant_drive_interval_s(p, float(u)) for u in drives]
    if all(T is None for T in intervals):
        raise NotApplicable(f"{cls.__name__} states no closed-form interval")
    spikes, _, _ = model.run(drives[None, None, :].expand(1, 3000, -1).contiguous(), p, DT)
    for k, T in enumerate(intervals):
        if T is None:
            continue
        isi = np.diff(torch.nonzero(spikes[0, :, k]).flatten().numpy())[10:]
        assert len(isi) > 10, f"drive {float(drives[k]):.3g}: fewer than 20 spikes in 3 s"
        assert abs(isi.mean() * DT - T) < DT, \
            f"drive {float(drives[k]):.3g}: mean interval {isi.mean() * DT:.5g} s, closed form {T:.5g} s"


CHECKS = [(f.__name__, f) for f in (
    run_equals_a_loop_of_step_and_margin_decides_the_spike, every_backend_gives_the_reference_spikes,
    batch_equals_one_neuron_at_a_time, a_run_continued_from_its_state_equals_one_run,
    constant_drive_interval_matches_the_closed_form)]
"""every neuron-model check, in order"""
