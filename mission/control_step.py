"""One control tick of the force loop, as plain code: telemetry in, setpoints and explanation out.

No sockets, no files, no clocks: ``ControlStep.step`` takes what the vehicles last reported (in
MAVLink's frames: NED positions, FRD attitude) and returns the drone's attitude target and thrust,
the rover's reference velocity (Eq. 20) and the controller's decision with its explanation. The
Kalman-filtered tether force (``ForceEstimator``) is fed the load-cell samples as they arrive.

The force loop runs from the first tick its inputs are all there, not only once the rover's path
has started: a drone whose OFFBOARD is accepted before the rover's must already get the
tether-holding attitude and thrust, not a level hover that lets it sink.

The tether's length out l is the one the rover's WINCH_STATUS last reported (the configured
length before that, or without a winch); the equilibrium geometry follows it
(:func:`tetherkite.mission.controllers.tether_equilibrium`, Eq. 4-8 with K(l) = K_ref l_ref / l).
Once the tether has parted the force loop stops: the setpoint is level at the hover collective,
which the drone ignores once its landing (asked by ``tetherkite.mission.vehicles``) is engaged,
and which keeps it from climbing at the tethered collective meanwhile.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tetherkite.common import frames
from tetherkite.mission.config import MissionConfig
from tetherkite.mission.controllers import (
    AttitudeCommand,
    ControlInputs,
    TetherEquilibrium,
    make_controller,
    tether_equilibrium,
)
from tetherkite.mission.force_estimator import ForceEstimator
from tetherkite.mission.path import PathPoint, desired, reference_velocity
from tetherkite.mission.telemetry import LoadCellSample, VehicleState


def world_vector(xyz: tuple[float, float, float]) -> np.ndarray:
    """A NED telemetry vector (``VehicleState.pos_xyz``, ``vel_xyz``) in the paper's frame W;
    NaN until the vehicle has reported it."""
    if all(math.isfinite(c) for c in xyz):
        return frames.ned_to_enu(xyz)
    return np.full(3, np.nan)


def _finite(v: np.ndarray) -> bool:
    return bool(np.isfinite(v).all())


def paper_attitude(st: VehicleState) -> tuple[float, float, float]:
    """The vehicle's (φ, θ, ψ) of Eq. 3 from its MAVLink roll, pitch, yaw; NaN until reported."""
    if not all(math.isfinite(a) for a in (st.roll, st.pitch, st.yaw)):
        return (math.nan, math.nan, math.nan)
    return frames.attitude_paper_from_mavlink(st.roll, st.pitch, st.yaw)


class StepOutput(NamedTuple):
    """What one tick decided: the setpoints to send and everything the run log records."""

    inputs: ControlInputs
    cmd: AttitudeCommand | None  # None: the force loop is not running yet
    attitude: tuple[float, float, float]  # (φ, θ, ψ) target, rad
    yaw_rate: float | None  # rad/s about Z_W, or None (yaw angle commanded)
    thrust: float  # 0..1 of the drone's maximum collective
    point: PathPoint | None  # the rover's path point, once the path runs
    ref_vel: np.ndarray  # rover reference velocity in the plane, W, m/s
    rover_yaw: float
    equilibrium: TetherEquilibrium | None = None  # Eq. 4-8 at the tether's length out
    tether_parted: bool = False  # the rover reported the tether parted: no force loop


