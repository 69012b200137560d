"""Disturbances on the drone: each kind's timing and size; Dryden statistics (MIL-F-8785C)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.helpers.sim import move_drone
from tetherkite.sim.params import DrydenWind
from tetherkite.sim.wind import DrydenFilter, DrydenSource, dryden_low_altitude
from tetherkite.sim.world import World


def _wind_force_trace(events, seconds):
    w = World({"drone_start": [0.0, 0.0, 3.0], "wind": events})
    pos = w.state().drone_pos
    ts, fs = [], []
    for _ in range(round(seconds * 240)):
        move_drone(w, pos)  # held still: the drag model sees the air velocity alone
        w.step()
        ts.append((w.step_count - 1) * w.dt)  # the force acted from the step's start
        fs.append(np.array(w.state().wind_force))
    w.close()
    return np.array(ts), np.array(fs)


def test_papers_constant_wind_from_4_s():
    ts, fs = _wind_force_trace([{"kind": "constant", "t_start": 4.0, "force": [6, 1, 0]}], 5)
    assert np.all(fs[ts < 4.0] == 0.0)
    assert np.allclose(fs[ts >= 4.0], [6.0, 1.0, 0.0])


def test_step_and_ramp():
    ts, fs = _wind_force_trace(
        [
            {"kind": "step", "t_start": 1.0, "duration": 1.0, "force": [2, 0, 0]},
            {"kind": "ramp", "t_start": 1.0, "duration": 2.0, "force": [0, 4, 0]},
        ],
        4,
    )
    on = (ts >= 1.0) & (ts < 2.0)
    assert np.allclose(fs[on, 0], 2.0) and np.all(fs[~on, 0] == 0.0)
    i = np.argmin(abs(ts - 2.0))
    assert fs[i, 1] == pytest.approx(2.0, abs=0.01)  # half-way up the ramp
    assert np.allclose(fs[ts >= 3.0, 1], 4.0)


def test_one_minus_cosine_gust_peak_and_timing():
    ts, fs = _wind_force_trace(
        [{"kind": "one_minus_cosine", "t_start": 1.0, "duration": 2.0, "force": [3, 0, 0]}], 4
    )
    k = int(np.argmax(fs[:, 0]))
    assert fs[k, 0] == pytest.approx(3.0, abs=1e-3)
    assert ts[k] == pytest.approx(2.0, abs=1 / 240)  # the peak at half the gust
    assert np.all(fs[(ts < 1.0) | (ts > 3.0), 0] == 0.0)
    i = np.argmin(abs(ts - 1.5))  # a quarter in: V_m / 2 (1 - cos(pi / 2)) = V_m / 2
    assert fs[i, 0] == pytest.approx(1.5, abs=0.01)


def test_air_velocity_goes_through_the_drag_model():
    ts, fs = _wind_force_trace([{"kind": "constant", "air_velocity": [5, 0, 0]}], 0.5)
    expected = 0.5 * 1.225 * 1.0 * 0.05 * 25.0  # 0.5 rho C_d A |v| v, paper drone's C_d A
    assert np.allclose(fs[:, 0], expected) and np.allclose(fs[:, 1:], 0.0)


def test_low_altitude_intensities_and_scales():
    """MIL-F-8785C at h = 50 ft, W20 = 30 kt (moderate)."""
    sigma, scale = dryden_low_altitude(30 * 0.514444, 50 * 0.3048)
    sw = 0.1 * 30 * 0.514444
    assert sigma[2] == pytest.approx(sw)
    assert sigma[0] == pytest.approx(sw / (0.177 + 0.000823 * 50) ** 0.4)
    assert scale[0] / 0.3048 == pytest.approx(50 / (0.177 + 0.000823 * 50) ** 1.2)
    assert scale[2] == pytest.approx(50 * 0.3048)


@pytest.mark.parametrize("axis", ["u", "v", "w"])
@pytest.mark.slow
def test_dryden_standard_deviation_and_correlation_time(axis):
    """Long run (4000 correlation times): sample sigma within 10 % of the standard's; the
    longitudinal autocorrelation at lag L / V is exp(-1) (first-order Dryden)."""
    sigma, length, speed, dt = 1.3, 20.0, 5.0, 0.1
    f = DrydenFilter(axis, sigma, length, speed, dt, np.random.default_rng(3))
    x = np.array([f.step() for _ in range(160_000)])
    assert np.std(x) == pytest.approx(sigma, rel=0.10)
    if axis == "u":
        lag = round(length / speed / dt)
        rho = np.corrcoef(x[:-lag], x[lag:])[0, 1]
        assert rho == pytest.approx(math.exp(-1), abs=0.03)


def test_dryden_source_is_seeded():
    ev = DrydenWind(intensity="light", mean_air_velocity=(2.0, 0.0, 0.0))
    a = DrydenSource(ev, 1 / 240, np.random.default_rng(7))
    b = DrydenSource(ev, 1 / 240, np.random.default_rng(7))
    for _ in range(100):
        a.advance()
        b.advance()
    assert np.array_equal(a.sample(1.0), b.sample(1.0))
    assert not np.array_equal(a.sample(1.0), ev.mean_air_velocity)
