"""The typed snapshot ``World.state()`` returns (frozen dataclass of numpy arrays, world frame
ENU, SI units; quaternions x, y, z, w as pybullet)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherkite.sim.loadcell import LoadCellSample

__all__ = ["LoadCellSample", "WorldState"]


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
