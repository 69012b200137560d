"""The elastic tether: N rigid links joined by JOINT_POINT2POINT constraints, in series with a
tension-only Kelvin-Voigt element at the rover's anchor.

Model (paper §6.1: K = 20 N/m, C = 1 N s/m, l = 5 m). A p2p chain is inextensible, so the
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

Tension at the drone and along the chain, from each link's linear momentum balance over the step
(maximal-coordinate bodies: v' = v + dt (F_applied + m g + F_contact + F_joints) / m exactly),
walked from the known element force at the rover end: F_next,i = m_i (v'_i - v_i) / dt -
F_prev,i - m_i g - F_drag,i - F_contact,i. No constraint-force API is used (``getConstraintState``
answers for multibody constraints only).

Why N = 5 by default (``bench/physics.py``): the iterative solver leaves the chain a little
compliant, and that compliance grows with N and with the drone-to-link mass ratio; the apparent
stiffness of the whole tether measured end to end is within 1 % of K at N = 5 (1 g links) but
about 12 % low at N = 10 and worse beyond, and N = 5 is also the cheapest.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from sim.params import TetherParams

LINK_RADIUS = 0.005  # m, collision capsule of a link (touches the ground when slack)
GROUP_CHAIN, GROUP_WORLD = 2, 1  # collision groups: chain links collide with the ground only


def _rot(q) -> np.ndarray:
    return np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)


def _quat_z_to(direction: np.ndarray) -> list[float]:
    """Quaternion (x, y, z, w) turning +z onto a unit vector."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, direction))
    if c < -0.999999:
        return [1.0, 0.0, 0.0, 0.0]
    axis = np.cross(z, direction)
    q = np.array([axis[0], axis[1], axis[2], 1.0 + c])
    return (q / np.linalg.norm(q)).tolist()


def chain_layout(a: np.ndarray, d: np.ndarray, length: float, n: int) -> np.ndarray:
    """N + 1 joint points of a chain of total length l from a to d: straight (and stretched from
    a) if |d - a| >= l, otherwise a V sagging below the middle, each half l / 2 long."""
    span = d - a
    dist = float(np.linalg.norm(span))
    s = np.linspace(0.0, length, n + 1)
    if dist >= length:
        u = span / dist
        return d - u * (length - s)[:, None]
    mid = 0.5 * (a + d)
    sag = np.sqrt(max((0.5 * length) ** 2 - (0.5 * dist) ** 2, 0.0))
    kink = mid - np.array([0.0, 0.0, sag])
    pts = []
    for si in s:
        if si <= 0.5 * length:
            pts.append(a + (kink - a) * (si / (0.5 * length)))
        else:
            pts.append(kink + (d - kink) * ((si - 0.5 * length) / (0.5 * length)))
    return np.array(pts)


