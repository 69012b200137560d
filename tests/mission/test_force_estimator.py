"""Kalman force estimate: direction handling, noise, rate, bad samples, and filterpy 2.0's
KalmanFilter as the reference of its arithmetic (within 1e-12)."""

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from tetherkite.mission.control_config import ForceEstimatorConfig
from tetherkite.mission.force_estimator import (
    ForceEstimator,
    drone_force_from_loadcell,
    q_continuous_white_noise,
)


def test_direction_is_handled_once():
    # the load cell on the rover reads the force on the rover; F^m is the force on the drone
    lc = np.array([1.0, -2.0, 3.5])
    assert np.array_equal(drone_force_from_loadcell(lc), -lc)
    est = ForceEstimator()
    est.update(0.0, lc)
    f, rate = est.estimate(0.0)
    assert np.allclose(f, -lc) and np.allclose(rate, 0.0)


def test_tracks_a_ramp_through_noise():
    """80 Hz samples, sigma = 0.3 N, F^m = f0 + b t: estimate and rate converge."""
    rng = np.random.default_rng(3)
    est = ForceEstimator(ForceEstimatorConfig())  # the defaults, tuned for sigma = 0.3 N
    f0, b = np.array([-1.37, 0.5, -3.76]), np.array([0.8, -0.4, 0.0])
    errs, rate_errs = [], []
    for k in range(800):  # 10 s
        t = k / 80.0
        truth = f0 + b * t
        est.update(t, -(truth + rng.normal(0.0, 0.3, 3)))
        if t > 3.0:
            f, r = est.estimate(t)
            errs.append(f - truth)
            rate_errs.append(r - b)
    rms = np.sqrt(np.mean(np.square(errs), axis=0))
    rate_rms = np.sqrt(np.mean(np.square(rate_errs), axis=0))
    assert np.all(rms < 0.15), rms  # at least halves the 0.3 N noise
    assert np.all(rate_rms < 1.5), rate_rms
    # and the mean rate is unbiased
    assert np.allclose(np.mean(rate_errs, axis=0), 0.0, atol=0.3)


def test_step_response_rate_sign():
    est = ForceEstimator()
    for k in range(40):
        est.update(k / 80, np.zeros(3))
    for k in range(40, 44):
        est.update(k / 80, np.array([2.0, 0.0, 0.0]))  # rover pulled harder along +x
    f, rate = est.estimate(44 / 80)
    assert f[0] < -0.5 and rate[0] < -2.0  # the force on the drone grows along -x
    for k in range(44, 400):
        est.update(k / 80, np.array([2.0, 0.0, 0.0]))
    f, rate = est.estimate(400 / 80)
    assert f[0] == pytest.approx(-2.0, abs=1e-3) and abs(rate[0]) < 1e-2


def test_extrapolates_between_samples_without_changing_state():
    est = ForceEstimator()
    for k in range(200):
        est.update(k / 80, -np.array([0.1 * k / 80, 0.0, 0.0]))
    f1, r1 = est.estimate(199 / 80)
    f2, r2 = est.estimate(199 / 80 + 0.1)
    assert f2[0] == pytest.approx(f1[0] + 0.1 * r1[0])
    assert np.array_equal(est.estimate(199 / 80)[0], f1)


def test_rejects_old_and_non_finite_samples():
    est = ForceEstimator()
    assert est.estimate(0.0)[0].tolist() == [0.0, 0.0, 0.0] and not est.ready
    assert est.update(1.0, [1.0, 1.0, 1.0])
    assert not est.update(0.5, [9.0, 9.0, 9.0])
    assert not est.update(1.1, [np.nan, 0.0, 0.0])
    assert est.rejected == 2 and est.samples == 1
    with pytest.raises(ValueError, match="loadcell_force"):
        est.update(2.0, [1.0, 2.0])


def _filterpy(cfg: ForceEstimatorConfig) -> KalmanFilter:
    """filterpy's filter set up as the estimator describes (block-diagonal F, Q, H, R, P)."""
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.H = np.kron(np.eye(3), np.array([[1.0, 0.0]]))
    kf.R = np.eye(3) * cfg.measurement_noise**2
    kf.P = np.kron(np.eye(3), np.diag([cfg.measurement_noise**2, cfg.initial_rate_std**2]))
    return kf


def test_state_and_covariance_are_filterpys_sample_by_sample():
    """Irregular intervals, now and then a repeated time stamp (no predict) or one from the past
    (refused): after every sample each axis' x and P within 1e-12 of filterpy's 6-state
    filter's block."""
    cfg = ForceEstimatorConfig()
    est, kf = ForceEstimator(cfg), _filterpy(cfg)
    rng = np.random.default_rng(7)
    t, t_last = 0.0, None
    for k in range(600):
        t = t + (0.0 if k % 97 == 5 else 1 / 80 + rng.uniform(-2e-3, 2e-3))
        when = t - 0.05 if k % 131 == 7 else t
        lc = rng.normal([-1.4, 0.3, 3.7], 0.3)
        took = est.update(when, lc)
        z = -lc
        if t_last is None:
            kf.x = np.array([[z[0]], [0.0], [z[1]], [0.0], [z[2]], [0.0]])
            t_last = when
        elif when >= t_last:
            dt = when - t_last
            if dt > 0.0:
                f = np.kron(np.eye(3), np.array([[1.0, dt], [0.0, 1.0]]))
                q = Q_continuous_white_noise(dim=2, dt=dt, spectral_density=cfg.process_noise)
                kf.predict(F=f, Q=np.kron(np.eye(3), q))
            kf.update(z.reshape(3, 1))
            t_last = when
        else:
            assert not took  # a sample from the past is refused by both
            continue
        assert took
        for i, a in enumerate(est.axes):
            block = slice(2 * i, 2 * i + 2)
            x, p = [a.force, a.rate], [[a.p00, a.p01], [a.p01, a.p11]]
            np.testing.assert_allclose(x, kf.x[block, 0], rtol=1e-12, atol=1e-12, err_msg=str(k))
            np.testing.assert_allclose(p, kf.P[block, block], rtol=1e-12, atol=1e-12)
        # the axes never couple: filterpy's P stays block-diagonal
        assert np.array_equal(kf.P, kf.P * np.kron(np.eye(3), np.ones((2, 2))))
    assert est.rejected == 5 and est.samples == 595  # k = 7, 138, 269, 400, 531 refused


def test_process_noise_is_filterpys():
    for dt in (1 / 80, 0.0125 + 1e-9, 0.1, 2.0):
        q00, q01, q11 = q_continuous_white_noise(dt, 3.5)
        np.testing.assert_allclose(
            [[q00, q01], [q01, q11]],
            Q_continuous_white_noise(dim=2, dt=dt, spectral_density=3.5),
            rtol=1e-12,
            atol=0.0,
        )
