"""``World``: the PyBullet world of the tethered drone (DIRECT mode, fixed step, deterministic).

A ground plane; the rover (``assets/rover.urdf``, differential drive, torque-limited velocity
motors); the quadrotor (``assets/quadrotor.urdf`` or ``crazyflie.urdf``), driven by four rotor
speeds; the elastic tether between them (``sim.tether``); wind on the drone (``sim.wind``); the
rover's load cell (``sim.loadcell``). ``step()`` advances 1 / physics_hz s with the commands last
set; ``state()`` returns a ``WorldState``. Frames: world ENU (Z up), bodies FLU.

Rotors (paper Eq. 10, "+" layout, ``rotor_positions``): thrust f_i = k_f w_i^2 along +Z_B at rotor
i, applied in LINK_FRAME (the drone's inertial frame is its link frame, so body coordinates);
the summed yaw moment k_m (w_0^2 - w_1^2 + w_2^2 - w_3^2) about +Z_B is rotated to the world
frame here and applied with WORLD_FRAME (pybullet's LINK_FRAME external torque on a base is
not reliable across versions). Optional first-order rotor lag (``rotor_time_constant``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pybullet as p

from sim.loadcell import LoadCell, LoadCellSample
from sim.params import WorldParams, parse_world_params
from sim.state import WorldState
from sim.tether import GROUP_CHAIN, GROUP_WORLD, Tether
from sim.vehicles import DRONE_URDF, ROVER_URDF, asset_path, rover_properties, urdf_mass
from sim.wind import WindField, drag_force

LEFT_WHEEL, RIGHT_WHEEL = 0, 1  # joint indices in rover.urdf


def rotor_positions(arm: float) -> np.ndarray:
    """Body-frame (FLU) positions of rotors 0..3 = the paper's 1..4: front, left, back, right."""
    return np.array([[arm, 0, 0], [0, arm, 0], [-arm, 0, 0], [0, -arm, 0]], dtype=float)


#: Sign of each rotor's drag torque about +Z_B: rotors 0 and 2 spin clockwise seen from above.
ROTOR_YAW_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


def _rot(q) -> np.ndarray:
    return np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)


