"""``World``: the PyBullet world of the tethered drone (DIRECT mode, fixed step, deterministic).

A ground plane; the rover (``assets/rover.urdf``, differential drive, torque-limited velocity
motors); the quadrotor (``assets/quadrotor.urdf`` or ``crazyflie.urdf``), driven by four rotor
speeds; the elastic tether between them (``tetherkite.sim.tether``), optionally on a winch and
with a rated load (``tetherkite.sim.winch``: ``set_winch_rate``, ``set_winch_relaxed``); wind on
the drone (``tetherkite.sim.wind``); the rover's load cell (``tetherkite.sim.loadcell``).
``step()`` advances 1 / physics_hz s with the commands last set; ``state()`` returns a
``WorldState``. Frames: world ENU (Z up), bodies FLU.

Rotors (paper Eq. 10, "+" layout, ``rotor_positions``): thrust f_i = k_f w_i^2 along +Z_B at rotor
i, and the yaw moment k_m (w_0^2 - w_1^2 + w_2^2 - w_3^2) about +Z_B; the whole wrench goes in as
LINK_FRAME forces (the drone's inertial frame is its link frame, so body coordinates; pybullet's
LINK_FRAME external torque on a base is not reliable across versions, so the yaw moment is a
couple of forces). Optional first-order rotor lag (``rotor_time_constant``).

Ground: the drone's URDF collision box (its skids and rotor guards, 0.3 x 0.3 x 0.06 m for the
paper's airframe) rests on the plane, so a drone can start landed (``ground-start``: centre
0.03 m up, rotors stopped) and take off. ``WorldState.drone_contact_ground`` is the contact
query between that box and the plane.

``state()`` is the world after the last step, as the firmware reads it (the vehicles as named
fields, ``WorldState.rover`` / ``.drone``) and the truth records it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pybullet as p

from tetherkite.common.urdf import DRONE_URDF, ROVER_URDF, urdf_mass
from tetherkite.sim.loadcell import LoadCell, LoadCellSample
from tetherkite.sim.params import WorldParams, parse_world_params
from tetherkite.sim.state import BodyState, WorldState
from tetherkite.sim.tether import GROUP_CHAIN, GROUP_WORLD, Tether
from tetherkite.sim.vehicles import asset_path, rover_properties
from tetherkite.sim.winch import Winch
from tetherkite.sim.wind import WindField, drag_force

LEFT_WHEEL, RIGHT_WHEEL = 0, 1  # joint indices in rover.urdf


def rotor_positions(arm: float) -> np.ndarray:
    """Body-frame (FLU) positions of rotors 0..3 = the paper's 1..4: front, left, back, right."""
    return np.array([[arm, 0, 0], [0, arm, 0], [-arm, 0, 0], [0, -arm, 0]], dtype=float)


def point_on_body(pos, q, v, w, r) -> tuple[tuple, tuple]:
    """World position and velocity of the point r (body frame) of a body at pos with
    quaternion q (x, y, z, w), velocity v and angular velocity w (world): pos + R r and
    v + w x R r."""
    r0, r1, r2 = r
    qx, qy, qz, qw = q
    # R r = r + qw t + q_v x t with t = 2 q_v x r
    tx, ty, tz = 2.0 * (qy * r2 - qz * r1), 2.0 * (qz * r0 - qx * r2), 2.0 * (qx * r1 - qy * r0)
    rx = r0 + qw * tx + qy * tz - qz * ty
    ry = r1 + qw * ty + qz * tx - qx * tz
    rz = r2 + qw * tz + qx * ty - qy * tx
    wx, wy, wz = w
    return (
        (pos[0] + rx, pos[1] + ry, pos[2] + rz),
        (v[0] + wy * rz - wz * ry, v[1] + wz * rx - wx * rz, v[2] + wx * ry - wy * rx),
    )


