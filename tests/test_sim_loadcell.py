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
