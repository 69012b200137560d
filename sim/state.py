"""The typed snapshot ``World.state()`` returns (a frozen dataclass of plain floats and tuples as
pybullet gives them, world frame ENU, SI units; quaternions x, y, z, w as pybullet). The truth
recorder stacks the ticks' states into arrays; ``np.asarray`` one field for arithmetic."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

from tetherkite.sim.loadcell import LoadCellSample

__all__ = ["BodyState", "LoadCellSample", "WinchState", "WorldState"]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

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


class BodyState(NamedTuple):
    """A rigid body's base (world frame, plain floats): position [m], quaternion (x, y, z, w),
    velocity [m/s] and angular velocity [rad/s]."""

    pos: Vec3
    quat: Quat
    vel: Vec3
    omega: Vec3


@dataclass(frozen=True)
class WorldState:
    """The world after a physics step. The firmware reads the vehicles as ``rover`` and
    ``drone`` (:class:`BodyState`), the truth recorder every field.

    Plain data, not numpy: it is built at every physics step and mostly read at the ticks,
    where the truth stacks a chunk of them into arrays (numpy fields: +6 % of a paper-fuzzy run's
    CPU, measured)."""

    t: float
    rover_pos: Vec3
    rover_quat: Quat
    rover_vel: Vec3
    rover_omega: Vec3
    drone_pos: Vec3
    drone_quat: Quat
    drone_vel: Vec3
    drone_omega: Vec3
    rotor_speeds: tuple[float, float, float, float]
    tension_rover: Vec3  # force the tether exerts on the rover [N]
    tension_drone: Vec3  # force the tether exerts on the drone [N]
    tether_points: tuple[Vec3, ...]  # N + 1 points: rover anchor, link joints, drone attachment
    tether_segment_tension: tuple[float, ...]  # N [N], positive = pulling
    wind_force: Vec3  # wind force on the drone [N]
    loadcell: LoadCellSample | None  # the sample taken in this step, if any
    drone_contact_ground: bool
    #: the winch and the tether's integrity; None without a winch and a breaking_load
    winch: WinchState | None = None

    @cached_property
    def rover(self) -> BodyState:
        return BodyState(self.rover_pos, self.rover_quat, self.rover_vel, self.rover_omega)

    @cached_property
    def drone(self) -> BodyState:
        return BodyState(self.drone_pos, self.drone_quat, self.drone_vel, self.drone_omega)
