"""Kalman estimate of the tether force on the drone, F^m, and its rate dF^m/dt (issue 4, item 2).

The load cell sits on the rover (the paper's experiment, §6.2): it measures the force the tether
exerts on the ROVER. For a mass-less tether that is the opposite of the force on the drone, so

    F^m = -(load-cell force)

and this module is the one place where that sign is applied. Everything downstream (the
controllers, the logs' ``fm_*`` columns) sees F^m, the force on the drone, in the paper's frame W.

Model, per axis (state [F, dF/dt]): constant velocity of the force driven by white
force-acceleration of spectral density q, measurement F + noise of std r. Samples carry their own
times (the load cell runs at its own rate, 10-80 Hz for HX711-class boards), so each update
predicts over the actual interval since the previous sample.

The arithmetic is filterpy 2.0's ``KalmanFilter`` (``predict``; ``update`` with the Joseph form
of P; ``Q_continuous_white_noise``): the same numpy calls in the same order, so bit for bit its
numbers (tests/test_force_estimator_exact.py compares them), without its per-call bookkeeping
(prior and posterior copies, ``deepcopy`` of z, shape checks): 35 instead of 57 µs a sample.
The intermediate products go to buffers kept on the estimator (``out=``: the same BLAS and ufunc
calls on the same shapes, without an allocation each); ``x`` and ``P`` are new arrays each sample.
Where a product only picks entries (H x, P H', H P H': H selects the forces) it is the slice, and
the innovation covariance S, diagonal because the axes never couple, is inverted as LAPACK
inverts a diagonal matrix, by its reciprocals (``numpy.linalg.inv`` stays for any other S).
filterpy is not imported (it pulls in scipy.stats: a second of every process's start).
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.mission.control_config import ForceEstimatorConfig

_H = np.kron(np.eye(3), np.array([[1.0, 0.0]]))  # the three forces are measured
_I = np.eye(6)


def q_continuous_white_noise(dt: float, spectral_density: float) -> np.ndarray:
    """filterpy's ``Q_continuous_white_noise(dim=2, dt, spectral_density)``, the same
    expressions: the process noise of [F, dF/dt] over dt."""
    q = [[(dt**3) / 3.0, (dt**2) / 2.0], [(dt**2) / 2.0, dt]]
    return np.array(q) * spectral_density


def drone_force_from_loadcell(loadcell_force) -> np.ndarray:
    """F^m (force on the drone) from the rover's load cell (force on the rover): F^m = -F_lc."""
    return -np.asarray(loadcell_force, dtype=float)