class ControlStep:
    """The controller of the paper (fuzzy, adaptive or both), the force estimate and the path."""

    def __init__(self, cfg: MissionConfig):
        self.cfg = cfg
        self.controller = make_controller(cfg.controller, cfg.drone_mass, cfg.gravity)
        self.estimator = ForceEstimator(cfg.controller.estimator)
        self._last_ref_vel = np.zeros(2)
        self._last_cmd: AttitudeCommand | None = None
        self.equilibrium = self._equilibrium(cfg.initial_tether_length)

    def _equilibrium(self, length: float) -> TetherEquilibrium:
        c = self.cfg
        k = c.controller
        return tether_equilibrium(length, k.T_eq, k.alpha_eq, c.tether_stiffness, c.tether_length)

    def follow_length(self, length: float) -> TetherEquilibrium:
        """The equilibrium at the tether's length out ``length`` [m] (a WINCH_STATUS's)."""
        if math.isfinite(length) and length > 0 and length != self.equilibrium.length:
            self.equilibrium = self._equilibrium(length)
        return self.equilibrium

    def absorb(self, samples: list[LoadCellSample]) -> None:
        """Feed the rover's load-cell samples (force on the rover, NED) to the Kalman filter."""
        for sample in samples:
            self.estimator.update(sample.t, frames.ned_to_enu(sample.force_xyz))

    def step(
        self,
        t: float,
        drone: VehicleState,
        rover: VehicleState,
        started: bool,
        path_t: float | None,
        fresh: bool,
        winch=None,
    ) -> StepOutput:
        """One tick at vehicle time ``t``.

        ``started``: the vehicles have been asked for control (past the first tick); ``path_t``:
        seconds since the rover's path started, or None before; ``fresh``: telemetry is recent
        (when it is not, the last command is held rather than guessed); ``winch``: the rover's
        ``tetherkite.mission.vehicles.WinchTelemetry`` (None: no winch)."""
        cfg = self.cfg
        parted = winch is not None and winch.parted
        if winch is not None:
            self.follow_length(winch.length)
        dt = 1.0 / cfg.control_hz
        force, force_rate = self.estimator.estimate(t)
        drone_pos, drone_vel = world_vector(drone.pos_xyz), world_vector(drone.vel_xyz)
        rover_pos, rover_vel = world_vector(rover.pos_xyz), world_vector(rover.vel_xyz)
        roll, pitch, yaw = paper_attitude(drone)
        rover_yaw = paper_attitude(rover)[2]

        if path_t is not None and _finite(rover_pos):
            point = desired(cfg.path, path_t - cfg.path.start_delay)
            ref_vel = reference_velocity(cfg.path, point, rover_pos)
        else:
            point, ref_vel = None, np.zeros(2)
        ref_acc = (ref_vel - self._last_ref_vel) / dt
        self._last_ref_vel = ref_vel

        inputs = ControlInputs(
            t=t,
            force=force,
            force_rate=force_rate,
            drone_pos=drone_pos,
            drone_vel=drone_vel,
            drone_yaw=yaw,
            rover_pos=rover_pos,
            rover_vel=rover_vel,
            rover_ref_vel=np.append(ref_vel, 0.0),
            rover_ref_acc=np.append(ref_acc, 0.0),
            drone_attitude=np.array([roll, pitch, yaw]) if math.isfinite(yaw) else None,
        )
        # PX4's thrust setpoint is linear in the collective: F = thrust * F_max, and the vehicle
        # reports MPC_THR_HOVER = m g / F_max.
        hover = drone.params.get("MPC_THR_HOVER", math.nan)
        max_thrust = cfg.drone_mass * cfg.gravity / hover if hover > 0 else math.nan
        ready = (
            started
            and self.estimator.ready
            and math.isfinite(max_thrust)
            and _finite(drone_pos)
            and _finite(drone_vel)
            and math.isfinite(yaw)
            and fresh
            and not parted
        )
        cmd = self.controller.step(inputs, dt) if ready else None
        if cmd is None and self._last_cmd is not None and not fresh and not parted:
            cmd = self._last_cmd  # blind for a moment: keep the last command, do not guess
        self._last_cmd = cmd
        if cmd is None:
            # Before OFFBOARD the setpoint is only streamed (the drone is in LOITER): level, its
            # own heading, hover thrust.
            att = (0.0, 0.0, yaw if math.isfinite(yaw) else 0.0)
            yaw_rate = None
            thrust = hover if math.isfinite(hover) else 0.5
        else:
            att = (cmd.roll, cmd.pitch, cmd.yaw if cmd.yaw is not None else yaw)
            yaw_rate = cmd.yaw_rate
            thrust = min(1.0, max(0.0, cmd.thrust_force / max_thrust))
        return StepOutput(
            inputs, cmd, att, yaw_rate, thrust, point, ref_vel, rover_yaw, self.equilibrium, parted
        )
