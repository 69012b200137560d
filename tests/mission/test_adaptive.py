"""§3.2, §4, §5.2 laws and the past-the-paper estimators vs their equations."""

import math

import numpy as np
import pytest

from tetherkite.mission import adaptive
from tetherkite.mission.control_config import AdaptiveConfig


def test_eq18_eq21_eq17():
    s = adaptive.velocity_error([1.0, 0.5, 0.0], [0.8, 0.5, 0.0])
    assert np.allclose(s, [0.2, 0.0, 0.0])
    t_eq = np.array([4 * math.cos(1.22), 0.0, 4 * math.sin(1.22)])  # Eq. 4-5, heading frame
    t_d = adaptive.desired_tension(t_eq, 1.0, 2.0, [0.1, 0.0, 0.0], [0.3, 0.2, 0.0])
    assert np.allclose(t_d, t_eq + 2.0 * np.array([-0.2, -0.2, 0.0]))
    # u_o = -F_w_hat + T^d - K_o s_o (the physical wind estimate, see tetherkite.mission.adaptive)
    u = adaptive.control_input([6.0, 1.0, 0.0], t_d, [0.01, 0.01, 0.0], s)
    assert np.allclose(u, -np.array([6.0, 1.0, 0.0]) + t_d - np.array([0.002, 0.0, 0.0]))


def test_eq28_29_signs_in_the_heading_frame():
    # T^eq as the force the drone exerts on the tether (Eq. 4-5), heading frame
    t_eq = np.array([4 * math.cos(1.22), 0.0, 4 * math.sin(1.22)])
    f_eq = -t_eq  # tether force on the drone at equilibrium
    assert adaptive.proportional_attitude(t_eq, f_eq, 0.01, 0.01) == (0.0, 0.0)
    # pulled harder than at equilibrium: lean back (theta^f < 0), 0.01 rad per newton
    th, _ = adaptive.proportional_attitude(t_eq, f_eq + [-1.0, 0, 0], 0.01, 0.01)
    assert th == pytest.approx(-0.01)
    # pulled to the left (rover behind-left): turn right (psi^f < 0)
    _, ps = adaptive.proportional_attitude(t_eq, f_eq + [0, 1.0, 0], 0.01, 0.01)
    assert ps == pytest.approx(-0.01)
    # a wind pushing the drone to the left needs thrust to the right: turn right
    u = adaptive.control_input([0.0, 2.0, 0.0], t_eq, [0, 0, 0], [0, 0, 0])
    _, ps = adaptive.proportional_attitude(u, f_eq, 0.01, 0.01)
    assert ps == pytest.approx(-0.02)
    # a wind pushing the drone nose-wards (away from the rover): lean less
    u = adaptive.control_input([3.0, 0.0, 0.0], t_eq, [0, 0, 0], [0, 0, 0])
    th, _ = adaptive.proportional_attitude(u, f_eq, 0.01, 0.01)
    assert th == pytest.approx(-0.03)


def test_eq22_integrates_gamma_s():
    est = adaptive.AdaptiveWindEstimator(AdaptiveConfig())  # Gamma = diag(0.22, 1, 0)
    s = np.array([0.5, -0.2, 3.0])
    for _ in range(100):
        est.update(s, 0.02)
    assert np.allclose(est.F_w_hat, [0.22 * 0.5 * 2.0, -0.2 * 2.0, 0.0])


def test_leakage_bounds_and_forgets():
    sigma, gamma = 0.5, 1.0
    est = adaptive.AdaptiveWindEstimator(AdaptiveConfig(Gamma=(gamma, gamma, 0.0), leakage=sigma))
    for _ in range(2000):  # 40 s of constant s
        est.update([0.3, 0.0, 0.0], 0.02)
    # steady state of dF/dt = Gamma s - sigma F, to the discretisation's O(sigma dt)
    assert est.F_w_hat[0] == pytest.approx(gamma * 0.3 / sigma, rel=0.01)
    for _ in range(500):  # 10 s of s = 0: decays by exp(-5)
        est.update([0.0, 0.0, 0.0], 0.02)
    assert abs(est.F_w_hat[0]) < 0.6 * math.exp(-5) * 1.01


def test_momentum_observer_tracks_a_wind():
    """Against its defining balance m dv/dt = A + F^m + F_w, integrated finely here."""
    m, L, dt = 1.0, 2.0, 0.02
    obs = adaptive.MomentumWindObserver(AdaptiveConfig(observer_bandwidth=L), m)
    v = np.zeros(3)
    thrust = np.array([1.37, 0.0, 13.5])
    force = np.array([-1.37, 0.0, -3.76])

    def wind(t):
        w = np.zeros(3)
        if t >= 4.0:
            w[:2] = [6.0, 1.0]
        if t >= 12.0:  # a 1-cosine gust on top, 2 N over 3 s
            w[0] += 1.0 * (1 - math.cos(2 * math.pi * min(t - 12.0, 3.0) / 3.0))
        return w

    err_const, err_gust = [], []
    for k in range(1000):
        t = k * dt
        for j in range(10):  # the "truth" at 10x the observer rate
            # horizontal axes only: the vertical balance is the tether's, not the observer's
            acc = (thrust + force + wind(t + j * dt / 10)) / m * np.array([1.0, 1.0, 0.0])
            v = v + (dt / 10) * acc
        est = obs.update(v, thrust, force, dt)
        if 4.0 + 5.0 / L < t < 12.0:  # five time constants after the onset: 6 e^-5 = 0.04 N
            err_const.append(est - wind(t))
        if 12.0 <= t < 15.0:
            err_gust.append(est - wind(t))
    assert np.max(np.abs(err_const)) < 0.1
    # a first-order tracker of bandwidth L lags a gust of rate up to 2 pi/3 N/s by ~ rate/L
    assert np.max(np.abs(err_gust)) < 1.2
    assert obs.F_w_hat[2] == 0.0


def test_filtered_derivative():
    d = adaptive.LowPassDerivative(0.05)
    for k in range(200):
        out = d.update([2.0 * k * 0.01, 0.0, 0.0], 0.01)
    assert out[0] == pytest.approx(2.0, rel=1e-6)
