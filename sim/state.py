"""The typed snapshot ``World.state()`` returns (frozen dataclass of numpy arrays, world frame
ENU, SI units; quaternions x, y, z, w as pybullet)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherkite.sim.loadcell import LoadCellSample

__all__ = ["LoadCellSample", "StepView", "WinchState", "WorldState"]

#: ``WinchState.break_end``: where the tether parted
BREAK_NONE, BREAK_ROVER_END, BREAK_DRONE_END = 0, 1, 2


@dataclass(frozen=True)
class WinchState:
    """The winch and the tether's integrity (``tetherkite.sim.winch``).

    ``length``: the unstretched length out l [m] (``tether.length`` without a winch);
    ``speed``: its rate [m/s], + paying out (the motor's, or faster while the line back-drives
    the drum or runs off a relaxed one); ``relaxed``: the drum free-spools; ``broken``: the
    tether has parted, at ``break_t`` [s] (NaN until then) at ``break_end``: 0 none, 1 the rover
    end, 2 the drone end. It parts at the rover end (1): the line leaves the drum over its rim
    and its termination there, the bend and knot where a rope under load is weakest, and the
    element that carries the paper's elasticity and the load cell are at that end; the chain
    stays pinned to the drone and hangs from it, and the load cell's input is zero.
    """

    length: float
    speed: float
    relaxed: bool
    broken: bool
    break_t: float
    break_end: int


@dataclass(frozen=True)
class WorldState:
    t: float
    rover_pos: np.ndarray
    rover_quat: np.ndarray
    rover_vel: np.ndarray
    rover_omega: np.ndarray
    drone_pos: np.ndarray
    drone_quat: np.ndarray
    drone_vel: np.ndarray
    drone_omega: np.ndarray
    rotor_speeds: np.ndarray
    tension_rover: np.ndarray  # force the tether exerts on the rover [N]
    tension_drone: np.ndarray  # force the tether exerts on the drone [N]
    tether_points: np.ndarray  # (N + 1, 3): rover anchor, link joints, drone attachment
    tether_segment_tension: np.ndarray  # (N,) [N], positive = pulling
    wind_force: np.ndarray  # wind force on the drone [N]
    loadcell: LoadCellSample | None  # the sample taken in this step, if any
    drone_contact_ground: bool
    #: the winch and the tether's integrity; None without a winch and a breaking_load
    winch: WinchState | None = None

    @property
    def vehicles(self) -> tuple:
        """(rover pos, quat, vel, omega, drone pos, quat, vel, omega) as float sequences: what
        ``StepView.vehicles`` holds, for code that reads either."""
        return (
            self.rover_pos.tolist(), self.rover_quat.tolist(), self.rover_vel.tolist(),
            self.rover_omega.tolist(), self.drone_pos.tolist(), self.drone_quat.tolist(),
            self.drone_vel.tolist(), self.drone_omega.tolist(),
        )  # fmt: skip


_FIELDS = frozenset(WorldState.__dataclass_fields__)


class StepView:
    """The world after one physics step, as the firmware reads it at every step (240 Hz): the
    vehicles' poses and velocities as pybullet's float tuples (``vehicles``, ordered as
    ``WorldState.vehicles``), ``t``, the step's ``loadcell`` sample, ``winch`` and
    ``drone_contact_ground``, all taken at the step. Any other ``WorldState`` field is read from
    ``full()``: the WorldState ``World.state()`` gives for that step (the same object), built
    the first time it is asked for, from what the step left (so still exact after later steps).
    Building it costs more than the step's Python around pybullet; the firmware needs it at the
    control ticks and at the telemetry streams' rates, not at every step.
    """

    __slots__ = ("t", "vehicles", "loadcell", "winch", "drone_contact_ground", "_parts", "_full")

    def __init__(self, t, vehicles, loadcell, winch, drone_contact_ground, parts, build):
        self.t = t
        self.vehicles = vehicles
        self.loadcell = loadcell
        self.winch = winch
        self.drone_contact_ground = drone_contact_ground
        self._parts = (parts, build)
        self._full: WorldState | None = None

    def full(self) -> WorldState:
        """The step's WorldState (built once)."""
        full = self._full
        if full is None:
            parts, build = self._parts
            full = self._full = build(self, parts)
        return full

    def __getattr__(self, name: str):
        # only for names that are not slots: the WorldState fields beyond the step's own
        if name in _FIELDS:
            return getattr(self.full(), name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
