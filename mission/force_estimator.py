"""Kalman estimate of the tether force on the drone, F^m, and its rate dF^m/dt (issue 4, item 2).

The load cell sits on the rover (the paper's experiment, §6.2): it measures the force the tether
exerts on the ROVER. For a mass-less tether that is the opposite of the force on the drone, so

    F^m = -(load-cell force)

and this module is the one place where that sign is applied. Everything downstream (the
controllers, the logs' ``fm_*`` columns) sees F^m, the force on the drone, in the paper's frame W.

Model, per axis (filterpy ``KalmanFilter``, state [F, dF/dt]): constant velocity of the force
driven by white force-acceleration of spectral density q, measurement F + noise of std r. Samples
carry their own times (the load cell runs at its own rate, 10-80 Hz for HX711-class boards), so
each update predicts over the actual interval since the previous sample.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from mission.control_config import ForceEstimatorConfig


def drone_force_from_loadcell(loadcell_force) -> np.ndarray:
    """F^m (force on the drone) from the rover's load cell (force on the rover): F^m = -F_lc."""
    return -np.asarray(loadcell_force, dtype=float)


class ForceEstimator:
    """Three independent constant-velocity Kalman filters, one per axis of W."""

    def __init__(self, cfg: ForceEstimatorConfig | None = None):
        self.cfg = cfg or ForceEstimatorConfig()
        self._filters = [self._make_filter() for _ in range(3)]
        self.t_last: float | None = None
        self.samples = 0
        self.rejected = 0

    def _make_filter(self) -> KalmanFilter:
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.H = np.array([[1.0, 0.0]])
        kf.R = np.array([[self.cfg.measurement_noise**2]])
        kf.P = np.diag([self.cfg.measurement_noise**2, self.cfg.initial_rate_std**2])
        return kf

    @property
    def ready(self) -> bool:
        """True once at least one sample has been taken in."""
        return self.t_last is not None

    def update(self, t: float, loadcell_force) -> bool:
        """Take in one load-cell sample (force on the ROVER, W, newtons) taken at time t [s].

        Returns False (and counts it in ``rejected``) for a sample older than the last one or
        with non-finite values; those are dropped rather than corrupting the filter.
        """
        z = drone_force_from_loadcell(loadcell_force)
        if z.shape != (3,):
            raise ValueError(f"loadcell_force: expected 3 numbers (N, W frame), got {z.shape}")
        if not (math.isfinite(t) and np.all(np.isfinite(z))):
            self.rejected += 1
            return False
        if self.t_last is None:
            for kf, zi in zip(self._filters, z, strict=True):
                kf.x = np.array([[zi], [0.0]])
            self.t_last = t
            self.samples += 1
            return True
        dt = t - self.t_last
        if dt < 0.0:
            self.rejected += 1
            return False
        if dt > 0.0:
            f = np.array([[1.0, dt], [0.0, 1.0]])
            q = Q_continuous_white_noise(dim=2, dt=dt, spectral_density=self.cfg.process_noise)
            for kf in self._filters:
                kf.predict(F=f, Q=q)
        for kf, zi in zip(self._filters, z, strict=True):
            kf.update(np.array([[zi]]))
        self.t_last = t
        self.samples += 1
        return True

    def estimate(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(F^m, dF^m/dt) in W, extrapolated to time t along the model (no state change).

        Before the first sample both are zero (check ``ready``).
        """
        force = np.array([kf.x[0, 0] for kf in self._filters])
        rate = np.array([kf.x[1, 0] for kf in self._filters])
        if self.t_last is None:
            return np.zeros(3), np.zeros(3)
        if t is not None and t > self.t_last:
            force = force + rate * (t - self.t_last)
        return force, rate

    def rate_std(self) -> np.ndarray:
        """Standard deviation of the rate estimate per axis, N/s."""
        return np.array([math.sqrt(kf.P[1, 1]) for kf in self._filters])
