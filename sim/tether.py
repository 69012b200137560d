"""The elastic tether: one PyBullet multibody of N rigid links joined by free spherical joints,
pinned to the drone by one JOINT_POINT2POINT constraint, in series with a tension-only
Kelvin-Voigt element at the rover's anchor.

Model (paper §6.1: K = 20 N/m, C = 1 N s/m, l = 5 m). The chain is inextensible, so the
paper's elasticity lives in one element between the rover's anchor A and the chain's first end
P_0, of rest length 0 (the chain carries the length l): with d = |P_0 - A| and u = (P_0 - A) / d,

    T = max(0, K d + C d_dot),    force on the rover +T u, on the chain's first link -T u,

applied each step with ``applyExternalForce`` on both bodies. The stretched tether's end-to-end
length is l + T / K; it never pushes (T >= 0), and when its ends come closer than l the chain
folds and T falls to the little weight of chain the anchor carries. The force on the rover is
the element's, exactly: the load cell reads it.

Damping: the element's elongation rate is taken as the tether's end-to-end one,
d/dt |D - A| (D the drone's attachment), equal to d_dot while the chain is taut because the chain
is inextensible, and the term is on only while |D - A| > l (the tether is not slack). Measuring
the rate at the 1 kg drone instead of at the first link (a gram) keeps the explicit step stable
(C dt / m_drone ~ 0.004, where C dt / m_0 would be ~ 4 and the lone link would blow up).

Why a multibody (reduced coordinates, Featherstone): its joints hold exactly, so the iterative
solver has one chain constraint to satisfy (the pin at the drone) instead of N, and the chain
cannot stretch however many links it has (a chain of N maximal-coordinate bodies joined by N p2p
constraints read K 12 % low at N = 10, through the solver's compliance, and diverged beyond).
It also lets one ``getLinkStates`` call read every link. The spherical joints' default motors
are switched off (zero force) so the joints are free. Each link gets an isotropic inertia
(``link_inertia``): a capsule's own inertia about its axis (~1e-8 kg m^2) would make the spin
about it, which no tether has a use for, the stiffest mode of the system; and a floor keeps the
chain's zigzag mode stable under tension (without it N = 5 diverged at 16 N, N = 10 at 3 N).
A little angular damping (``ANGULAR_DAMPING``) drains what the floor adds, so a slack chain
comes to rest.

With a winch (``tetherkite.sim.winch``) the element is K(l) = K l_ref / l, C(l) = C l_ref / l
and gets the rest length r = l - l_chain (the chain is built ``min_length`` long, its links stay
rigid): T = max(0, K(l) (d - r) + C(l) (d/dt |D - A| - l_dot)), capped at the drum's holding
tension ``hold``; above ``breaking_load`` the tether parts at the rover end (``parted``: the
element is no longer applied, the chain stays pinned to the drone). Without one, r = 0, l_dot
= 0 and the caps are infinite: the model above, to the bit.

The element's force of a step is computed from the state at the step's start and acts over the
step; ``f_element`` (the state's ``tension_rover``, what the load cell samples) is that force.

Tension at the drone and along the chain, from each link's linear momentum balance over the step
(v' = v + dt (F_applied + m g + F_contact + F_joints) / m for the link's centre of mass),
walked from the known element force at the rover end: F_next,i = m_i (v'_i - v_i) / dt -
F_prev,i - m_i g - F_drag,i - F_contact,i.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from tetherkite.common.frames import quat_z_onto
from tetherkite.sim.params import TetherParams

LINK_RADIUS = 0.005  # m, collision capsule of a link (touches the ground when slack)
GROUP_CHAIN, GROUP_WORLD = 2, 1  # collision groups: chain links collide with the ground only
#: N, the tension up to which the chain's stiffest mode is integrated stably (``link_inertia``).
STABLE_TENSION = 50.0
#: 1/s, pybullet's multibody angular damping of every link (torque -I w (k + k |w|)): it drains
#: the rotational energy the inertia floor adds, which a real cord does not store, so a slack
#: chain comes to rest (N = 10: 0.05 N of slack tension after 7 s without it, 0.003 N with it);
#: a taut tether swinging at w pulls the drone with ~ N k I w / l, below 2 mN at N = 20.
ANGULAR_DAMPING = 2.0


def link_inertia(m: float, seg: float, dt: float) -> float:
    """Inertia [kg m^2] about each axis of a link of mass m and length s, for a step dt:
    max(m s^2 / 12, T_s s dt^2), T_s = ``STABLE_TENSION``.

    Why: under tension T the zigzag mode of the chain (neighbouring links turning opposite
    ways) has omega^2 ~ T s / I; the integrator (semi-implicit Euler) diverges once
    omega dt > 2, which with a rod's own inertia m s^2 / 12 happened at 16 N for N = 5 links of
    1 g and at 3 N for N = 10 (measured). The floor keeps omega dt <= 1 up to T_s. It adds a
    rotational inertia the tether swinging as a whole hardly feels (N I against the drone's
    m l^2: 2e-4 of it at N = 20) and slows only how fast a slack link can pivot.
    """
    return max(m * seg * seg / 12.0, STABLE_TENSION * seg * dt * dt)


def chain_layout(a: np.ndarray, d: np.ndarray, length: float, n: int) -> np.ndarray:
    """N + 1 joint points of a chain of N links of length s = l / N from a to d (the links are
    exactly s long: the multibody's are rigid). Straight towards a if |d - a| >= l (the first end
    P_0 then short of a: the element is stretched). Otherwise folded: the first and last
    k = floor(N / 2) links at +-beta to the chord, a middle link along it if N is odd, with
    2 k s cos(beta) + (N mod 2) s = |d - a|, the folds below the chord but not lower than
    ``LINK_RADIUS`` + 5 cm above the ground (turned sideways as far as that needs and helps)."""
    a, d = np.asarray(a, dtype=float), np.asarray(d, dtype=float)
    span = d - a
    dist = float(np.linalg.norm(span))
    seg = length / n
    k, odd = n // 2, n % 2
    if dist >= length or k == 0:
        u = span / dist if dist > 1e-9 else np.array([0.0, 0.0, 1.0])
        return d - u * (length - seg * np.arange(n + 1))[:, None]
    chord = span / dist if dist > 1e-9 else np.array([0.0, 0.0, 1.0])
    side = np.cross(chord, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0, 0])
    down = np.array([0.0, 0.0, -1.0]) + chord[2] * chord  # -z less its part along the chord
    down = down / np.linalg.norm(down) if np.linalg.norm(down) > 1e-9 else side
    cos_b = min(max((dist - odd * seg) / (2 * k * seg), -1.0), 1.0)
    sin_b = math.sqrt(1.0 - cos_b * cos_b)
    reach = k * seg * cos_b  # along the chord from either end to its fold
    low = min(a[2] + reach * chord[2], d[2] - reach * chord[2])
    drop = k * seg * sin_b * -down[2]  # how far the folds hang below the chord, pointing down
    z_min = LINK_RADIUS + 0.05
    cos_phi = 1.0
    if drop > 0 and low - drop < z_min:
        cos_phi = min(max((low - z_min) / drop, 0.0), 1.0)
    normal = cos_phi * down + math.sqrt(1.0 - cos_phi * cos_phi) * side
    u1, u2 = cos_b * chord + sin_b * normal, cos_b * chord - sin_b * normal
    dirs = [u1] * k + [chord] * odd + [u2] * k
    pts = [a]
    for u in dirs:
        pts.append(pts[-1] + seg * u)
    return np.array(pts)


class Tether:
    """The chain (one multibody) and its pin to the drone in one pybullet client, and its force
    model. After each step ``after_step`` reads the chain once; ``points``,
    ``f_element``, ``f_drone`` and ``seg_tension`` come from that read."""

    def __init__(
        self,
        cid: int,
        params: TetherParams,
        dt: float,
        gravity: float,
        anchor: np.ndarray,
        drone_id: int,
        drone_attach: np.ndarray,
        drone_attach_local: np.ndarray,
        drone_mass: float,
        ground_id: int,
        chain_length: float | None = None,
    ):
        self.cid, self.p, self.dt = cid, params, dt
        self.n = n = params.segments
        #: m, the chain's length: ``tether.length``, or a winch's ``min_length`` (the element's
        #: rest length carries the rest of the line out, ``tetherkite.sim.winch``)
        self.chain_length = chain_length = params.length if chain_length is None else chain_length
        self.seg = seg = chain_length / n
        self.m = m = params.mass_per_metre * seg
        self.g = gravity
        self.ground_id = ground_id
        self.drone_id = drone_id
        self.m_total = m * n + drone_mass
        pts = chain_layout(anchor, drone_attach, chain_length, n)
        cap = max(seg - 2 * LINK_RADIUS, 1e-4)
        base_shape = p.createCollisionShape(
            p.GEOM_CAPSULE, radius=LINK_RADIUS, height=cap, physicsClientId=cid
        )
        # a child link's frame sits at its joint (its rover-side end), its centre of mass half a
        # link further on; its collision shape is placed in the link frame, so offset it too
        link_shape = p.createCollisionShape(
            p.GEOM_CAPSULE, radius=LINK_RADIUS, height=cap,
            collisionFramePosition=[0.0, 0.0, 0.5 * seg], physicsClientId=cid,
        )  # fmt: skip
        quats = [quat_z_onto((pts[i + 1] - pts[i]) / seg) for i in range(n)]  # unit: exact links
        # the layout's bend at each joint, the child's orientation relative to its parent, goes
        # into the joint frames (resetJointStateMultiDof gives NaN beyond ~31 links in 3.2.7)
        rel = [
            p.multiplyTransforms(
                [0, 0, 0], p.invertTransform([0, 0, 0], quats[j])[1], [0, 0, 0], quats[j + 1]
            )[1]
            for j in range(n - 1)
        ]
        k = n - 1
        self.body = p.createMultiBody(
            m, base_shape, -1,
            basePosition=(0.5 * (pts[0] + pts[1])).tolist(), baseOrientation=quats[0],
            linkMasses=[m] * k, linkCollisionShapeIndices=[link_shape] * k,
            linkVisualShapeIndices=[-1] * k,
            linkPositions=[[0.0, 0.0, 0.5 * seg]] + [[0.0, 0.0, seg]] * (k - 1) if k else [],
            linkOrientations=rel,
            linkInertialFramePositions=[[0.0, 0.0, 0.5 * seg]] * k,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * k,
            linkParentIndices=list(range(k)), linkJointTypes=[p.JOINT_SPHERICAL] * k,
            linkJointAxis=[[0, 0, 1]] * k, physicsClientId=cid,
        )  # fmt: skip
        body = self.body
        inertia = [link_inertia(m, seg, dt)] * 3  # isotropic: see the module's docstring
        for link in range(-1, k):
            p.changeDynamics(body, link, localInertiaDiagonal=inertia, physicsClientId=cid)
            p.setCollisionFilterGroupMask(body, link, GROUP_CHAIN, GROUP_WORLD, physicsClientId=cid)
        p.changeDynamics(
            body, -1, linearDamping=0.0, angularDamping=ANGULAR_DAMPING, physicsClientId=cid
        )
        for j in range(k):
            p.setJointMotorControlMultiDof(
                body, j, p.POSITION_CONTROL, targetPosition=[0, 0, 0, 1],
                targetVelocity=[0, 0, 0], positionGain=0, velocityGain=0, force=[0, 0, 0],
                physicsClientId=cid,
            )  # fmt: skip
        self.pin = p.createConstraint(
            body, k - 1, drone_id, -1, p.JOINT_POINT2POINT,
            [0, 0, 0], [0.0, 0.0, 0.5 * seg], list(drone_attach_local), physicsClientId=cid,
        )  # fmt: skip
        p.changeConstraint(self.pin, maxForce=1e4, physicsClientId=cid)
        self.links = [body]  # bodies of the chain (one multibody)
        self._link_idx = list(range(k))
        self._pb_links = tuple(range(-1, k))  # pybullet's link index of each link (-1: base)
        self._half = 0.5 * seg
        self.drone_attach_local = drone_attach_local
        self.f_element = (0.0, 0.0, 0.0)  # force of the element on the rover (world)
        self.f_drone = (0.0, 0.0, 0.0)  # force of the tether on the drone (world)
        self.seg_tension = [0.0] * n  # tension of each link [N]
        #: the drag of the last ``apply_drag`` on each link
        self.drag = [(0.0, 0.0, 0.0)] * n
        # the element (``tetherkite.sim.winch`` changes these; as here it is the paper's):
        self.k, self.c = params.stiffness, params.damping  # K(l), C(l)
        self.rest = 0.0  # m, rest length r = l - chain_length
        self.length_out = params.length  # m, unstretched length l (slack below it)
        self.line_speed = 0.0  # m/s, l_dot (+ paying out)
        self.hold = math.inf  # N, the most tension the drum holds (torque_limit / drum_radius)
        self.breaking_load = math.inf if params.breaking_load is None else params.breaking_load
        self.parted = False  # parted at the rover end: the element is no longer applied
        self.read()

    def set_length(self, length: float, chain_length: float, speed: float) -> None:
        """The element for an unstretched length l out [m] paid out at ``speed`` [m/s]:
        K(l), C(l) (``TetherParams.stiffness_at``), rest length l - chain_length."""
        self.k = self.p.stiffness_at(length)
        self.c = self.p.damping_at(length)
        self.rest = length - chain_length
        self.length_out = length
        self.line_speed = speed

    # -- reading --------------------------------------------------------------------------
    def read(self) -> None:
        """One read of every link: centres ``com``, velocities ``vel``, axes ``axis``, joint
        points ``joints`` (N + 1: P_0, the N - 1 joints, the drone-side end)."""
        cid, body, h = self.cid, self.body, self._half
        inv_h = 1.0 / h
        pos, q = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        v0 = p.getBaseVelocity(body, physicsClientId=cid)[0]
        x, y, z, w = q  # the base's +z in the world (the rotation's third column)
        ax, ay, az = 2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)
        com, vel, axis = [pos], [v0], [(ax, ay, az)]
        joints = [(pos[0] - h * ax, pos[1] - h * ay, pos[2] - h * az)]
        if self._link_idx:
            states = p.getLinkStates(
                body, self._link_idx, computeLinkVelocity=1, computeForwardKinematics=1,
                physicsClientId=cid,
            )  # fmt: skip
            for ls in states:
                c, j = ls[0], ls[4]
                com.append(c)
                joints.append(j)
                vel.append(ls[6])
                # a child's frame is at its joint, its centre h further along its axis
                axis.append(((c[0] - j[0]) * inv_h, (c[1] - j[1]) * inv_h, (c[2] - j[2]) * inv_h))
            (xn, yn, zn), (bx, by, bz) = com[-1], axis[-1]
            joints.append((xn + h * bx, yn + h * by, zn + h * bz))
        else:
            joints.append((pos[0] + h * ax, pos[1] + h * ay, pos[2] + h * az))
        self.joints = joints
        self.com, self.vel, self.axis = com, vel, axis

    def points(self) -> np.ndarray:
        """(N + 1, 3) joint points for rendering: P_0, the joints, the drone-side end."""
        return np.array(self.joints)

    # -- forces ---------------------------------------------------------------------------
    def apply_element(self, rover_id: int, anchor, anchor_vel, drone_end) -> None:
        """Compute the Kelvin-Voigt force and apply it to the rover and the first link.
        ``drone_end``: position and velocity of the drone's attachment D (for the rate).
        Capped at ``hold``; above ``breaking_load`` the tether parts (``parted``): no force from
        this step on."""
        if self.parted:
            return
        p0 = self.joints[0]
        dx, dy, dz = p0[0] - anchor[0], p0[1] - anchor[1], p0[2] - anchor[2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist < 1e-9:
            self.f_element = (0.0, 0.0, 0.0)
            return
        tension = self.k * (dist - self.rest)
        if self.c > 0:
            d, vd = drone_end
            ex, ey, ez = d[0] - anchor[0], d[1] - anchor[1], d[2] - anchor[2]
            span = math.sqrt(ex * ex + ey * ey + ez * ez)
            if span > self.length_out:
                rate = (
                    (vd[0] - anchor_vel[0]) * ex
                    + (vd[1] - anchor_vel[1]) * ey
                    + (vd[2] - anchor_vel[2]) * ez
                ) / span
                tension += self.c * (rate - self.line_speed)
        tension = min(max(tension, 0.0), self.hold)  # it never pushes; the drum holds so much
        if tension > self.breaking_load:
            self.parted = True
            self.f_element = (0.0, 0.0, 0.0)
            return
        s = tension / dist
        f = (s * dx, s * dy, s * dz)
        self.f_element = f
        cid = self.cid
        p.applyExternalForce(
            self.body, -1, (-f[0], -f[1], -f[2]), p0, p.WORLD_FRAME, physicsClientId=cid
        )
        p.applyExternalForce(rover_id, -1, f, anchor, p.WORLD_FRAME, physicsClientId=cid)

    def apply_drag(self, rho: float, air_velocity) -> None:
        """Cross-flow drag 0.5 rho C_d (diameter seg) |v_n| v_n on each link, at its centre, in
        still air (``air_velocity`` None) too: it is what calms a light slack tether."""
        if self.p.drag_coefficient <= 0:
            return
        cid, body = self.cid, self.body
        k = 0.5 * rho * self.p.drag_coefficient * self.p.diameter * self.seg
        ax_, ay_, az_ = (0.0, 0.0, 0.0) if air_velocity is None else tuple(air_velocity)
        self.drag = []
        for v, (ux, uy, uz), pos, link in zip(
            self.vel, self.axis, self.com, self._pb_links, strict=True
        ):
            # the air's velocity relative to the link, less its part along the link
            rx, ry, rz = ax_ - v[0], ay_ - v[1], az_ - v[2]
            along = rx * ux + ry * uy + rz * uz
            nx, ny, nz = rx - along * ux, ry - along * uy, rz - along * uz
            s = k * math.sqrt(nx * nx + ny * ny + nz * nz)
            f = (s * nx, s * ny, s * nz)
            self.drag.append(f)
            p.applyExternalForce(body, link, f, pos, p.WORLD_FRAME, physicsClientId=cid)

    def _contact_forces(self) -> dict[int, tuple[float, float, float]]:
        """Ground contact force on each touching link (index 0..N-1)."""
        contact: dict[int, tuple[float, float, float]] = {}
        for cp in p.getContactPoints(self.ground_id, self.body, physicsClientId=self.cid):
            # the plane is body A: the force on the link (body B) is minus the one on A
            n, fn = cp[7], cp[9]
            l1, f1, l2, f2 = cp[11], cp[10], cp[13], cp[12]
            fx = n[0] * fn + f1 * l1[0] + f2 * l2[0]
            fy = n[1] * fn + f1 * l1[1] + f2 * l2[1]
            fz = n[2] * fn + f1 * l1[2] + f2 * l2[2]
            i = cp[4] + 1
            cx, cy, cz = contact.get(i, (0.0, 0.0, 0.0))
            contact[i] = (cx - fx, cy - fy, cz - fz)
        return contact

    def after_step(self) -> None:
        """Read the chain and its ground contacts, and walk the momentum balance from the
        rover end: ``seg_tension``, ``f_drone``."""
        v_prev = self.vel
        self.read()
        # the contacts now (pybullet's are the last step's); the rest is this step's values
        self.f_drone, self.seg_tension = self.walk(
            self.vel, v_prev, self.axis, self.drag, self.f_element, self._contact_forces()
        )

    def walk(self, v_now, v_prev, axes, drags, f_el, contact):
        """(f_drone, seg_tension): the momentum balance of each link over a step, walked from
        the rover end (module docstring)."""
        m, inv_dt = self.m, 1.0 / self.dt
        fpx, fpy, fpz = f_el  # minus the force on link 0 from the element
        fpx, fpy, fpz = -fpx, -fpy, -fpz
        gz = -self.g * m
        seg_t = [0.0] * self.n
        rows = zip(v_now, v_prev, axes, drags, strict=True)
        for i, (v, vp, (ax, ay, az), dr) in enumerate(rows):
            fx = m * (v[0] - vp[0]) * inv_dt - fpx - dr[0]
            fy = m * (v[1] - vp[1]) * inv_dt - fpy - dr[1]
            fz = m * (v[2] - vp[2]) * inv_dt - fpz - gz - dr[2]
            if i in contact:
                c = contact[i]
                fx, fy, fz = fx - c[0], fy - c[1], fz - c[2]
            seg_t[i] = 0.5 * ((fx - fpx) * ax + (fy - fpy) * ay + (fz - fpz) * az)
            fpx, fpy, fpz = -fx, -fy, -fz
        return (fpx, fpy, fpz), seg_t  # f_drone = -(force on the last link from the drone)
