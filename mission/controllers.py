"""The ground-side controllers, each one `step()` per control tick (no sockets, no physics).

Sign convention (README.md, "The control laws, frames and signs";
tests/mission/test_controllers.py proves each step):

* Forces are read in the drone's HEADING frame H: W turned by the drone's yaw psi about Z_W,
  x_H = nose, y_H = left. The drone flies with its nose pointing AWAY from the rover, so that a
  positive paper pitch (thrust towards +X_B, Eq. 3) leans against the tether.
* At equilibrium the tether force on the drone is T^eq = (-T cos a, 0, -T sin a) in H (it pulls
  the drone back towards the rover and down).
* Pitch (Eq. 11, 13): input1 = F_x^m - T_x^eq, input2 = dF_x^m/dt, both in H. The tether pulling
  harder than at equilibrium gives input1 < 0 -> Table 1 gives theta^f < 0 -> the drone leans
  less and drifts towards the rover: negative feedback. A growing pull (input2 < 0) with input1 Z
  gives NM: the drone leans back before the tension error builds (anticipatory damping).
* Yaw (Eq. 12, 14): a positive F_y^m (pull to the left) means the rover lies behind on the left;
  the nose must turn right (negative psi) to point away from it, so the yaw inputs are -F_y^m and
  -dF_y^m/dt (the rover load cell's own y reading, as in the paper's experiment). Table 1 as
  printed then turns the drone so as to reduce |F_y^m|.
* yaw_mode "rate" (the paper's experiment): yaw_rate = psi^f [rad/s]. "angle": psi^d = psi + psi^f.
  Eq. 12 reads psi^d = psi^f; the paper's drone stays near psi = 0, where the two agree, but with
  the forces read in H the output is a heading change relative to the current heading.
* The adaptive controller's conventions (Eq. 17-22, 28-29) are in
  `tetherkite.mission.adaptive`.

The collective thrust is the force of Eq. 7 with the drone's mass (the client normalises it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from tetherkite.common.frames import (
    from_heading,
    paper_rotation,
    to_heading,
    wrap_pi,
)
from tetherkite.mission import adaptive
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.explain import explain
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy
from tetherkite.mission.fuzzy_rules import axis_tables


@dataclass(frozen=True)
class ControlInputs:
    t: float  # s
    force: np.ndarray  # F^m, 3, W: force the tether exerts on the DRONE (filtered)
    force_rate: np.ndarray  # dF^m/dt, 3, W
    drone_pos: np.ndarray
    drone_vel: np.ndarray
    drone_yaw: float  # W, paper yaw (rad, from X_W, counter-clockwise)
    rover_pos: np.ndarray
    rover_vel: np.ndarray  # W
    rover_ref_vel: np.ndarray  # Eq. 20 reference, W
    rover_ref_acc: np.ndarray  # its rate, W
    drone_attitude: np.ndarray | None = None  # measured (phi, theta, psi), paper frame, optional


class AttitudeCommand(NamedTuple):
    """One tick's attitude target and what the controller decided."""

    roll: float  # paper frame, rad
    pitch: float
    yaw: float | None  # rad ("angle" mode) or None
    yaw_rate: float | None  # rad/s, counter-clockwise about Z_W ("rate" mode) or None
    thrust_force: float  # collective, N (Eq. 7 with the drone's mass)
    theta_f: float  # the controller outputs (Eq. 11-14 or 28-29)
    psi_f: float
    in1_pitch: float
    in2_pitch: float
    in1_yaw: float
    in2_yaw: float
    wind_estimate: np.ndarray | None  # physical wind force on the drone, W, N
    explanation: dict[str, dict] | None  # {"pitch": EXPL, "yaw": EXPL} per docs/interfaces.md
    theta_eq: float = 0.0  # the equilibrium pitch used this tick (Eq. 6)


class Controller(Protocol):
    def step(self, inp: ControlInputs, dt: float) -> AttitudeCommand: ...


def equilibrium_pitch(T_eq: float, alpha_eq: float, m: float, g: float) -> float:
    """Eq. 6: theta^eq = atan(T cos a / (T sin a + m g))."""
    return math.atan2(T_eq * math.cos(alpha_eq), T_eq * math.sin(alpha_eq) + m * g)


def equilibrium_thrust(T_eq: float, alpha_eq: float, m: float, g: float) -> float:
    """Eq. 7: F^eq = sqrt((T cos a)^2 + (T sin a + m g)^2)."""
    return math.hypot(T_eq * math.cos(alpha_eq), T_eq * math.sin(alpha_eq) + m * g)


