"""The rover's load cell: its own sampling instants, bias, noise, quantisation, seeded."""

from __future__ import annotations

import numpy as np
import pytest

from tetherkite.sim.loadcell import LoadCell
from tetherkite.sim.params import LoadCellParams


def _run(params, seconds=10.0, dt=1 / 240, force=(1.0, -2.0, 3.0), seed=0):
    cell = LoadCell(params, np.random.default_rng(seed))
    out = []
    for k in range(1, round(seconds / dt) + 1):
        s = cell.update(k * dt, np.array(force))
        if s is not None:
            out.append(s)
    return out


def test_samples_at_80_hz_on_its_own_instants():
    samples = _run(LoadCellParams(), seconds=1.0)
    ts = np.array([s.t for s in samples])
    assert len(samples) == 81  # instants 0, 1/80, ..., 1 s
    assert np.allclose(np.diff(ts), 1 / 80)


def test_interpolates_between_physics_steps():
    cell = LoadCell(LoadCellParams(rate_hz=100.0), np.random.default_rng(0))
    cell.update(0.0, np.zeros(3))
    cell.update(0.004, np.zeros(3))
    s = cell.update(0.012, np.array([8.0, 0.0, 0.0]))  # instant 0.01 s is 3/4 of the way
    assert s.t == pytest.approx(0.01) and s.force[0] == pytest.approx(6.0)


def test_bias_noise_and_quantisation():
    p = LoadCellParams(noise_std=0.05, bias=(0.1, 0.0, -0.2), resolution=0.01)
    f = np.array([s.force for s in _run(p, seconds=60.0)])
    assert f.mean(axis=0) == pytest.approx([1.1, -2.0, 2.8], abs=0.01)
    assert f.std(axis=0) == pytest.approx([0.05] * 3, rel=0.1)
    steps = f / 0.01
    assert np.allclose(steps, np.round(steps), atol=1e-6)


def test_same_seed_same_noise():
    p = LoadCellParams(noise_std=0.05)
    a = np.array([s.force for s in _run(p, seed=4)])
    b = np.array([s.force for s in _run(p, seed=4)])
    c = np.array([s.force for s in _run(p, seed=5)])
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def _reference_samples(params, forces, dt, seed):
    """The load cell's sampling written with numpy arrays (its formula before the per-axis float
    path): the float path must give the same bits."""
    rng = np.random.default_rng(seed)
    bias = np.asarray(params.bias, dtype=float)
    out, k, t_prev, f_prev = [], 0, 0.0, None
    for i, force in enumerate(forces, start=1):
        t = i * dt
        f_prev = force if f_prev is None else f_prev
        while k / params.rate_hz <= t + 1e-12:
            ts = k / params.rate_hz
            span = t - t_prev
            w = 1.0 if span <= 0 else min(max((ts - t_prev) / span, 0.0), 1.0)
            f = (1.0 - w) * np.asarray(f_prev, dtype=float) + w * np.asarray(force, dtype=float)
            f = f + bias
            if params.noise_std > 0:
                f = f + rng.normal(0.0, params.noise_std, 3)
            if params.resolution > 0:
                f = np.round(f / params.resolution) * params.resolution
            out.append((ts, f))
            k += 1
        t_prev, f_prev = t, force
    return out


@pytest.mark.parametrize(
    "params",
    [
        LoadCellParams(),
        LoadCellParams(noise_std=0.05, bias=(0.1, -0.3, 0.7)),
        LoadCellParams(rate_hz=10.0, noise_std=0.02, bias=(0.0, 0.25, -0.2), resolution=0.01),
    ],
)
@pytest.mark.parametrize("as_array", [False, True])
def test_samples_are_the_array_formula_bit_for_bit(params, as_array):
    dt = 1 / 240
    rng = np.random.default_rng(7)
    forces = [tuple(rng.normal(0.0, 3.0, 3).tolist()) for _ in range(720)]
    if as_array:
        forces = [np.array(f) for f in forces]
    cell = LoadCell(params, np.random.default_rng(3))
    got = [s for i, f in enumerate(forces, start=1) if (s := cell.update(i * dt, f)) is not None]
    want = _reference_samples(params, forces, dt, seed=3)
    assert len(got) == len(want) > 0
    for s, (ts, f) in zip(got, want, strict=True):
        assert s.t == ts
        assert isinstance(s.force, np.ndarray) and s.force.dtype == np.float64
        assert s.force.tobytes() == f.tobytes()
