"""The force estimator's own Kalman arithmetic is filterpy 2.0's KalmanFilter, bit for bit.

mission/force_estimator.py runs filterpy's predict/update equations (Joseph form) with the same
numpy calls in the same order, without filterpy's bookkeeping; here filterpy itself, set up as
the estimator describes (block-diagonal F, Q, H, R, P), is fed the same samples and must give
exactly the same state and covariance after every one, over irregular intervals, a repeated time
stamp (no predict) and rejected samples.
"""

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from tetherkite.mission.control_config import ForceEstimatorConfig
from tetherkite.mission.force_estimator import ForceEstimator, q_continuous_white_noise


def _filterpy(cfg: ForceEstimatorConfig) -> KalmanFilter:
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.H = np.kron(np.eye(3), np.array([[1.0, 0.0]]))
    kf.R = np.eye(3) * cfg.measurement_noise**2
    kf.P = np.kron(np.eye(3), np.diag([cfg.measurement_noise**2, cfg.initial_rate_std**2]))
    return kf


def test_same_numbers_as_filterpy_sample_by_sample():
    cfg = ForceEstimatorConfig()
    est, kf = ForceEstimator(cfg), _filterpy(cfg)
    rng = np.random.default_rng(7)
    t, t_last = 0.0, None
    for k in range(600):
        # 80 Hz with jitter, now and then the same stamp twice or one from the past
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
        assert np.array_equal(est.x, kf.x), k
        assert np.array_equal(est.P, kf.P), k
    assert est.rejected == 5 and est.samples == 595  # k = 7, 138, 269, 400, 531 refused


def test_process_noise_is_filterpys():
    for dt in (1 / 80, 0.0125 + 1e-9, 0.1, 2.0):
        assert np.array_equal(
            q_continuous_white_noise(dt, 3.5),
            Q_continuous_white_noise(dim=2, dt=dt, spectral_density=3.5),
        )


def test_float_tuples_give_the_bits_of_arrays():
    """ControlStep.absorb passes each sample as three floats: the same state, covariance and
    estimate, bit for bit (signed zeros included), as the array form, and the same refusals."""
    rng = np.random.default_rng(11)
    by_array, by_tuple = ForceEstimator(), ForceEstimator()
    t = 0.0
    for k in range(400):
        t += (0.0, 1 / 80, 1 / 80, -0.01, 0.05)[k % 5]
        lc = (0.0, -0.0, 0.0) if k % 7 == 3 else tuple(rng.normal([-1.4, 0.3, 3.7], 0.3).tolist())
        if k % 53 == 9:
            lc = (lc[0], float("inf"), lc[2])
        assert by_array.update(t, np.array(lc)) == by_tuple.update(t, lc), k
        assert by_array.x.tobytes() == by_tuple.x.tobytes(), k
        assert by_array.P.tobytes() == by_tuple.P.tobytes(), k
        for when in (t, t + 0.004, None):
            (fa, ra), (fb, rb) = by_array.estimate(when), by_tuple.estimate(when)
            assert fa.tobytes() == fb.tobytes() and ra.tobytes() == rb.tobytes(), k
            # the model's extrapolation as numpy computes it on the state's columns
            x, h = by_tuple.x[:, 0], (when or 0.0) - by_tuple.t_last
            expect = x[0::2] + x[1::2] * h if h > 0.0 else x[0::2]
            assert fb.tobytes() == expect.tobytes() and rb.tobytes() == x[1::2].tobytes(), k
    assert by_array.rejected == by_tuple.rejected > 0