class ForceEstimator:
    """Three independent constant-velocity Kalman filters, one per axis of W.

    They run as one filter over the state ``x`` = [F_x, dF_x, F_y, dF_y, F_z, dF_z] (a column)
    with block-diagonal F, Q, H, R and P: the same arithmetic as three separate per-axis filters
    (the blocks never couple), at a third of the per-call cost, which is paid at the load
    cell's rate inside the control loop.
    """

    def __init__(self, cfg: ForceEstimatorConfig | None = None):
        self.cfg = cfg or ForceEstimatorConfig()
        r2 = self.cfg.measurement_noise**2
        self.x = np.zeros((6, 1))
        self.P = np.kron(np.eye(3), np.diag([r2, self.cfg.initial_rate_std**2]))
        self.R = np.eye(3) * r2
        self._models: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        # scratch for the intermediate products (np.dot/np.add with out=: the same BLAS and
        # ufunc calls on the same shapes, without an allocation each); x and P stay new arrays
        self._fp = np.empty((6, 6))
        self._pp = np.empty((6, 6))
        self._pp_ht = self._pp[:, 0::2]  # P H' of the predicted P (a view of its columns)
        self._pp_hht = self._pp_ht[0::2]  # H P H'
        self._xp = np.empty((6, 1))
        self._y = np.empty((3, 1))
        self._y_flat = self._y.reshape(3)
        self._inv = np.empty(3)
        self._s = np.empty((3, 3))
        self._k = np.empty((6, 3))
        self._k_t = self._k.T
        self._ky = np.empty((6, 1))
        self._kh = np.empty((6, 6))
        self._kh_t = self._kh.T
        self._a = np.empty((6, 6))
        self._b = np.empty((6, 6))
        self._kr = np.empty((6, 3))
        self._krk = np.empty((6, 6))
        self.t_last: float | None = None
        self.samples = 0
        self.rejected = 0

    def _model(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, F', Q) over an interval dt, cached: the load cell's interval hardly ever changes."""
        model = self._models.get(dt)
        if model is None:
            f = np.array([[1.0, dt], [0.0, 1.0]])
            q = q_continuous_white_noise(dt, self.cfg.process_noise)
            big_f = np.kron(np.eye(3), f)
            model = (big_f, big_f.T, np.kron(np.eye(3), q))
            if len(self._models) < 64:
                self._models[dt] = model
        return model

    @property
    def ready(self) -> bool:
        """True once at least one sample has been taken in."""
        return self.t_last is not None

    def update(self, t: float, loadcell_force) -> bool:
        """Take in one load-cell sample (force on the ROVER, W, newtons) taken at time t [s].

        Returns False (and counts it in ``rejected``) for a sample older than the last one or
        with non-finite values; those are dropped rather than corrupting the filter.
        """
        lc = loadcell_force
        if (
            type(lc) is tuple
            and len(lc) == 3
            and type(lc[0]) is float
            and type(lc[1]) is float
            and type(lc[2]) is float
        ):
            # three floats (the control step's): F^m = -F_lc in plain floats, the same bits
            z0, z1, z2 = -lc[0], -lc[1], -lc[2]
        else:
            z = drone_force_from_loadcell(lc)
            if z.shape != (3,):
                raise ValueError(f"loadcell_force: expected 3 numbers (N, W frame), got {z.shape}")
            z0, z1, z2 = z.tolist()  # math.isfinite on 3 floats: a numpy reduction costs more
        # a finite sum means four finite terms (an inf or NaN makes it inf or NaN); else each
        if not math.isfinite(t + z0 + z1 + z2) and not (
            math.isfinite(t) and math.isfinite(z0) and math.isfinite(z1) and math.isfinite(z2)
        ):
            self.rejected += 1
            return False
        if self.t_last is None:
            self.x = np.array([[z0], [0.0], [z1], [0.0], [z2], [0.0]])
            self.t_last = t
            self.samples += 1
            return True
        dt = t - self.t_last
        if dt < 0.0:
            self.rejected += 1
            return False
        dot, add = np.dot, np.add
        x, P, R = self.x, self.P, self.R
        if dt > 0.0:  # predict: x = F x, P = F P F' + Q (filterpy's alpha_sq is 1)
            f, f_t, q = self._models.get(dt) or self._model(dt)
            x = dot(f, x, self._xp)
            P = add(dot(dot(f, P, self._fp), f_t, self._pp), q, self._pp)
            PHT, HPHT = self._pp_ht, self._pp_hht
        else:
            PHT = P[:, 0::2]
            HPHT = PHT[0::2]
        # update, P in the Joseph form: P = (I - K H) P (I - K H)' + K R K'
        # H only selects the forces: H x, P H' and H (P H') are those rows and columns (exact)
        x0, _, x2, _, x4, _ = x.ravel().tolist()
        y, y_flat = self._y, self._y_flat  # z - H x, one subtraction each
        y_flat[0] = z0 - x0
        y_flat[1] = z1 - x2
        y_flat[2] = z2 - x4
        S = add(HPHT, R, self._s)
        s00, s01, s02, s10, s11, s12, s20, s21, s22 = S.ravel().tolist()
        if s01 == s02 == s10 == s12 == s20 == s21 == 0.0:
            # S is diagonal (the axes never couple): LAPACK's inverse of a diagonal matrix is
            # the reciprocals, and each entry of P H' S^-1 is one product (exact in any order)
            inv = self._inv
            inv[0] = 1.0 / s00
            inv[1] = 1.0 / s11
            inv[2] = 1.0 / s22
            K = np.multiply(PHT, inv, self._k)
        else:
            K = dot(PHT, np.linalg.inv(S), self._k)
        self.x = x + dot(K, y, self._ky)
        # K is self._k and I - K H self._kh: their transposes are the views kept on them
        I_KH = np.subtract(_I, dot(K, _H, self._kh), self._kh)
        self.P = add(
            dot(dot(I_KH, P, self._a), self._kh_t, self._b),
            dot(dot(K, R, self._kr), self._k_t, self._krk),
        )
        self.t_last = t
        self.samples += 1
        return True

    def estimate(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(F^m, dF^m/dt) in W, extrapolated to time t along the model (no state change).

        Before the first sample both are zero (check ``ready``).
        """
        if self.t_last is None:
            return np.zeros(3), np.zeros(3)
        # per component in plain floats: each a product then a sum, as numpy's elementwise ops
        f0, r0, f1, r1, f2, r2 = self.x.ravel().tolist()
        if t is not None and t > self.t_last:
            h = t - self.t_last
            f0, f1, f2 = f0 + r0 * h, f1 + r1 * h, f2 + r2 * h
        return np.array([f0, f1, f2]), np.array([r0, r1, r2])
