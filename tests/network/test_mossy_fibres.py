"""Mossy-fibre encoding: counts, coverage of the swings, receptive-field shape, traces."""

import math

import numpy as np
import pytest
import torch

from cerebtorch.network.backend import Backend
from cerebtorch.network.encoding import EncodingParams, FieldGrid, MossyVariable
from cerebtorch.network.mossy_fibres import MossyFibreEncoder
from cerebtorch.network.pf_traces import exponential_filter, exponential_filter_cpu
from cerebtorch.physics.swings import paper_torque, paper_trajectory, swing_times

DT = 1e-3
ALPHAS = [30.0 * 0.95**k for k in range(13)]  # the initial gain and twelve 5% reductions


@pytest.fixture(scope="module")
def encoder():
    return MossyFibreEncoder(EncodingParams(), DT)


def _swing_mossy(alphas, dtype=torch.float64):
    """(len(alphas), T, 4) mossy values theta, theta_dot, theta_ddot, torque of the paper swing."""
    t = swing_times(DT)
    theta, theta_dot, theta_ddot = paper_trajectory(t, torch.tensor(alphas, dtype=torch.float64)[:, None])
    torque = paper_torque(theta, theta_ddot)
    return torch.stack([theta, theta_dot, theta_ddot, torque], dim=-1).to(dtype)


def _grid_slices(params):
    """(grid, kind, slice of the PF index) for every grid, granule grids first."""
    out, start = [], 0
    for kind, grids in (("granule", params.granule_grids), ("stellate", params.stellate_grids)):
        for g in grids:
            out.append((g, kind, slice(start, start + g.n_cells)))
            start += g.n_cells
    return out


def test_default_counts_are_the_papers(encoder):
    p = EncodingParams()
    assert (p.n_granule, p.n_stellate, p.n_parallel_fibres) == (3680, 600, 4280)
    assert encoder.is_excitatory.shape == (4280,)
    assert int(encoder.is_excitatory.sum()) == 3680
    assert encoder.is_excitatory[:3680].all() and not encoder.is_excitatory[3680:].any()
    assert encoder.variable_names == ["theta", "theta_dot", "theta_ddot", "torque"]
    # every pair that has granule cells also has (coarser) stellate cells
    assert {g.variables for g in p.granule_grids} == {g.variables for g in p.stellate_grids}
    for gg in p.granule_grids:
        sg = next(s for s in p.stellate_grids if s.variables == gg.variables)
        assert all(a > b for a, b in zip(gg.shape, sg.shape))


def test_every_swing_state_drives_granule_and_stellate_cells_of_every_pair(encoder):
    """At every step of every swing from alpha = 30 /s down twelve 5% steps, each pair has at
    least 3 granule cells and 2 stellate cells driven above their resting threshold."""
    p = EncodingParams()
    mossy = _swing_mossy(ALPHAS)                                  # (13, T, 4) float64
    # the swings stay inside the covered ranges (so no state falls off the grids)
    for k, v in enumerate(p.variables):
        assert mossy[..., k].min() >= v.low and mossy[..., k].max() <= v.high
    drive = encoder.drive(mossy.float())                          # (13, T, 4280)
    for grid, kind, sl in _grid_slices(p):
        neuron = p.granule_neuron if kind == "granule" else p.stellate_neuron
        n_above = (drive[..., sl] > neuron.threshold_rest).sum(-1)  # (13, T)
        assert n_above.min() >= (3 if kind == "granule" else 2), (kind, grid.variables)


def test_field_centres_tile_each_pair_uniformly(encoder):
    """The centres of each grid are the full lattice low + k (high - low) / (n - 1) on its pair."""
    p = EncodingParams()
    names = [v.name for v in p.variables]
    for grid, _, sl in _grid_slices(p):
        idx = encoder.field_index[sl]
        assert (idx == torch.tensor([names.index(n) for n in grid.variables])).all()
        axes = []
        for name, n in zip(grid.variables, grid.shape):
            v = p.variables[names.index(name)]
            axes.append(np.array([v.low + k * (v.high - v.low) / (n - 1) for k in range(n)]))
        lattice = {(round(a, 6), round(b, 6)) for a in axes[0] for b in axes[1]}
        got = {(round(a, 6), round(b, 6)) for a, b in encoder.field_centre[sl].double().tolist()}
        assert got == lattice