@dataclass(frozen=True)
class TetherEquilibrium:
    """The equilibrium of Eq. 4-8 on an elastic tether of length out ``length`` l [m].

    The force balance (Eq. 4-7: T_eq, alpha_eq, theta_eq, F_eq) does not involve l: a drone can
    hold the same tension at the same angle on any length, so the controllers' T^eq, theta^eq and
    F^eq stay. What follows l is the geometry: the rope's stiffness K(l) = K_ref l_ref / l (EA / l)
    and the drone's expected offset from the rover's anchor, the tether stretched to
    ``reach`` = l + T_eq / K(l) leaning at alpha_eq: (reach cos alpha_eq, reach sin alpha_eq) =
    (``horizontal``, ``vertical``) [m]."""

    length: float
    stiffness: float
    reach: float
    horizontal: float
    vertical: float


def tether_equilibrium(
    length: float, T_eq: float, alpha_eq: float, K_ref: float, l_ref: float
) -> TetherEquilibrium:
    """:class:`TetherEquilibrium` at length ``length`` [m] of a tether whose stiffness is
    ``K_ref`` [N/m] at ``l_ref`` [m] (the paper's 20 N/m at 5 m)."""
    if not (length > 0 and K_ref > 0 and l_ref > 0):
        raise ValueError(f"expected positive length, K_ref, l_ref, got {length}, {K_ref}, {l_ref}")
    k = K_ref * l_ref / length
    reach = length + T_eq / k
    return TetherEquilibrium(
        length, k, reach, reach * math.cos(alpha_eq), reach * math.sin(alpha_eq)
    )


_CHECKED_VECTORS = ("force", "force_rate", "drone_vel", "rover_ref_vel", "rover_ref_acc")


def _check_inputs(inp: ControlInputs, dt: float) -> None:
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt: expected a positive number of seconds, got {dt}")
    for name in _CHECKED_VECTORS:
        v = np.asarray(getattr(inp, name), dtype=float)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise ValueError(f"{name}: expected 3 finite numbers (W frame), got {v!r}")
    if not math.isfinite(inp.drone_yaw):
        raise ValueError(f"drone_yaw: expected a finite angle in rad, got {inp.drone_yaw}")


class _Base:
    def __init__(self, cfg: ControllerConfig, drone_mass: float, g: float):
        if not drone_mass > 0.0:
            raise ValueError(f"drone_mass: expected > 0 kg, got {drone_mass}")
        self.cfg, self.m, self.g = cfg, drone_mass, g
        self.theta_eq = (
            cfg.theta_eq
            if cfg.theta_eq is not None
            else equilibrium_pitch(cfg.T_eq, cfg.alpha_eq, drone_mass, g)
        )
        self.F_eq = equilibrium_thrust(cfg.T_eq, cfg.alpha_eq, drone_mass, g)
        # T^eq as the force ON the drone, heading frame
        self.T_eq_h = np.array(
            [-cfg.T_eq * math.cos(cfg.alpha_eq), 0.0, -cfg.T_eq * math.sin(cfg.alpha_eq)]
        )
        self._last: AttitudeCommand | None = None

    def wind_equilibrium(self, wind_h) -> tuple[float, float, float]:
        """Eq. 4-7 with a wind force: (theta^eq, phi^eq, F^eq) holding T^eq against wind_h (H).

        The thrust must supply A = -T^eq - F_w + m g e_z; with the Z-X-Y rotation of Eq. 3 at
        psi = 0 its direction is (sin theta, -cos theta sin phi, cos theta cos phi).
        """
        w = np.asarray(wind_h, dtype=float)
        a = -self.T_eq_h - w + np.array([0.0, 0.0, self.m * self.g])
        force = float(np.linalg.norm(a))
        theta = math.asin(a[0] / force)
        phi = math.atan2(-a[1], a[2])
        # a configured theta_eq (the experiment's 0.07 rad) shifts the wind-free value
        theta += self.theta_eq - equilibrium_pitch(self.cfg.T_eq, self.cfg.alpha_eq, self.m, self.g)
        lim = self.cfg.max_tilt
        return theta, min(max(phi, -lim), lim), force

    def _yaw(self, psi: float, psi_f: float) -> tuple[float | None, float | None]:
        if self.cfg.yaw_mode == "rate":
            r = self.cfg.max_yaw_rate
            return None, min(max(psi_f, -r), r)
        return wrap_pi(psi + psi_f), None

    def _pitch(self, theta_eq: float, theta_f: float) -> float:
        lim = self.cfg.max_tilt
        return min(max(theta_eq + theta_f, -lim), lim)

    def _thrust_w(self, inp: ControlInputs) -> np.ndarray:
        """Rotor thrust in W: measured attitude if given, else last command (Eq. 2)."""
        if inp.drone_attitude is not None:
            phi, theta, psi = (float(a) for a in inp.drone_attitude)
            force = self._last.thrust_force if self._last is not None else self.F_eq
        elif self._last is not None:
            phi, theta, psi = self._last.roll, self._last.pitch, inp.drone_yaw
            force = self._last.thrust_force
        else:
            phi, theta, psi, force = 0.0, self.theta_eq, inp.drone_yaw, self.F_eq
        return force * paper_rotation(phi, theta, psi)[:, 2]