class World:
    """The physics world. ``World(WorldParams(...))`` or ``World({...})`` (validated first:
    bad input raises ``sim.params.ParamsError`` before anything is simulated)."""

    def __init__(self, params: WorldParams | Mapping[str, Any] | None = None):
        self.params = parse_world_params(params if params is not None else WorldParams())
        prm = self.params
        self.dt = 1.0 / prm.physics_hz
        self.step_count = 0
        self.drone_consts = prm.drone.resolved()
        dc = self.drone_consts
        self.k_f, self.k_m = dc["k_f"], dc["k_m"]
        self.max_rotor_speed = dc["max_rotor_speed"]
        self.rotor_pos = rotor_positions(dc["arm_length"])
        self._rotor_pos = [tuple(float(c) for c in r) for r in self.rotor_pos]
        self.cid = p.connect(p.DIRECT)
        try:
            self._build()
        except Exception:
            p.disconnect(physicsClientId=self.cid)
            raise

    # -- construction ---------------------------------------------------------------------
    def _build(self) -> None:
        prm, cid = self.params, self.cid
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -prm.gravity, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.dt,
            numSolverIterations=prm.tether.solver_iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        self.ground_id = p.createMultiBody(0, plane, physicsClientId=cid)
        p.setCollisionFilterGroupMask(
            self.ground_id, -1, GROUP_WORLD, GROUP_WORLD | GROUP_CHAIN, physicsClientId=cid
        )

        # rover: scale every link's mass and inertia to RoverParams.mass
        rp = rover_properties()
        x, y, yaw = prm.rover_start
        self.rover_id = p.loadURDF(
            str(asset_path(ROVER_URDF)),
            [x, y, rp["wheel_radius"]],
            p.getQuaternionFromEuler([0, 0, yaw]),
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
        scale = prm.rover.mass / urdf_mass(ROVER_URDF)
        for link in range(-1, p.getNumJoints(self.rover_id, physicsClientId=cid)):
            info = p.getDynamicsInfo(self.rover_id, link, physicsClientId=cid)
            # mass and damping in separate calls: pybullet 3.2.7 writes a child link's mass
            # onto the base when linearDamping comes in the same changeDynamics call
            p.changeDynamics(
                self.rover_id, link, mass=info[0] * scale,
                localInertiaDiagonal=[v * scale for v in info[2]], physicsClientId=cid,
            )  # fmt: skip
            p.setCollisionFilterGroupMask(
                self.rover_id, link, GROUP_WORLD, GROUP_WORLD, physicsClientId=cid
            )
        p.changeDynamics(
            self.rover_id, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid
        )
        for wheel in (LEFT_WHEEL, RIGHT_WHEEL):
            p.changeDynamics(
                self.rover_id, wheel, lateralFriction=prm.rover.wheel_friction,
                physicsClientId=cid,
            )  # fmt: skip
        p.changeDynamics(
            self.rover_id, 2, lateralFriction=prm.rover.caster_friction, rollingFriction=0.0,
            spinningFriction=0.0, physicsClientId=cid,
        )  # fmt: skip
        self.anchor_local = np.array([rp["anchor_x"], rp["anchor_y"], rp["anchor_z"]])
        self.wheel_radius = rp["wheel_radius"]
        self.wheel_separation = rp["wheel_separation"]
        self._wheel_targets = (0.0, 0.0)
        self._brake = False
        self._apply_wheels()

        # drone: one rigid body (maximal coordinates, as the tether's links)
        dc = self.drone_consts
        urdf = DRONE_URDF[prm.drone.variant]
        start = np.array(prm.resolved_drone_start(), dtype=float)
        self.drone_id = p.loadURDF(
            str(asset_path(urdf)),
            start.tolist(),
            [0, 0, 0, 1],
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            useMaximalCoordinates=True,
            physicsClientId=cid,
        )
        info = p.getDynamicsInfo(self.drone_id, -1, physicsClientId=cid)
        mscale = dc["mass"] / info[0]
        p.changeDynamics(
            self.drone_id, -1, mass=dc["mass"],
            localInertiaDiagonal=[v * mscale for v in info[2]],
            linearDamping=0.0, angularDamping=0.0, physicsClientId=cid,
        )  # fmt: skip
        p.setCollisionFilterGroupMask(
            self.drone_id, -1, GROUP_WORLD, GROUP_WORLD, physicsClientId=cid
        )
        self.drone_mass = dc["mass"]
        self.drone_attach_local = np.array([0.0, 0.0, dc["tether_attach_z"]])

        anchor = np.array(self.rover_anchor()[0])
        self.tether = Tether(
            cid, prm.tether, self.dt, prm.gravity, anchor, self.drone_id,
            start + self.drone_attach_local, self.drone_attach_local, self.drone_mass,
            self.ground_id,
        )  # fmt: skip

        # the chain touches the ground only: pair filters too, since the group mask does not
        # hold for the maximal-coordinate drone
        for link in self.tether.links:
            p.setCollisionFilterPair(link, self.drone_id, -1, -1, 0, physicsClientId=cid)
            for j in range(-1, p.getNumJoints(self.rover_id, physicsClientId=cid)):
                p.setCollisionFilterPair(link, self.rover_id, -1, j, 0, physicsClientId=cid)

        seeds = np.random.SeedSequence(prm.seed).spawn(2)
        self.wind = WindField(prm.wind, self.dt, seeds[0])
        self.loadcell = LoadCell(prm.loadcell, np.random.default_rng(seeds[1]))
        self.rotor_cmd = np.zeros(4)
        self.rotor_speeds = np.zeros(4)
        self.wind_force = np.zeros(3)
        self._sample: LoadCellSample | None = None
        self._state: WorldState | None = None

    # -- commands -------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Sim time [s] (an integer count of steps times dt: no drift)."""
        return self.step_count * self.dt

    def set_rotor_speeds(self, speeds) -> None:
        """Rotor speed commands [rad/s], order = rotors 0..3; clipped to 0..max_rotor_speed."""
        w = np.asarray(speeds, dtype=float).reshape(4)
        if not np.all(np.isfinite(w)):
            raise ValueError(f"rotor speeds: expected 4 finite numbers [rad/s], got {w}")
        self.rotor_cmd = np.clip(w, 0.0, self.max_rotor_speed)

    def set_wheel_speeds(self, left: float, right: float) -> None:
        """Wheel joint speed targets [rad/s] (positive drives forward); releases the brake."""
        if not (math.isfinite(left) and math.isfinite(right)):
            raise ValueError(f"wheel speeds: expected finite rad/s, got {left}, {right}")
        self._wheel_targets = (float(left), float(right))
        self._brake = False
        self._apply_wheels()

    def set_rover_brake(self, on: bool) -> None:
        """Brake: hold both wheels at zero speed with ``brake_torque``."""
        self._brake = bool(on)
        self._apply_wheels()

    def _apply_wheels(self) -> None:
        rp = self.params.rover
        for joint, target in zip((LEFT_WHEEL, RIGHT_WHEEL), self._wheel_targets, strict=True):
            p.setJointMotorControl2(
                self.rover_id, joint, p.VELOCITY_CONTROL,
                targetVelocity=0.0 if self._brake else target,
                force=rp.brake_torque if self._brake else rp.max_wheel_torque,
                physicsClientId=self.cid,
            )  # fmt: skip

    # -- stepping -------------------------------------------------------------------------
    def rover_anchor(self) -> tuple[tuple, tuple]:
        """World position and velocity of the tether anchor on the rover (plain tuples)."""
        cid = self.cid
        (x, y, z), q = p.getBasePositionAndOrientation(self.rover_id, physicsClientId=cid)
        (vx, vy, vz), (wx, wy, wz) = p.getBaseVelocity(self.rover_id, physicsClientId=cid)
        m = p.getMatrixFromQuaternion(q)
        a = self.anchor_local
        rx = m[0] * a[0] + m[1] * a[1] + m[2] * a[2]
        ry = m[3] * a[0] + m[4] * a[1] + m[5] * a[2]
        rz = m[6] * a[0] + m[7] * a[1] + m[8] * a[2]
        return (
            (x + rx, y + ry, z + rz),
            (vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx),
        )

    def step(self) -> None:
        """One physics step of dt with the commands last set."""
        cid, prm = self.cid, self.params
        tau = self.drone_consts["rotor_time_constant"]
        if tau > 0:
            self.rotor_speeds = self.rotor_speeds + (self.rotor_cmd - self.rotor_speeds) * (
                1.0 - math.exp(-self.dt / tau)
            )
        else:
            self.rotor_speeds = self.rotor_cmd
        drone, k_f = self.drone_id, self.k_f
        w2 = [float(w) * float(w) for w in self.rotor_speeds]
        for i in range(4):
            p.applyExternalForce(
                drone, -1, (0.0, 0.0, k_f * w2[i]), self._rotor_pos[i], p.LINK_FRAME,
                physicsClientId=cid,
            )  # fmt: skip
        yaw = self.k_m * (w2[0] - w2[1] + w2[2] - w2[3])
        if yaw != 0.0:
            m = p.getMatrixFromQuaternion(
                p.getBasePositionAndOrientation(drone, physicsClientId=cid)[1]
            )
            p.applyExternalTorque(
                drone, -1, (m[2] * yaw, m[5] * yaw, m[8] * yaw), p.WORLD_FRAME,
                physicsClientId=cid,
            )  # fmt: skip

        air = None
        if self.wind.sources:
            self.wind.advance()
            force, air = self.wind.force_and_air(self.t)
            if self.wind.has_air:
                v_drone = np.asarray(p.getBaseVelocity(drone, physicsClientId=cid)[0])
                dc = self.drone_consts
                force = force + drag_force(
                    prm.air_density, dc["drag_coefficient"], dc["frontal_area"], air - v_drone
                )
            else:
                air = None
            self.wind_force = force
            if np.any(force):
                pos = p.getBasePositionAndOrientation(drone, physicsClientId=cid)[0]
                p.applyExternalForce(
                    drone, -1, force.tolist(), pos, p.WORLD_FRAME, physicsClientId=cid
                )

        self.tether.apply_drag(prm.air_density, air)
        anchor, anchor_vel = self.rover_anchor()
        self.tether.apply_element(self.rover_id, anchor, anchor_vel)
        p.stepSimulation(physicsClientId=cid)
        self.step_count += 1
        self.tether.after_step()
        self._sample = self.loadcell.update(self.t, self.tether.f_element)
        self._state = None

    def run(self, seconds: float) -> None:
        """Step for the given sim time (rounded to whole steps)."""
        for _ in range(round(seconds / self.dt)):
            self.step()

    # -- reading --------------------------------------------------------------------------
    def state(self) -> WorldState:
        """A snapshot after the last step (cached until the next one)."""
        if self._state is not None:
            return self._state
        cid = self.cid
        rpos, rq = p.getBasePositionAndOrientation(self.rover_id, physicsClientId=cid)
        rv, rw = p.getBaseVelocity(self.rover_id, physicsClientId=cid)
        dpos, dq = p.getBasePositionAndOrientation(self.drone_id, physicsClientId=cid)
        dv, dw = p.getBaseVelocity(self.drone_id, physicsClientId=cid)
        anchor = np.array(self.rover_anchor()[0])
        pts = self.tether.points(anchor)
        pts[0] = anchor  # the element's rest length is 0: draw it from the anchor
        contact = bool(p.getContactPoints(self.drone_id, self.ground_id, physicsClientId=cid))
        self._state = WorldState(
            t=self.t,
            rover_pos=np.array(rpos),
            rover_quat=np.array(rq),
            rover_vel=np.array(rv),
            rover_omega=np.array(rw),
            drone_pos=np.array(dpos),
            drone_quat=np.array(dq),
            drone_vel=np.array(dv),
            drone_omega=np.array(dw),
            rotor_speeds=self.rotor_speeds.copy(),
            tension_rover=self.tether.f_element.copy(),
            tension_drone=self.tether.f_drone.copy(),
            tether_points=pts,
            tether_segment_tension=self.tether.seg_tension.copy(),
            wind_force=np.array(self.wind_force, dtype=float),
            loadcell=self._sample,
            drone_contact_ground=contact,
        )
        return self._state

    def hover_speed(self) -> float:
        """Rotor speed [rad/s] whose four thrusts carry the drone's weight alone."""
        return math.sqrt(self.drone_mass * self.params.gravity / (4.0 * self.k_f))

    def close(self) -> None:
        if self.cid is not None and p.isConnected(self.cid):
            p.disconnect(physicsClientId=self.cid)
        self.cid = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
