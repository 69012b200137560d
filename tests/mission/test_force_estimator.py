"""Kalman force estimate (issue 4, item 2): direction handling, noise, rate, bad samples."""

import numpy as np
import pytest

from tetherkite.mission.control_config import ForceEstimatorConfig
from tetherkite.mission.force_estimator import ForceEstimator, drone_force_from_loadcell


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