def _make_wind_estimator(cfg: ControllerConfig, m: float, default: str):
    if (cfg.adaptive.observer or default) == "momentum":
        return adaptive.MomentumWindObserver(cfg.adaptive, m)
    return adaptive.AdaptiveWindEstimator(cfg.adaptive)


class FuzzyController(_Base):
    """§5.1: theta^d = theta^eq + func1(F_x^m - T_x^eq, dF_x^m/dt), psi from func2 (Eq. 11-14).

    With ``wind=True`` ("fuzzy-adaptive", past the paper) the wind estimate corrects the
    equilibrium the fuzzy rules work around: Eq. 4-7 are solved with the estimated wind in the
    force balance, A = -T^eq - F_w_hat + m g e_z (heading frame), giving theta^eq, a roll
    phi^d that puts the lateral thrust against the lateral wind, and the collective |A|. The fuzzy
    inputs stay the tether's (input 1 still measures the tension error against T^eq), so the
    nose keeps pointing away from the rover even when the wind outweighs the tether; turning the
    nose against the sum of tether and wind instead flips it towards the rover once the wind
    exceeds T^eq cos a (1.37 N here), where Table 1's pitch sense no longer holds.
    """

    def __init__(self, cfg: ControllerConfig, drone_mass: float, g: float = 9.81, wind=False):
        super().__init__(cfg, drone_mass, g)
        self.pitch_fz = CompiledFuzzy(axis_tables("pitch", cfg.pitch))
        self.yaw_fz = CompiledFuzzy(axis_tables("yaw", cfg.yaw))
        self.wind = _make_wind_estimator(cfg, drone_mass, "momentum") if wind else None

    def _wind_update(self, inp: ControlInputs, dt: float) -> np.ndarray:
        if isinstance(self.wind, adaptive.MomentumWindObserver):
            a = self._thrust_w(inp) - np.array([0.0, 0.0, self.m * self.g])
            return self.wind.update(inp.drone_vel, a, inp.force, dt)
        s_o = adaptive.velocity_error(inp.drone_vel, inp.rover_ref_vel)
        return self.wind.update(s_o, dt)

    def step(self, inp: ControlInputs, dt: float) -> AttitudeCommand:
        _check_inputs(inp, dt)
        psi = float(inp.drone_yaw)
        f_h = to_heading(inp.force, psi)
        df_h = to_heading(inp.force_rate, psi)
        wind_w = self._wind_update(inp, dt) if self.wind is not None else None
        theta_eq, roll, thrust = self.theta_eq, 0.0, self.F_eq
        if wind_w is not None:
            theta_eq, roll, thrust = self.wind_equilibrium(to_heading(wind_w, psi))
        in1p, in2p = float(f_h[0] - self.T_eq_h[0]), float(df_h[0])
        in1y, in2y = float(-f_h[1]), float(-df_h[1])
        pitch_r = self.pitch_fz.evaluate_full(in1p, in2p)
        yaw_r = self.yaw_fz.evaluate_full(in1y, in2y)
        theta_f, psi_f = pitch_r.output, yaw_r.output
        expl = None
        if self.cfg.explain:
            expl = {
                "pitch": explain(self.pitch_fz, pitch_r, (in1p, in2p)),
                "yaw": explain(self.yaw_fz, yaw_r, (in1y, in2y)),
            }
        yaw, yaw_rate = self._yaw(psi, psi_f)
        cmd = AttitudeCommand(
            roll=roll,
            pitch=self._pitch(theta_eq, theta_f),
            yaw=yaw,
            yaw_rate=yaw_rate,
            thrust_force=thrust,
            theta_f=theta_f,
            psi_f=psi_f,
            in1_pitch=in1p,
            in2_pitch=in2p,
            in1_yaw=in1y,
            in2_yaw=in2y,
            wind_estimate=None if wind_w is None else wind_w.copy(),
            explanation=expl,
            theta_eq=theta_eq,
        )
        self._last = cmd
        return cmd