@pytest.mark.parametrize("cell", [0, 677, 1279, 1500, 3679, 3680, 3900, 4279])
def test_field_peaks_at_centre_and_falls_off_as_gaussian(encoder, cell):
    """Response 1 at the centre; exp(-k^2/2) at k sigma along either axis, exp(-(k^2+l^2)/2) off
    the diagonal, with sigma = width x grid spacing computed from the config; unaffected by the
    variables outside the cell's pair; and the maximum over a fine sweep sits at the centre."""
    p = EncodingParams()
    names = [v.name for v in p.variables]
    grid, kind, sl = next(x for x in _grid_slices(p) if x[2].start <= cell < x[2].stop)
    width = p.granule_width if kind == "granule" else p.stellate_width
    sigma = [width * (p.variables[names.index(n)].high - p.variables[names.index(n)].low) / (s - 1)
             for n, s in zip(grid.variables, grid.shape)]
    i0, i1 = (names.index(n) for n in grid.variables)
    centre = encoder.field_centre[cell].double()
    base = torch.tensor([0.3, -7.0, 123.0, 11.0], dtype=torch.float64)  # off-pair values: irrelevant
    base[i0], base[i1] = centre[0], centre[1]

    def response(k0, k1):
        """Responses of ``cell`` to states offset by (k0, k1) sigmas, each (n,) -> (n,)."""
        z = base.repeat(len(k0), 1)
        z[:, i0] += torch.as_tensor(k0, dtype=torch.float64) * sigma[0]
        z[:, i1] += torch.as_tensor(k1, dtype=torch.float64) * sigma[1]
        return encoder.receptive_fields(z)[:, cell]

    ks = torch.tensor([-2.0, -1.0, 1.0, 2.0], dtype=torch.float64)
    zero = torch.zeros(4, dtype=torch.float64)
    assert response([0.0], [0.0]).item() == pytest.approx(1.0, abs=1e-12)
    torch.testing.assert_close(response(ks, zero), torch.exp(-ks**2 / 2), rtol=1e-9, atol=0)
    torch.testing.assert_close(response(zero, ks), torch.exp(-ks**2 / 2), rtol=1e-9, atol=0)
    assert response([1.0], [-2.0]).item() == pytest.approx(math.exp(-2.5), rel=1e-9)
    other = base.clone()
    other[[k for k in range(4) if k not in (i0, i1)]] = torch.tensor([999.0, -999.0], dtype=torch.float64)
    assert encoder.receptive_fields(other[None])[0, cell].item() == pytest.approx(1.0, abs=1e-12)
    # falls off monotonically with distance along a sweep through the centre
    sweep_k = torch.linspace(-3, 3, 121, dtype=torch.float64)
    sweep = response(sweep_k, 0.5 * sweep_k)
    assert sweep.argmax().item() == 60
    assert (sweep[61:] < sweep[60:-1]).all() and (sweep[:60] < sweep[1:61]).all()
    # drive scales the response by the gain
    gain = p.granule_gain if kind == "granule" else p.stellate_gain
    assert encoder.drive(base[None, None])[0, 0, cell].item() == pytest.approx(gain, rel=1e-12)


def test_rate_mode_traces_are_the_receptive_fields():
    enc = MossyFibreEncoder(EncodingParams(mode="rate"), DT)
    mossy = _swing_mossy([30.0, 20.0], torch.float32)
    fields = enc.receptive_fields(mossy)
    for backend in Backend:
        traces = enc.population_traces(mossy, backend)
        assert torch.equal(torch.cat([traces.granule, traces.stellate], -1), fields)


def test_spiking_traces_are_filtered_spikes_in_unit_range(encoder):
    mossy = _swing_mossy([30.0], torch.float32)
    spikes = encoder.spikes(mossy)
    assert ((spikes == 0) | (spikes == 1)).all() and spikes.sum() > 1000
    out = encoder.population_traces(mossy, Backend.REFERENCE)
    traces = torch.cat([out.granule, out.stellate], -1)
    assert traces.shape == (1, 500, 4280)
    assert traces.min() >= 0 and traces.max() <= 1
    torch.testing.assert_close(traces, exponential_filter(spikes, EncodingParams().trace_tau_s, DT))
    # every step after the first few has some granule activity for the PCs to read
    assert (traces[0, 5:, :3680].sum(-1) > 0.5).all()


@pytest.mark.parametrize("dtype,rtol", [(torch.float32, 2e-6), (torch.float64, 1e-13)])
def test_exponential_filter_and_its_compiled_twin_equal_a_loop(dtype, rtol):
    """The (T, T) kernel product to rounding; the compiled recursion (float64, cast on store) is
    the loop's float64 recursion cast to the dtype, bit for bit."""
    g = torch.Generator().manual_seed(0)
    x = (torch.rand(2, 300, 7, generator=g, dtype=torch.float64) > 0.8).to(dtype)
    x[1, :, 3] = torch.rand(300, generator=g, dtype=torch.float64).to(dtype)  # and a graded input
    tau, d = 0.005, math.exp(-DT / 0.005)
    ref = np.zeros((2, 300, 7))
    y = np.zeros((2, 7))
    xs = x.double().numpy()
    for t in range(300):
        y = d * y + (1 - d) * xs[:, t]
        ref[:, t] = y
    out = exponential_filter(x, tau, DT)
    assert out.dtype == dtype
    np.testing.assert_allclose(out.double().numpy(), ref, rtol=rtol, atol=1e-7 if dtype == torch.float32 else 1e-15)
    assert torch.equal(exponential_filter_cpu(x, tau, DT), torch.from_numpy(ref).to(dtype))


def test_bad_encoding_configs_raise():
    with pytest.raises(ValueError, match="granule_width"):
        EncodingParams(granule_width=0.0)
    with pytest.raises(ValueError, match="mode"):
        EncodingParams(mode="poisson")
    with pytest.raises(ValueError, match="speed"):
        EncodingParams(granule_grids=(FieldGrid(("theta", "speed"), (4, 4)),))
    with pytest.raises(ValueError, match="high - low"):
        MossyVariable("theta", 1.0, 1.0)
    with pytest.raises(ValueError, match="shape"):
        FieldGrid(("theta", "torque"), (1, 5))
    with pytest.raises(ValueError, match="dt_s"):
        MossyFibreEncoder(EncodingParams(), 0.003)  # > half the granule membrane time constant