class Tether:
    """The chain's bodies and constraints in one pybullet client, and its force model."""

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
    ):
        self.cid, self.p, self.dt = cid, params, dt
        self.n = params.segments
        self.seg = params.length / self.n
        self.m = params.mass_per_metre * self.seg
        self.g = np.array([0.0, 0.0, -gravity])
        self.ground_id = ground_id
        self.drone_id = drone_id
        self.m_total = self.m * self.n + drone_mass
        pts = chain_layout(anchor, drone_attach, params.length, self.n)
        shape = p.createCollisionShape(
            p.GEOM_CAPSULE,
            radius=LINK_RADIUS,
            height=max(self.seg - 2 * LINK_RADIUS, 1e-4),
            physicsClientId=cid,
        )
        self.links: list[int] = []
        for i in range(self.n):
            a, b = pts[i], pts[i + 1]
            u = (b - a) / max(np.linalg.norm(b - a), 1e-9)
            body = p.createMultiBody(
                self.m,
                shape,
                -1,
                basePosition=(0.5 * (a + b)).tolist(),
                baseOrientation=_quat_z_to(u),
                useMaximalCoordinates=True,
                physicsClientId=cid,
            )
            p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
            p.setCollisionFilterGroupMask(body, -1, GROUP_CHAIN, GROUP_WORLD, physicsClientId=cid)
            self.links.append(body)
        half = [0.0, 0.0, 0.5 * self.seg]
        neg = [0.0, 0.0, -0.5 * self.seg]
        for i in range(self.n - 1):
            c = p.createConstraint(
                self.links[i], -1, self.links[i + 1], -1, p.JOINT_POINT2POINT,
                [0, 0, 0], half, neg, physicsClientId=cid,
            )  # fmt: skip
            p.changeConstraint(c, maxForce=1e4, physicsClientId=cid)
        c = p.createConstraint(
            self.links[-1], -1, drone_id, -1, p.JOINT_POINT2POINT,
            [0, 0, 0], half, drone_attach_local.tolist(), physicsClientId=cid,
        )  # fmt: skip
        p.changeConstraint(c, maxForce=1e4, physicsClientId=cid)
        self.drone_attach_local = drone_attach_local
        self.v_prev = np.zeros((self.n, 3))
        self.f_element = np.zeros(3)  # force of the element on the rover (world)
        self.f_drone = np.zeros(3)  # force of the tether on the drone (world)
        self.seg_tension = np.zeros(self.n)
        self.drag = np.zeros((self.n, 3))
        self.read_velocities()

    # -- geometry -------------------------------------------------------------------------
    def read_velocities(self) -> None:
        for i, b in enumerate(self.links):
            self.v_prev[i] = p.getBaseVelocity(b, physicsClientId=self.cid)[0]

    def first_end(self) -> tuple[tuple, tuple]:
        """Position and velocity of the chain's rover end P_0 (plain tuples: hot path)."""
        cid = self.cid
        (x, y, z), q = p.getBasePositionAndOrientation(self.links[0], physicsClientId=cid)
        (vx, vy, vz), (wx, wy, wz) = p.getBaseVelocity(self.links[0], physicsClientId=cid)
        m = p.getMatrixFromQuaternion(q)
        h = -0.5 * self.seg
        rx, ry, rz = m[2] * h, m[5] * h, m[8] * h
        return (
            (x + rx, y + ry, z + rz),
            (vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx),
        )

    def points(self, anchor: np.ndarray) -> np.ndarray:
        """(N + 1, 3) joint points for rendering: the anchor-side end, the link joints (mean of
        the two links' ends, they differ by the solver's error), the drone-side end."""
        ends = []
        for b in self.links:
            pos, q = p.getBasePositionAndOrientation(b, physicsClientId=self.cid)
            z = _rot(q)[:, 2] * (0.5 * self.seg)
            ends.append((np.asarray(pos) - z, np.asarray(pos) + z))
        pts = [ends[0][0]]
        for i in range(self.n - 1):
            pts.append(0.5 * (ends[i][1] + ends[i + 1][0]))
        pts.append(ends[-1][1])
        return np.array(pts)

    # -- forces ---------------------------------------------------------------------------
    def drone_end(self) -> tuple[tuple, tuple]:
        """Position and velocity of the drone's attachment point D (plain tuples)."""
        cid, r = self.cid, self.drone_attach_local
        (x, y, z), q = p.getBasePositionAndOrientation(self.drone_id, physicsClientId=cid)
        (vx, vy, vz), (wx, wy, wz) = p.getBaseVelocity(self.drone_id, physicsClientId=cid)
        m = p.getMatrixFromQuaternion(q)
        rx = m[0] * r[0] + m[1] * r[1] + m[2] * r[2]
        ry = m[3] * r[0] + m[4] * r[1] + m[5] * r[2]
        rz = m[6] * r[0] + m[7] * r[1] + m[8] * r[2]
        return (
            (x + rx, y + ry, z + rz),
            (vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx),
        )

    def apply_element(self, rover_id: int, anchor, anchor_vel) -> None:
        """Compute the Kelvin-Voigt force and apply it to the rover and the first link."""
        p0 = self.first_end()[0]
        dx, dy, dz = p0[0] - anchor[0], p0[1] - anchor[1], p0[2] - anchor[2]
        dist = (dx * dx + dy * dy + dz * dz) ** 0.5
        if dist < 1e-9:
            self.f_element = np.zeros(3)
            return
        tension = self.p.stiffness * dist
        if self.p.damping > 0:
            d, vd = self.drone_end()
            ex, ey, ez = d[0] - anchor[0], d[1] - anchor[1], d[2] - anchor[2]
            span = (ex * ex + ey * ey + ez * ez) ** 0.5
            if span > self.p.length:
                rate = (
                    (vd[0] - anchor_vel[0]) * ex
                    + (vd[1] - anchor_vel[1]) * ey
                    + (vd[2] - anchor_vel[2]) * ez
                ) / span
                tension += self.p.damping * rate
        tension = max(tension, 0.0)
        s = tension / dist
        f = (s * dx, s * dy, s * dz)
        self.f_element = np.array(f)
        cid = self.cid
        p.applyExternalForce(
            self.links[0], -1, (-f[0], -f[1], -f[2]), p0, p.WORLD_FRAME, physicsClientId=cid
        )
        p.applyExternalForce(rover_id, -1, f, anchor, p.WORLD_FRAME, physicsClientId=cid)

    def apply_drag(self, rho: float, air_velocity) -> None:
        """Cross-flow drag 0.5 rho C_d (diameter seg) |v_n| v_n on each link, at its centre, in
        still air (``air_velocity`` None) too: it is what calms a light slack tether."""
        if self.p.drag_coefficient <= 0:
            return
        cid = self.cid
        k = 0.5 * rho * self.p.drag_coefficient * self.p.diameter * self.seg
        ax_, ay_, az_ = (0.0, 0.0, 0.0) if air_velocity is None else tuple(air_velocity)
        for i, b in enumerate(self.links):
            pos, q = p.getBasePositionAndOrientation(b, physicsClientId=cid)
            m = p.getMatrixFromQuaternion(q)
            v = self.v_prev[i]
            rx, ry, rz = ax_ - v[0], ay_ - v[1], az_ - v[2]
            along = rx * m[2] + ry * m[5] + rz * m[8]
            nx, ny, nz = rx - along * m[2], ry - along * m[5], rz - along * m[8]
            s = k * (nx * nx + ny * ny + nz * nz) ** 0.5
            f = (s * nx, s * ny, s * nz)
            self.drag[i] = f
            p.applyExternalForce(b, -1, f, pos, p.WORLD_FRAME, physicsClientId=cid)

    def after_step(self) -> None:
        """Walk the momentum balance from the rover end: segment tensions, force on drone."""
        cid, m, inv_dt = self.cid, self.m, 1.0 / self.dt
        contact = {}
        for cp in p.getContactPoints(bodyA=self.ground_id, physicsClientId=cid):
            # the plane is body A: the force on the link (body B) is minus the one on A
            fn = np.asarray(cp[7]) * cp[9]
            fn += cp[10] * np.asarray(cp[11]) + cp[12] * np.asarray(cp[13])
            contact[cp[2]] = contact.get(cp[2], 0.0) - fn
        fpx, fpy, fpz = -self.f_element  # force on link 0 from the element
        gz = self.g[2] * m
        drag = self.drag
        for i, b in enumerate(self.links):
            v = p.getBaseVelocity(b, physicsClientId=cid)[0]
            vp = self.v_prev[i]
            fx = m * (v[0] - vp[0]) * inv_dt - fpx - drag[i, 0]
            fy = m * (v[1] - vp[1]) * inv_dt - fpy - drag[i, 1]
            fz = m * (v[2] - vp[2]) * inv_dt - fpz - gz - drag[i, 2]
            if b in contact:
                fx, fy, fz = fx - contact[b][0], fy - contact[b][1], fz - contact[b][2]
            mat = p.getMatrixFromQuaternion(
                p.getBasePositionAndOrientation(b, physicsClientId=cid)[1]
            )
            ax, ay, az = mat[2], mat[5], mat[8]
            self.seg_tension[i] = 0.5 * ((fx - fpx) * ax + (fy - fpy) * ay + (fz - fpz) * az)
            self.v_prev[i] = v
            fpx, fpy, fpz = -fx, -fy, -fz
        self.f_drone = np.array((fpx, fpy, fpz))  # = -(force on the last link from the drone)