class AdaptiveController(_Base):
    """§5.2 with §3.2/§4: Eq. 20-22 estimate the wind, Eq. 17 forms u_o, Eq. 28-29 the attitude.

    With ``adaptive.k_t_phi > 0`` (past the paper) it also rolls to apply the lateral share of
    Eq. 17's damping K_o s_o (`tetherkite.mission.adaptive.lateral_damping_roll`). The logged
    inputs are the proportional laws' bracketed terms: in1_pitch = u_x + F_x^m,
    in1_yaw = u_y - F_y^m (heading frame, see `tetherkite.mission.adaptive`); in2_* are the force
    rates.
    """

    def __init__(self, cfg: ControllerConfig, drone_mass: float, g: float = 9.81):
        super().__init__(cfg, drone_mass, g)
        self.a = cfg.adaptive
        self.wind = _make_wind_estimator(cfg, drone_mass, "paper")
        self.drone_acc = adaptive.LowPassDerivative(self.a.accel_filter_tau)
        self.T_eq_tether_h = -self.T_eq_h

    def step(self, inp: ControlInputs, dt: float) -> AttitudeCommand:
        _check_inputs(inp, dt)
        psi = float(inp.drone_yaw)
        s_o = adaptive.velocity_error(inp.drone_vel, inp.rover_ref_vel)
        acc = self.drone_acc.update(inp.drone_vel, dt)
        if isinstance(self.wind, adaptive.MomentumWindObserver):
            a = self._thrust_w(inp) - np.array([0.0, 0.0, self.m * self.g])
            wind_w = self.wind.update(inp.drone_vel, a, inp.force, dt)
        else:
            wind_w = self.wind.update(s_o, dt)
        t_d = adaptive.desired_tension(
            from_heading(self.T_eq_tether_h, psi), self.m, self.a.k_o, inp.rover_ref_acc, acc
        )
        u_w = adaptive.control_input(wind_w, t_d, np.asarray(self.a.K_o), s_o)
        u_h = to_heading(u_w, psi)
        f_h = to_heading(inp.force, psi)
        df_h = to_heading(inp.force_rate, psi)
        theta_f, psi_f = adaptive.proportional_attitude(u_h, f_h, self.a.k_t_theta, self.a.k_t_psi)
        lim = self.cfg.max_tilt
        damping_h = to_heading(np.asarray(self.a.K_o) * s_o, psi)
        roll = min(max(adaptive.lateral_damping_roll(damping_h, self.a.k_t_phi), -lim), lim)
        yaw, yaw_rate = self._yaw(psi, psi_f)
        cmd = AttitudeCommand(
            roll=roll,
            pitch=self._pitch(self.theta_eq, theta_f),
            yaw=yaw,
            yaw_rate=yaw_rate,
            thrust_force=self.F_eq,
            theta_f=theta_f,
            psi_f=psi_f,
            in1_pitch=float(u_h[0] + f_h[0]),
            in2_pitch=float(df_h[0]),
            in1_yaw=float(u_h[1] - f_h[1]),
            in2_yaw=float(-df_h[1]),
            wind_estimate=wind_w.copy(),
            explanation=None,
            theta_eq=self.theta_eq,
        )
        self._last = cmd
        return cmd


def make_controller(cfg: ControllerConfig, drone_mass: float, g: float = 9.81) -> Controller:
    """The controller the config's ``kind`` names."""
    if cfg.kind == "fuzzy":
        return FuzzyController(cfg, drone_mass, g)
    if cfg.kind == "fuzzy-adaptive":
        return FuzzyController(cfg, drone_mass, g, wind=True)
    if cfg.kind == "adaptive":
        return AdaptiveController(cfg, drone_mass, g)
    raise ValueError(f"kind: expected 'fuzzy', 'adaptive' or 'fuzzy-adaptive', got {cfg.kind!r}")
