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

Each axis is its own two-state filter (the three never couple: F, Q, H, R and P are per axis),
and each sample is one step of the textbook filter on each (filterpy 2.0's ``KalmanFilter`` on the
6-state block-diagonal system computes the same; the tests hold this one to it within 1e-12):

    predict over dt:  x = F x,  P = F P F' + Q,  F = [[1, dt], [0, 1]]
    update with z:    y = z - H x,  S = H P H' + R,  K = P H' / S,  x = x + K y,  P = (I - K H) P

with H = [1, 0], so S and K are scalars and every step a few products of floats. P is kept by
its three distinct entries (symmetric by construction) and K is the optimal gain, so the standard
update P = (I - K H) P is the Joseph form's value (filterpy's) without its extra terms, which only
guard a suboptimal gain or an asymmetric P.

filterpy itself is not imported (it pulls in scipy.stats: a second of every process's start).
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.mission.control_config import ForceEstimatorConfig


def q_continuous_white_noise(dt: float, spectral_density: float) -> tuple[float, float, float]:
    """filterpy's ``Q_continuous_white_noise(dim=2, dt, spectral_density)``, the process noise of
    [F, dF/dt] over dt, as its entries (Q00, Q01, Q11)."""
    q = spectral_density
    return q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt


def drone_force_from_loadcell(loadcell_force) -> np.ndarray:
    """F^m (force on the drone) from the rover's load cell (force on the rover): F^m = -F_lc."""
    return -np.asarray(loadcell_force, dtype=float)


class AxisFilter:
    """One axis' constant-velocity filter: state x = [force, rate], covariance
    P = [[p00, p01], [p01, p11]]."""

    def __init__(self, force: float, p00: float, p11: float):
        self.force, self.rate = force, 0.0
        self.p00, self.p01, self.p11 = p00, 0.0, p11

    def predict(self, dt: float, spectral_density: float) -> None:
        """x = F x, P = F P F' + Q over dt seconds (constant force rate)."""
        q00, q01, q11 = q_continuous_white_noise(dt, spectral_density)
        p00, p01, p11 = self.p00, self.p01, self.p11
        self.force += dt * self.rate
        self.p00 = p00 + dt * (2.0 * p01 + dt * p11) + q00
        self.p01 = p01 + dt * p11 + q01
        self.p11 = p11 + q11

    def correct(self, z: float, r2: float) -> None:
        """The update with the measured force z, of noise variance r2."""
        p00, p01 = self.p00, self.p01
        s = p00 + r2
        k0, k1 = p00 / s, p01 / s
        y = z - self.force
        self.force += k0 * y
        self.rate += k1 * y
        self.p00 = (1.0 - k0) * p00
        self.p01 = (1.0 - k0) * p01
        self.p11 -= k1 * p01


class ForceEstimator:
    """Three independent constant-velocity Kalman filters, one per axis of W (``axes``)."""

    def __init__(self, cfg: ForceEstimatorConfig | None = None):
        self.cfg = cfg or ForceEstimatorConfig()
        self.axes: list[AxisFilter] = []
        self.t_last: float | None = None
        self.samples = 0
        self.rejected = 0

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
        if not (math.isfinite(t) and np.isfinite(z).all()):
            self.rejected += 1
            return False
        cfg = self.cfg
        r2 = cfg.measurement_noise**2
        if self.t_last is None:
            self.axes = [AxisFilter(f, r2, cfg.initial_rate_std**2) for f in z.tolist()]
        else:
            dt = t - self.t_last
            if dt < 0.0:
                self.rejected += 1
                return False
            for axis, f in zip(self.axes, z.tolist(), strict=True):
                if dt > 0.0:
                    axis.predict(dt, cfg.process_noise)
                axis.correct(f, r2)
        self.t_last = t
        self.samples += 1
        return True

    def estimate(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(F^m, dF^m/dt) in W, extrapolated to time t along the model (no state change).

        Before the first sample both are zero (check ``ready``).
        """
        if self.t_last is None:
            return np.zeros(3), np.zeros(3)
        ahead = t - self.t_last if t is not None and t > self.t_last else 0.0
        force = [a.force + a.rate * ahead for a in self.axes]
        return np.array(force), np.array([a.rate for a in self.axes])
