"""Kalman estimate of the tether force on the drone, F^m, and its rate dF^m/dt.

The load cell sits on the rover (the paper's experiment, §6.2): it measures the force the tether
exerts on the ROVER. For a mass-less tether that is the opposite of the force on the drone, so

    F^m = -(load-cell force)

and this module is the one place where that sign is applied. Everything downstream (the
controllers, the logs' ``fm_*`` columns) sees F^m, the force on the drone, in the paper's frame W.

Model, per axis (state [F, dF/dt]): constant velocity of the force driven by white
force-acceleration of spectral density q, measurement F + noise of std r. Samples carry their own
times (the load cell runs at its own rate, 10-80 Hz for HX711-class boards), so each update
predicts over the actual interval since the previous sample.

Each sample is one step of the textbook filter (filterpy 2.0's ``KalmanFilter`` computes the
same; the tests hold this one to it within 1e-12):

    predict over dt:  x = F x,  P = F P F' + Q
    update with z:    y = z - H x,  S = H P H' + R,  K = P H' S^-1,  x = x + K y,
                      P = (I - K H) P (I - K H)' + K R K'  (Joseph form)

filterpy itself is not imported (it pulls in scipy.stats: a second of every process's start).
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.mission.control_config import ForceEstimatorConfig

H = np.zeros((3, 6))
H[[0, 1, 2], [0, 2, 4]] = 1.0  # the three forces are measured
_I = np.eye(6)


def q_continuous_white_noise(dt: float, spectral_density: float) -> np.ndarray:
    """filterpy's ``Q_continuous_white_noise(dim=2, dt, spectral_density)``: the process noise
    of [F, dF/dt] over dt."""
    q = [[(dt**3) / 3.0, (dt**2) / 2.0], [(dt**2) / 2.0, dt]]
    return np.array(q) * spectral_density


def _per_axis(block) -> np.ndarray:
    """The 6x6 block-diagonal matrix with the 2x2 ``block`` for each axis."""
    out = np.zeros((6, 6))
    for i in (0, 2, 4):
        out[i : i + 2, i : i + 2] = block
    return out


def drone_force_from_loadcell(loadcell_force) -> np.ndarray:
    """F^m (force on the drone) from the rover's load cell (force on the rover): F^m = -F_lc."""
    return -np.asarray(loadcell_force, dtype=float)


class ForceEstimator:
    """Three independent constant-velocity Kalman filters, one per axis of W.

    They run as one filter over the state ``x`` = [F_x, dF_x, F_y, dF_y, F_z, dF_z] (a column)
    with block-diagonal F, Q, H, R and P: the same arithmetic as three separate per-axis filters
    (the blocks never couple).
    """

    def __init__(self, cfg: ForceEstimatorConfig | None = None):
        self.cfg = cfg or ForceEstimatorConfig()
        r2 = self.cfg.measurement_noise**2
        self.x = np.zeros((6, 1))
        self.P = _per_axis(np.diag([r2, self.cfg.initial_rate_std**2]))
        self.R = np.eye(3) * r2
        self.t_last: float | None = None
        self.samples = 0
        self.rejected = 0

    @property
    def ready(self) -> bool:
        """True once at least one sample has been taken in."""
        return self.t_last is not None

    def predict(self, dt: float) -> None:
        """x = F x, P = F P F' + Q over dt seconds (constant force rate)."""
        F = _per_axis(np.array([[1.0, dt], [0.0, 1.0]]))
        Q = _per_axis(q_continuous_white_noise(dt, self.cfg.process_noise))
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def correct(self, z: np.ndarray) -> None:
        """The update with measurement ``z`` (F^m, a 3x1 column), P in the Joseph form."""
        x, P, R = self.x, self.P, self.R
        y = z - H @ x
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        self.x = x + K @ y
        I_KH = _I - K @ H
        self.P = I_KH @ P @ I_KH.T + K @ R @ K.T

    def update(self, t: float, loadcell_force) -> bool:
        """Take in one load-cell sample (force on the ROVER, W, newtons) taken at time t [s].

        Returns False (and counts it in ``rejected``) for a sample older than the last one or
        with non-finite values; those are dropped rather than corrupting the filter.
        """
        z = drone_force_from_loadcell(loadcell_force)
        if z.shape != (3,):
            raise ValueError(f"loadcell_force: expected 3 numbers (N, W frame), got {z.shape}")
        if not (math.isfinite(t) and np.isfinite(z).all()):
            self.rejected += 1
            return False
        if self.t_last is None:
            self.x = np.array([[z[0]], [0.0], [z[1]], [0.0], [z[2]], [0.0]])
        else:
            dt = t - self.t_last
            if dt < 0.0:
                self.rejected += 1
                return False
            if dt > 0.0:
                self.predict(dt)
            self.correct(z.reshape(3, 1))
        self.t_last = t
        self.samples += 1
        return True

    def estimate(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(F^m, dF^m/dt) in W, extrapolated to time t along the model (no state change).

        Before the first sample both are zero (check ``ready``).
        """
        if self.t_last is None:
            return np.zeros(3), np.zeros(3)
        force, rate = self.x[0::2, 0], self.x[1::2, 0]
        if t is not None and t > self.t_last:
            force = force + rate * (t - self.t_last)
        return force.copy(), rate.copy()
