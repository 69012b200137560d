"""Shared helpers of the sim tests: hold the drone's attitude or pose as a test rig would."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

T_EQ, ALPHA_EQ, G = 4.0, math.radians(70.0), 9.81


def hold_attitude(world, quat) -> None:
    """Keep the drone at a fixed attitude (angular velocity zeroed), free to translate."""
    cid, d = world.cid, world.drone_id
    pos, _ = p.getBasePositionAndOrientation(d, physicsClientId=cid)
    vel, _ = p.getBaseVelocity(d, physicsClientId=cid)
    p.resetBasePositionAndOrientation(d, pos, quat, physicsClientId=cid)
    p.resetBaseVelocity(d, vel, [0, 0, 0], physicsClientId=cid)
    world.resync()  # the World keeps the bodies' state read after a step: it moved


def move_drone(world, pos, vel=(0.0, 0.0, 0.0), quat=(0, 0, 0, 1)) -> None:
    """Place the drone kinematically (a test rig's arm), level."""
    cid, d = world.cid, world.drone_id
    p.resetBasePositionAndOrientation(d, list(pos), list(quat), physicsClientId=cid)
    p.resetBaseVelocity(d, list(vel), [0, 0, 0], physicsClientId=cid)
    world.resync()


def tether_span(state, attach_z: float) -> np.ndarray:
    """Vector from the rover's anchor to the drone's attachment (drone held level)."""
    return state.drone_pos + np.array([0.0, 0.0, attach_z]) - state.tether_points[0]


def naive_due(intervals, next_due, now):
    """The telemetry stream rule of autopilot/streams.py without its early-out: every stream due
    at ``now`` (names in table order), each one's next due time the next multiple of its
    interval (``next_due`` updated)."""
    out = []
    for name, iv in intervals.items():
        if iv is None or now + 1e-9 < next_due[name]:
            continue
        out.append(name)
        next_due[name] = (math.floor((now + 1e-9) / iv) + 1) * iv
    return out
