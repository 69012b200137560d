"""Adaptive wind-force estimation and the proportional controller (§3.2, §4, §5.2), and past it.

Sign conventions (pinned by tests/mission/test_adaptive.py):

* The paper writes the tether force in the drone's dynamics as ``-T`` (Eq. 9, 15), so its T is
  the force the drone exerts on the tether, ``T = -F^m``, and T^d (Eq. 17, 21) is "the tension the
  drone should hold" in that sense: at equilibrium, in the heading frame H,
  ``T^d = (T_eq cos a_eq, 0, T_eq sin a_eq)``.
* In Eq. 23 the wind enters the drone's error dynamics as ``-F_w``, i.e. the paper's F_w is the
  force the drone must ADD to cancel the wind. Here ``F_w_hat`` is the PHYSICAL wind force on the
  drone (what the logs and the Fig. 9 plot show: +6 N for a 6 N wind along X_W), so the paper's
  quantity is ``-F_w_hat``: Eq. 17 reads ``u_o = -F_w_hat + T^d - K_o s_o`` and Eq. 22 reads
  ``dF_w_hat/dt = +Gamma s_o``.
* s_o (Eq. 18) uses the drone's reference velocity = the rover's reference velocity (Eq. 20,
  ``common/rover_law.py``): the drone is to move with the rover; the rotational part is left to
  the attitude loop.
* Eq. 28 in H: ``theta^f = k_t_theta (u_x + F_x^m)``. With the equilibrium T^d this is
  k_t_theta times the fuzzy pitch input 1 (F_x^m - T_x^eq): pulled harder -> lean back.
* Eq. 29 in H with the load-cell sense of the force (the paper's experiment measured on the
  rover, F^lc = -F^m): ``psi^f = k_t_psi (u_y + F_y^lc) = k_t_psi (u_y - F_y^m)``. Read with
  F^m on the drone, Eq. 29 would turn the nose towards the rover (its only stable heading for
  that sign), after which a positive pitch flies the drone at the rover; with F^lc the nose
  settles pointing away from the rover and the wind term turns the thrust against the wind.
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.mission.control_config import AdaptiveConfig


def velocity_error(drone_vel, drone_ref_vel) -> np.ndarray:
    """Eq. 18 (linear part): s_o = dr_o/dt - dr_or/dt."""
    return np.asarray(drone_vel, dtype=float) - np.asarray(drone_ref_vel, dtype=float)


def desired_tension(T_eq_vec, m: float, k_o: float, rover_ref_acc, drone_acc) -> np.ndarray:
    """Eq. 21 around the equilibrium: T^d = T^eq + m k_o (d2r_ir/dt2 - d2r_o/dt2).

    The paper writes only the second term; §6.1 sets T^d = T^eq = 4 N, so the equilibrium is kept
    as the constant part (without it the drone would hold no tension at rest).
    """
    diff = np.asarray(rover_ref_acc, dtype=float) - np.asarray(drone_acc, dtype=float)
    return np.asarray(T_eq_vec, dtype=float) + m * k_o * diff


def control_input(F_w_hat, T_d, K_o, s_o) -> np.ndarray:
    """Eq. 17 with the physical wind estimate: u_o = -F_w_hat + T^d - K_o s_o."""
    return -np.asarray(F_w_hat) + np.asarray(T_d) - np.asarray(K_o) * np.asarray(s_o)


def lateral_damping_roll(damping_h, k_t_phi: float) -> float:
    """Past the paper: phi^f = k_t_phi (K_o s_o)_y, the lateral share of Eq. 17's damping as roll.

    ``damping_h`` is K_o s_o in the heading frame H. The Z-X-Y rotation of Eq. 3 puts a lateral
    thrust -F sin(phi) along y_H, so with k_t_phi = 1 / F^eq the roll applies the lateral force
    -(K_o s_o)_y that Eq. 17 asks for. Eq. 29 alone cannot: it sets a yaw RATE, and with the
    thrust leaning back against a wind that outweighs the tether (the paper's 6 N) the heading
    loop gives the lateral tether pendulum no damping at all (its swing grows; docs/wind.md).
    Only the damping is rolled in: the equilibrium stays the paper's (the tether carries the
    lateral wind, Eq. 29 holds the heading), so the law changes no steady state. 0 disables it.
    """
    return k_t_phi * float(damping_h[1])


def proportional_attitude(u_h, force_h, k_t_theta: float, k_t_psi: float) -> tuple[float, float]:
    """Eq. 28-29 in the heading frame H: (theta^f, psi^f).

    theta^f = k_t_theta (u_x + F_x^m); psi^f = k_t_psi (u_y - F_y^m) (load-cell sense, see the
    module docstring).
    """
    theta_f = k_t_theta * (float(u_h[0]) + float(force_h[0]))
    psi_f = k_t_psi * (float(u_h[1]) - float(force_h[1]))
    return theta_f, psi_f


class AdaptiveWindEstimator:
    """Eq. 22, dF_w_hat/dt = Gamma s_o, with optional leakage (past the paper).

    With leakage sigma > 0 the law is dF_w_hat/dt = Gamma s_o - sigma F_w_hat (sigma-modification):
    the estimate forgets at rate sigma, which bounds it under a time-varying wind and lets it fall
    back when a gust has passed, at the price of a bias sigma/Gamma under a constant wind.
    """

    def __init__(self, cfg: AdaptiveConfig):
        self.gamma = np.asarray(cfg.Gamma, dtype=float)
        self.leakage = cfg.leakage
        self.limit = cfg.estimate_limit
        self.F_w_hat = np.zeros(3)

    def update(self, s_o, dt: float) -> np.ndarray:
        if dt <= 0.0:
            raise ValueError(f"dt: expected > 0 s, got {dt}")
        # exact decay of the leakage term over dt keeps large sigma dt stable
        decay = math.exp(-self.leakage * dt)
        self.F_w_hat = decay * self.F_w_hat + self.gamma * np.asarray(s_o, dtype=float) * dt
        self.F_w_hat = np.clip(self.F_w_hat, -self.limit, self.limit)
        return self.F_w_hat.copy()


class MomentumWindObserver:
    """Past the paper: the wind from the drone's horizontal momentum balance.

    m dv/dt = A + F^m + F_w (A = rotor thrust in W, F^m = tether force on the drone), so with
    p' = A + F^m + F_w_hat and F_w_hat = L (m v - p) the estimate obeys
    dF_w_hat/dt = L (F_w - F_w_hat): a first-order tracker of the true wind of bandwidth L that
    needs no differentiated velocity. Horizontal axes only (the vertical axis has no controller,
    as Gamma_z = 0 in the paper).
    """

    def __init__(self, cfg: AdaptiveConfig, mass: float):
        self.L = cfg.observer_bandwidth
        self.m = mass
        self.limit = cfg.estimate_limit
        self.p: np.ndarray | None = None
        self.F_w_hat = np.zeros(3)

    def update(self, drone_vel, thrust_w, force_w, dt: float) -> np.ndarray:
        v = np.asarray(drone_vel, dtype=float)
        if self.p is None:
            self.p = self.m * v
        if dt <= 0.0:
            raise ValueError(f"dt: expected > 0 s, got {dt}")
        self.p = self.p + dt * (np.asarray(thrust_w) + np.asarray(force_w) + self.F_w_hat)
        est = self.L * (self.m * v - self.p)
        est[2] = 0.0
        self.F_w_hat = np.clip(est, -self.limit, self.limit)
        return self.F_w_hat.copy()


class LowPassDerivative:
    """Filtered derivative of a sampled vector (first-order low-pass of time constant tau)."""

    def __init__(self, tau: float):
        self.tau = tau
        self.prev: np.ndarray | None = None
        self.value = np.zeros(3)

    def update(self, x, dt: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.prev is not None and dt > 0.0:
            raw = (x - self.prev) / dt
            a = dt / (self.tau + dt)
            self.value = self.value + a * (raw - self.value)
        self.prev = x
        return self.value.copy()