class World:
    """The physics world. ``World(WorldParams(...))`` or ``World({...})`` (validated first:
    bad input raises ``tetherkite.sim.params.ParamsError`` before anything is simulated)."""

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
        self.cid = p.connect(p.DIRECT)
        try:
            self._build()
        except Exception:
            p.disconnect(physicsClientId=self.cid)
            raise

    # -- construction ---------------------------------------------------------------------
    def _build(self) -> None:
        prm, cid = self.params, self.cid
        # a fresh DIRECT client (connected just before, __init__ alone builds): nothing for
        # resetSimulation to clear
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
        scale = prm.rover.mass / urdf_mass(asset_path(ROVER_URDF))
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
        self._anchor_local = tuple(float(v) for v in self.anchor_local)
        self._wheel_targets = (0.0, 0.0)
        self._brake = False
        self._apply_wheels()

        # drone: one rigid body (maximal coordinates)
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
        # a drone landed on its skids must stay put: without the friction anchor (positional
        # friction correction) pybullet's velocity-level friction lets a resting box creep,
        # 8 mm in 5 min under the slack tether's 15 mN; with it 0.0 mm (ground-start).
        # It acts only through ground contacts, so an airborne flight is not touched.
        p.changeDynamics(self.drone_id, -1, frictionAnchor=1, physicsClientId=cid)
        self.drone_mass = dc["mass"]
        self.drone_attach_local = np.array([0.0, 0.0, dc["tether_attach_z"]])
        self._attach_local = (0.0, 0.0, float(dc["tether_attach_z"]))

        self._read_bodies()
        anchor = np.array(self.rover_anchor()[0])
        # a winch (or a rated load) only when the scenario has one: the paper's tether otherwise
        self.winch: Winch | None = None
        if prm.winch is not None or prm.tether.breaking_load is not None:
            self.winch = Winch(prm.winch, prm.tether, self.dt)
        chain_length = self.winch.chain_length if self.winch is not None else None
        self.tether = Tether(
            cid, prm.tether, self.dt, prm.gravity, anchor, self.drone_id,
            start + self.drone_attach_local, self.drone_attach_local, self.drone_mass,
            self.ground_id, chain_length,
        )  # fmt: skip
        if self.winch is not None:
            self.winch.advance(self.tether, anchor)  # the element at the initial length
            self.winch.speed = 0.0

        # the chain touches the ground only: pair filters too, since the group mask does not
        # hold for the maximal-coordinate drone
        body = self.tether.body
        for link in range(-1, self.tether.n - 1):
            p.setCollisionFilterPair(body, self.drone_id, link, -1, 0, physicsClientId=cid)
            for j in range(-1, p.getNumJoints(self.rover_id, physicsClientId=cid)):
                p.setCollisionFilterPair(body, self.rover_id, link, j, 0, physicsClientId=cid)

        seeds = np.random.SeedSequence(prm.seed).spawn(2)
        self.wind = WindField(prm.wind, self.dt, seeds[0])
        self.loadcell = LoadCell(prm.loadcell, np.random.default_rng(seeds[1]))
        self.rotor_cmd = (0.0, 0.0, 0.0, 0.0)
        self._rotor_w = self.rotor_cmd  # in effect, after the lag
        self._tau = dc["rotor_time_constant"]
        self._lag = 1.0 - math.exp(-self.dt / self._tau) if self._tau > 0 else 1.0
        self._arm = float(dc["arm_length"])
        self.wind_force = (0.0, 0.0, 0.0)
        self._sample: LoadCellSample | None = None
        self._state: WorldState | None = None

    # -- commands -------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Sim time [s] (an integer count of steps times dt: no drift)."""
        return self.step_count * self.dt

    @property
    def rotor_speeds(self) -> np.ndarray:
        """Rotor speeds [rad/s] in effect (after the optional lag)."""
        return np.array(self._rotor_w)

    def set_rotor_speeds(self, speeds) -> None:
        """Rotor speed commands [rad/s], order = rotors 0..3; clipped to 0..max_rotor_speed."""
        try:
            values = [float(w) for w in speeds]
        except (TypeError, ValueError):
            values = []
        if len(values) != 4 or not all(math.isfinite(w) for w in values):
            raise ValueError(f"rotor speeds: expected 4 finite numbers [rad/s], got {speeds!r}")
        top = self.max_rotor_speed
        self.rotor_cmd = tuple(min(max(w, 0.0), top) for w in values)

    def set_wheel_speeds(self, left: float, right: float) -> None:
        """Wheel joint speed targets [rad/s] (positive drives forward); releases the brake."""
        if not (math.isfinite(left) and math.isfinite(right)):
            raise ValueError(f"wheel speeds: expected finite rad/s, got {left}, {right}")
        self._wheel_targets = (float(left), float(right))
        self._brake = False

    def set_winch_rate(self, rate: float) -> None:
        """Winch line speed command [m/s], + pays out (clipped to +-max_speed and slewed by
        max_acceleration in ``tetherkite.sim.winch``); a no-op without a ``[winch]``."""
        try:
            value = float(rate)
        except (TypeError, ValueError):
            value = math.nan
        if isinstance(rate, bool) or not math.isfinite(value):
            raise ValueError(f"winch rate: expected a finite number [m/s], got {rate!r}")
        if self.winch is not None and self.winch.wp is not None:
            self.winch.set_rate(value)

    def set_winch_relaxed(self, on: bool) -> None:
        """Winch free spool: no motor torque, the line pays out under any tension (a no-op
        without a ``[winch]``)."""
        if isinstance(on, float) or on not in (True, False):
            raise ValueError(f"winch relaxed: expected a bool, got {on!r}")
        if self.winch is not None and self.winch.wp is not None:
            self.winch.set_relaxed(bool(on))

    def set_rover_brake(self, on: bool) -> None:
        """Brake: hold both wheels at zero speed with ``brake_torque``."""
        self._brake = bool(on)

    def _apply_wheels(self) -> None:
        """The wheel motors' velocity targets and torque limit: the brake holds both at zero
        with ``brake_torque``, else the targets set with ``max_wheel_torque``."""
        rp = self.params.rover
        if self._brake:
            targets, force = (0.0, 0.0), rp.brake_torque
        else:
            targets, force = self._wheel_targets, rp.max_wheel_torque
        p.setJointMotorControlArray(
            self.rover_id, [LEFT_WHEEL, RIGHT_WHEEL], p.VELOCITY_CONTROL,
            targetVelocities=targets, forces=[force, force], velocityGains=[1.0, 1.0],
            physicsClientId=self.cid,
        )  # fmt: skip

    # -- stepping -------------------------------------------------------------------------
    def _body(self, body: int) -> BodyState:
        """A body's base pose and velocities now."""
        pos, q = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
        v, w = p.getBaseVelocity(body, physicsClientId=self.cid)
        return BodyState(pos, q, v, w)

    def _read_bodies(self) -> None:
        """Read both vehicles' bases as they are now, once per step (after it): the next
        step's forces and ``state()`` both use them."""
        self._rover, self._drone = self._body(self.rover_id), self._body(self.drone_id)

    def rover_anchor(self) -> tuple[tuple, tuple]:
        """World position and velocity of the tether anchor on the rover (plain tuples)."""
        return point_on_body(*self._rover, self._anchor_local)

    def _apply_rotors(self) -> None:
        """Eq. 10 on the body (LINK_FRAME: body coordinates). The thrusts f_i = k_f w_i^2 along
        +Z_B at the rotors act as their resultant F = sum f_i at the centre of thrust
        (x, y) = sum f_i r_i / F, which carries their roll and pitch moments; the yaw moment
        k_m (w_1^2 - w_2^2 + w_3^2 - w_4^2) is a couple of two opposite forces yaw / (2 L) along
        Y_B at +-L on X_B."""
        if self._tau > 0:
            a = self._lag
            self._rotor_w = tuple(
                w + (c - w) * a for w, c in zip(self._rotor_w, self.rotor_cmd, strict=True)
            )
        else:
            self._rotor_w = self.rotor_cmd
        w0, w1, w2, w3 = self._rotor_w
        k_f, arm = self.k_f, self._arm
        f0, f1, f2, f3 = k_f * w0 * w0, k_f * w1 * w1, k_f * w2 * w2, k_f * w3 * w3
        total = f0 + f1 + f2 + f3
        cid, drone, body = self.cid, self.drone_id, p.LINK_FRAME
        if total > 0.0:
            # rotors 0..3 at (L, 0), (0, L), (-L, 0), (0, -L)
            x, y = -arm * (f2 - f0) / total, arm * (f1 - f3) / total
            p.applyExternalForce(
                drone, -1, (0.0, 0.0, total), (x, y, 0.0), body, physicsClientId=cid
            )
        half = 0.5 * self.k_m * (w0 * w0 - w1 * w1 + w2 * w2 - w3 * w3) / arm
        p.applyExternalForce(
            drone, -1, (0.0, half, 0.0), (arm, 0.0, 0.0), body, physicsClientId=cid
        )
        p.applyExternalForce(
            drone, -1, (0.0, -half, 0.0), (-arm, 0.0, 0.0), body, physicsClientId=cid
        )

    def resync(self) -> None:
        """Read the vehicles again and forget the state of the last step. Call it after moving
        a body with pybullet directly (a test rig's reset)."""
        self._read_bodies()
        self._state = None

    def step(self) -> None:
        """One physics step of dt with the commands last set."""
        cid, prm = self.cid, self.params
        self._apply_wheels()
        self._apply_rotors()
        drone = self.drone_id
        rover, drone_body = self._rover, self._drone

        air = None
        if self.wind.sources:
            self.wind.advance()
            force, air = self.wind.force_and_air(self.t)
            if self.wind.has_air:
                dc = self.drone_consts
                force = force + drag_force(
                    prm.air_density, dc["drag_coefficient"], dc["frontal_area"],
                    air - np.array(drone_body.vel),
                )  # fmt: skip
            else:
                air = None
            self.wind_force = tuple(force.tolist())
            p.applyExternalForce(
                drone, -1, self.wind_force, drone_body.pos, p.WORLD_FRAME, physicsClientId=cid
            )

        tether = self.tether
        tether.apply_drag(prm.air_density, air)
        anchor, anchor_vel = point_on_body(*rover, self._anchor_local)
        winch = self.winch
        if winch is not None:
            winch.advance(tether, anchor)
        drone_end = point_on_body(*drone_body, self._attach_local)
        tether.apply_element(self.rover_id, anchor, anchor_vel, drone_end)
        if winch is not None and tether.parted and not winch.broken:
            winch.mark_broken(self.t)  # the state at the step's start pulled past the rating
        p.stepSimulation(physicsClientId=cid)
        self.step_count += 1
        self._read_bodies()
        tether.after_step()
        self._sample = self.loadcell.update(self.step_count * self.dt, tether.f_element)
        self._state = None

    def run(self, seconds: float) -> None:
        """Step for the given sim time (rounded to whole steps)."""
        for _ in range(round(seconds / self.dt)):
            self.step()

    # -- reading --------------------------------------------------------------------------
    def state(self) -> WorldState:
        """The world after the last step (built once per step)."""
        if self._state is None:
            rover, drone, tether = self._rover, self._drone, self.tether
            # the element (rest length 0, or the line paid out beyond the chain): drawn from
            # the anchor, unless the tether has parted there
            first = tether.joints[0] if tether.parted else self.rover_anchor()[0]
            contact = p.getContactPoints(self.drone_id, self.ground_id, physicsClientId=self.cid)
            self._state = WorldState(
                t=self.t,
                rover_pos=rover.pos,
                rover_quat=rover.quat,
                rover_vel=rover.vel,
                rover_omega=rover.omega,
                drone_pos=drone.pos,
                drone_quat=drone.quat,
                drone_vel=drone.vel,
                drone_omega=drone.omega,
                rotor_speeds=self._rotor_w,
                tension_rover=tether.f_element,
                tension_drone=tether.f_drone,
                tether_points=(first, *tether.joints[1:]),
                tether_segment_tension=tuple(tether.seg_tension),
                wind_force=self.wind_force,
                loadcell=self._sample,
                drone_contact_ground=bool(contact),
                winch=None if self.winch is None else self.winch.state(),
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
