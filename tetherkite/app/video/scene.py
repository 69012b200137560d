"""The 3-D scene of the mission video: one private DIRECT pybullet client that poses the recorded
states and renders them, and the auto-framing chase camera that looks at them.

A pybullet client cannot be shared between processes, so each render worker builds its own
``Scene``. The renderer is the ``eglRenderer`` plugin (OpenGL over the machine's EGL, Mesa in
software where there is no GPU) when it loads, ER_TINY_RENDERER (the CPU rasteriser, 2-4x slower)
otherwise. ``getCameraImage`` is called with ``ER_NO_SEGMENTATION_MASK``: the mask is a second
render pass we never use (29 instead of 52 ms a 640x480 frame here).

The vehicles are drawn from primitives, not from the simulator's URDFs, so that they read as a
quadrotor (two crossed arms, four rotor discs, the front pair red) and as a wheeled rover (body,
two drive wheels, a caster, the tether mast). Each comes in a ladder of sizes (ratio ``LADDER``):
when the camera pulls back to hold a long tether, a larger copy is shown so neither vehicle is ever
drawn smaller than ``MIN_PX`` pixels across.
"""

from __future__ import annotations

import math
import os
import pkgutil
from dataclasses import dataclass

import numpy as np
import pybullet as p

from tetherkite.common.frames import quat_z_onto

TETHER_RADIUS = 0.015  # m: thicker than a real tether so it stays visible at 640x480
FOV_DEG = 50.0  # vertical field of view
NEAR, FAR = 0.05, 300.0
PITCH_DEG = 40.0  # the camera looks down this much: the drone's arms and rotors read from above
MIN_PX = {"drone": 40.0, "rover": 30.0}  # px across at least (the issue asks 24 at 640x480)
LADDER = 1.25  # size ratio between successive copies of a vehicle
LEVELS = 14  # copies: up to LADDER**13 = 18x the true size
DRONE_SPAN = 0.34  # m across, rotor tip to rotor tip (the paper drone's 0.3 m frame)
ROVER_SPAN = 0.20  # m, length of the rover's body
ROVER_AXLE = 0.033  # m: the rover's origin is on its axle, a wheel radius above the ground
PARK = (0.0, 0.0, -500.0)  # where a vehicle waits until first posed: far below the ground
GRID_HALF = 30  # the 1 m grid spans +-30 m


def tension_colour(tension: float, t_ref: float) -> tuple[float, float, float, float]:
    """RGBA of a tether segment: grey when slack, green near T_ref, red at 2 T_ref and above."""
    if tension <= 1e-3:
        return (0.55, 0.55, 0.55, 1.0)
    x = float(np.clip(tension / (2.0 * t_ref), 0.0, 1.0))
    if x < 0.5:  # blue -> green up to T_ref
        return (0.1, 2 * x, 1.0 - 2 * x, 1.0)
    return (2 * (x - 0.5), 1.0 - 2 * (x - 0.5), 0.0, 1.0)  # green -> red


# ---------------------------------------------------------------------------------------------
# camera: all frames at once, in the parent, so every worker sees the same smooth path


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """OpenGL view matrix (row-major 4x4) from eye to target, z up (as gluLookAt)."""
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, (0.0, 0.0, 1.0))
    s = s / max(np.linalg.norm(s), 1e-9)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(width: int, height: int) -> np.ndarray:
    """OpenGL projection matrix (row-major 4x4), as pybullet's computeProjectionMatrixFOV."""
    f = 1.0 / math.tan(math.radians(FOV_DEG) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f * height / width, f
    m[2, 2], m[2, 3] = (FAR + NEAR) / (NEAR - FAR), 2 * FAR * NEAR / (NEAR - FAR)
    m[3, 2] = -1.0
    return m


def project(points: np.ndarray, view: np.ndarray, proj: np.ndarray, width: int, height: int):
    """Pixel coordinates (N, 2) of world points (N, 3) and whether each is in front of the
    camera."""
    h = np.c_[points, np.ones(len(points))] @ (proj @ view).T
    front = h[:, 3] > NEAR
    w = np.where(front, h[:, 3], 1.0)
    px = np.c_[(h[:, 0] / w + 1) * 0.5 * width, (1 - h[:, 1] / w) * 0.5 * height]
    return px, front


def _smooth(x: np.ndarray, tau: float) -> np.ndarray:
    """Zero-phase exponential smoothing (forward then backward) along axis 0: no lag, since
    every frame is known before the first is drawn."""
    g = 1.0 / max(tau, 1.0)
    y = np.array(x, dtype=float)
    for i in range(1, len(y)):
        y[i] = y[i - 1] + g * (y[i] - y[i - 1])
    for i in range(len(y) - 2, -1, -1):
        y[i] = y[i + 1] + g * (y[i] - y[i + 1])
    return y


@dataclass(frozen=True)
class Shot:
    """The camera of every frame: view matrices and eyes, and which size of each vehicle."""

    views: np.ndarray  # (n, 4, 4) row-major
    eyes: np.ndarray  # (n, 3)
    drone_level: np.ndarray  # (n,) int
    rover_level: np.ndarray  # (n,) int


def chase_camera(
    rover: np.ndarray,
    drone: np.ndarray,
    tether: np.ndarray,
    width: int,
    height: int,
    tau_frames: float = 12.0,
) -> Shot:
    """A chase camera keeping the drone, the rover and every tether point in frame.

    The camera looks side-on at the rover-drone line (so the tether's catenary shows) from
    ``PITCH_DEG`` above. Its target is the centre of the points' bounding box, smoothed; its
    distance is what the smoothed target needs to hold the points' bounding sphere, counting the
    offset between the smoothed and the true centre, so the framing is smooth and never loses a
    vehicle: the smoothed distance is never allowed below the needed one.
    """
    n = len(rover)
    pts = np.concatenate([rover[:, None, :], drone[:, None, :], tether], axis=1)
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    centre = 0.5 * (lo + hi)
    target = _smooth(centre, tau_frames)
    # bounding sphere about the smoothed target, plus room for the (enlarged) vehicles
    radius = np.linalg.norm(pts - target[:, None, :], axis=2).max(axis=1) + 0.35
    half = math.radians(FOV_DEG) / 2
    half_h = math.atan(math.tan(half) * width / height)
    need = radius / math.sin(min(half, half_h)) * 1.15  # a margin: the HUD owns the corners
    dist = np.maximum(_smooth(need, 2 * tau_frames), need)
    # azimuth: side-on to the horizontal rover->drone line, on the side nearest the last one
    d = drone[:, :2] - rover[:, :2]
    heading = np.arctan2(d[:, 1], d[:, 0])
    flat = np.linalg.norm(d, axis=1) < 0.3  # drone nearly overhead: keep the previous azimuth
    az = np.empty(n)
    prev = -math.pi / 2 + (heading[0] if not flat[0] else 0.0)
    for i in range(n):
        if not flat[i]:
            cands = (heading[i] - math.pi / 2, heading[i] + math.pi / 2)
            prev = min(
                (prev + math.remainder(c - prev, 2 * math.pi) for c in cands),
                key=lambda a, pv=prev: abs(a - pv),
            )
        az[i] = prev
    az = _smooth(az, 3 * tau_frames)
    pitch = math.radians(PITCH_DEG)
    offset = np.c_[np.cos(az) * math.cos(pitch), np.sin(az) * math.cos(pitch)]
    eyes = target + dist[:, None] * np.c_[offset, np.full(n, math.sin(pitch))]
    views = np.stack([look_at(eyes[i], target[i]) for i in range(n)])
    # px per metre at a vehicle = height / (2 depth tan(half))
    fwd = -views[:, 2, :3]
    levels = []
    for pos, span, kind in ((drone, DRONE_SPAN, "drone"), (rover, ROVER_SPAN, "rover")):
        depth = np.maximum(np.einsum("ij,ij->i", pos - eyes, fwd), NEAR)
        # the size scales with the frame height: MIN_PX holds at 480 rows
        px = span * 480.0 / (2 * depth * math.tan(half))
        lvl = np.ceil(np.log(np.maximum(MIN_PX[kind] / px, 1.0)) / math.log(LADDER) - 1e-9)
        levels.append(np.clip(lvl, 0, LEVELS - 1).astype(int))
    return Shot(views, eyes, levels[0], levels[1])


# ---------------------------------------------------------------------------------------------
# the scene


# parts: (shape, size, position, orientation rpy, rgba); sizes are half extents for boxes,
# (radius, length) for cylinders, (radius,) for spheres; metres at scale 1
_RED, _GREY, _DARK = (0.9, 0.15, 0.1, 1), (0.75, 0.75, 0.78, 1), (0.15, 0.15, 0.17, 1)
DRONE_PARTS = [
    ("box", (0.05, 0.05, 0.022), (0, 0, 0), (0, 0, 0), (0.2, 0.22, 0.25, 1)),
    ("box", (0.17, 0.011, 0.008), (0, 0, 0.005), (0, 0, math.pi / 4), _DARK),
    ("box", (0.17, 0.011, 0.008), (0, 0, 0.005), (0, 0, -math.pi / 4), _DARK),
] + [
    ("cyl", (0.062, 0.006), (sx * 0.12, sy * 0.12, 0.022), (0, 0, 0), _RED if sx > 0 else _GREY)
    for sx in (1, -1)
    for sy in (1, -1)
]
_WHEEL = (math.pi / 2, 0, 0)
ROVER_PARTS = [
    ("box", (0.10, 0.07, 0.045), (-0.032, 0, 0.07), (0, 0, 0), (0.15, 0.35, 0.85, 1)),
    ("box", (0.02, 0.05, 0.012), (0.06, 0, 0.1), (0, 0, 0), (0.95, 0.8, 0.1, 1)),  # front bumper
    ("cyl", (0.045, 0.025), (0, 0.09, 0), _WHEEL, _DARK),
    ("cyl", (0.045, 0.025), (0, -0.09, 0), _WHEEL, _DARK),
    ("sphere", (0.02,), (-0.11, 0, -0.025), (0, 0, 0), _DARK),
    ("cyl", (0.01, 0.06), (-0.032, 0, 0.14), (0, 0, 0), (0.95, 0.8, 0.1, 1)),  # tether mast
]


class Scene:
    """Rover, drone, ground grid, goal and tether segments in a fresh DIRECT client."""

    def __init__(
        self,
        segments: int,
        segment_length: float,
        width: int,
        height: int,
        goal: tuple[float, float] | None = None,
        anchor_capsules: int = 1,
    ):
        """``anchor_capsules``: capsules along the first span (the rover's anchor to the first
        joint: the elastic element and the first link), which with a winch carries the line paid
        out beyond the chain and can be metres long (``tetherkite.sim.winch``): enough capsules
        of ``segment_length`` to cover its longest stretch."""
        self.width, self.height = width, height
        self.client = p.connect(p.DIRECT)
        self.renderer, self.renderer_name = p.ER_TINY_RENDERER, "tiny"
        egl = pkgutil.get_loader("eglRenderer")
        if egl is not None and os.environ.get("TETHERKITE_NO_EGL") != "1":
            plugin = p.loadPlugin(
                egl.get_filename(), "_eglRendererPlugin", physicsClientId=self.client
            )
            if plugin >= 0:
                self.renderer, self.renderer_name = p.ER_BULLET_HARDWARE_OPENGL, "egl"
        c = self.client
        # no shadow pass: it costs a render of its own per frame in software GL
        p.configureDebugVisualizer(p.COV_ENABLE_SHADOWS, 0, physicsClientId=c)
        self.proj = perspective(width, height).T.flatten().tolist()  # column-major for pybullet
        self.backdrop = Backdrop(width, height)
        self._bg: np.ndarray | None = None  # the renderer's clear colour, RGBA
        if goal is not None:
            self._goal(goal)
        # one body per vehicle, rebuilt at another size when the framing asks (rare, as the
        # camera's distance is smooth): parked copies would still cost the renderer vertices
        self._parts = {"drone": (DRONE_PARTS, 0.0), "rover": (ROVER_PARTS, ROVER_AXLE)}
        self._bodies = {kind: self._vehicle(*self._parts[kind][:1], 1.0, self._parts[kind][1])
                        for kind in self._parts}  # fmt: skip
        self._shown = {"drone": 0, "rover": 0}
        shape = p.createVisualShape(
            p.GEOM_CAPSULE,
            radius=TETHER_RADIUS,
            length=max(segment_length, 1e-3),
            rgbaColor=(0.5, 0.5, 0.5, 1),
            physicsClientId=c,
        )
        self._first = max(1, int(anchor_capsules))
        self.segments = [
            p.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, physicsClientId=c)
            for _ in range(segments + self._first - 1)
        ]
        self._colours: list[tuple | None] = [None] * len(self.segments)

    def _shape(self, kind: str, size, rgba, scale: float, at=(0, 0, 0)) -> int:
        kw = {"rgbaColor": rgba, "visualFramePosition": at, "physicsClientId": self.client}
        if kind == "box":
            return p.createVisualShape(p.GEOM_BOX, halfExtents=[s * scale for s in size], **kw)
        if kind == "cyl":
            return p.createVisualShape(
                p.GEOM_CYLINDER, radius=size[0] * scale, length=size[1] * scale, **kw
            )
        return p.createVisualShape(p.GEOM_SPHERE, radius=size[0] * scale, **kw)

    def _vehicle(self, parts, scale: float, ground: float = 0.0) -> int:
        """One rigid body of primitive parts (a fixed link per part after the first), enlarged
        ``scale`` times about the point ``ground`` metres below its origin (the rover's wheels
        keep touching the ground)."""
        lift = ground * (scale - 1)
        at_all = [(x * scale, y * scale, z * scale + lift) for x, y, z in (q[2] for q in parts)]
        shapes = [self._shape(k, size, rgba, scale) for k, size, _, _, rgba in parts[1:]]
        kind, size, _, _, rgba = parts[0]
        shapes.insert(0, self._shape(kind, size, rgba, scale, at_all[0]))
        n = len(parts) - 1
        return p.createMultiBody(
            baseMass=0,
            baseVisualShapeIndex=shapes[0],
            basePosition=PARK,
            linkMasses=[0] * n,
            linkCollisionShapeIndices=[-1] * n,
            linkVisualShapeIndices=shapes[1:],
            linkPositions=at_all[1:],
            linkOrientations=[p.getQuaternionFromEuler(part[3]) for part in parts[1:]],
            linkInertialFramePositions=[(0, 0, 0)] * n,
            linkInertialFrameOrientations=[(0, 0, 0, 1)] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[p.JOINT_FIXED] * n,
            linkJointAxis=[(0, 0, 1)] * n,
            physicsClientId=self.client,
        )

    def _goal(self, goal: tuple[float, float]) -> None:
        """The rover's goal: a flag pole with a flag and a ring on the ground."""
        c = self.client
        x, y = goal
        parts = [
            (p.GEOM_CYLINDER, {"radius": 0.02, "length": 1.0}, (x, y, 0.5), (0.95, 0.95, 0.95, 1)),
            (p.GEOM_BOX, {"halfExtents": (0.2, 0.01, 0.12)}, (x + 0.2, y, 0.88), (1, 0.5, 0, 1)),
            (p.GEOM_CYLINDER, {"radius": 0.3, "length": 0.004}, (x, y, 0.002), (1, 0.5, 0, 1)),
        ]
        for geom, kw, pos, rgba in parts:
            shape = p.createVisualShape(geom, rgbaColor=rgba, physicsClientId=c, **kw)
            p.createMultiBody(
                baseMass=0, baseVisualShapeIndex=shape, basePosition=pos, physicsClientId=c
            )

    def _show(self, kind: str, level: int, pos, quat) -> None:
        c = self.client
        level = int(np.clip(level, 0, LEVELS - 1))
        if self._shown[kind] != level:
            p.removeBody(self._bodies[kind], physicsClientId=c)
            parts, ground = self._parts[kind]
            self._bodies[kind] = self._vehicle(parts, LADDER**level, ground)
            self._shown[kind] = level
        p.resetBasePositionAndOrientation(self._bodies[kind], pos, quat, physicsClientId=c)

    def pose(
        self,
        rover_pos,
        rover_quat,
        drone_pos,
        drone_quat,
        points,
        seg_tension,
        t_ref,
        levels=(0, 0),
    ) -> None:
        """Place the vehicles (the copy of size ``levels`` = (drone, rover)) and the tether's
        segments (capsules along each segment, coloured by tension)."""
        c = self.client
        self._show("drone", int(levels[0]), drone_pos, drone_quat)
        self._show("rover", int(levels[1]), rover_pos, rover_quat)
        for k, body in enumerate(self.segments):
            # capsules 0 .. first-1 share the first span, evenly; the rest one chain link each
            i, part = (0, k) if k < self._first else (k - self._first + 1, 0)
            a, b = np.asarray(points[i], float), np.asarray(points[i + 1], float)
            if i == 0 and self._first > 1:
                a, b = a + (b - a) * part / self._first, a + (b - a) * (part + 1) / self._first
            p.resetBasePositionAndOrientation(
                body, 0.5 * (a + b), _capsule_orientation(b - a), physicsClientId=c
            )
            colour = tension_colour(float(seg_tension[i]) if i < len(seg_tension) else 0.0, t_ref)
            if colour != self._colours[k]:  # changeVisualShape is not free: only on change
                p.changeVisualShape(body, -1, rgbaColor=colour, physicsClientId=c)
                self._colours[k] = colour

    def render(self, view: np.ndarray) -> np.ndarray:
        """The current scene seen through ``view`` (row-major 4x4) as RGBA uint8 (h, w, 4)."""
        _, _, rgba, _, _ = p.getCameraImage(
            self.width,
            self.height,
            view.T.flatten().tolist(),
            self.proj,
            renderer=self.renderer,
            flags=p.ER_NO_SEGMENTATION_MASK,
            shadow=0,
            physicsClientId=self.client,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)

    def frame(self, view: np.ndarray) -> np.ndarray:
        """The frame as BGR uint8: the rendered bodies over the ground and sky of ``Backdrop``.

        The ground is not a body: a plane covering half the picture doubles the software
        renderer's time (its fragment shader runs for every ground pixel: 36 -> 69 ms here), so
        the renderer draws the bodies over its clear colour and every pixel still of that colour
        is taken from the backdrop (bodies always stand above the ground, so nothing it hides
        can show)."""
        import cv2

        if self._bg is None:  # the clear colour: a view of the empty sky far above the scene
            sky = look_at(np.array([0.0, 0.0, 1000.0]), np.array([1.0, 0.0, 2000.0]))
            self._bg = self.render(sky)[self.height // 2, self.width // 2].copy()
        rgba = self.render(view)
        out = self.backdrop.draw(view)
        clear = cv2.inRange(rgba, self._bg, self._bg)
        cv2.copyTo(cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGR), cv2.bitwise_not(clear), out)
        return out

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)


class Backdrop:
    """Sky and ground with a 1 m grid, drawn in 2-D for a camera without roll whose pitch is
    ``PITCH_DEG``: the horizon is then a fixed row, so the sky and the ground's shading are
    drawn once and only the grid's lines are projected per frame."""

    SKY_TOP, SKY_LOW = np.array((235, 200, 160), float), np.array((245, 232, 215), float)
    GROUND_NEAR, GROUND_FAR = np.array((95, 140, 110), float), np.array((170, 195, 180), float)
    MINOR, MAJOR = (80, 115, 90), (55, 80, 62)

    def __init__(self, width: int, height: int):
        self.width, self.height = width, height
        self.proj = perspective(width, height)
        half = math.radians(FOV_DEG) / 2
        horizon = height / 2 * (1 - math.tan(math.radians(PITCH_DEG)) / math.tan(half))
        self.horizon = int(np.clip(round(horizon), 0, height))
        base = np.empty((height, width, 3), np.uint8)
        rows = np.arange(height, dtype=float)
        sky = np.clip(rows / max(self.horizon, 1), 0, 1)[:, None]
        ground = np.clip((rows - self.horizon) / max(height - self.horizon, 1), 0, 1)[:, None]
        colour = np.where(
            (rows < self.horizon)[:, None],
            self.SKY_TOP + sky * (self.SKY_LOW - self.SKY_TOP),
            self.GROUND_FAR + np.sqrt(ground) * (self.GROUND_NEAR - self.GROUND_FAR),
        )
        base[:] = colour.astype(np.uint8)[:, None, :]
        self.base = base
        k = np.arange(-GRID_HALF, GRID_HALF + 1, dtype=float)
        g = float(GRID_HALF)
        ends = [np.c_[np.full_like(k, -g), k, 0 * k, np.full_like(k, g), k, 0 * k]]
        ends.append(np.c_[k, np.full_like(k, -g), 0 * k, k, np.full_like(k, g), 0 * k])
        self.lines = np.concatenate(ends).reshape(-1, 2, 3)  # (L, 2 ends, xyz)
        self.major = np.tile(k % 5 == 0, 2)

    def draw(self, view: np.ndarray) -> np.ndarray:
        import cv2

        out = self.base.copy()
        # camera-space ends; clip each line to the half-space in front of the camera
        cam = self.lines @ view[:3, :3].T + view[:3, 3]
        depth = -cam[..., 2]
        near = 0.2
        ca, cb = cam[:, 0], cam[:, 1]
        da, db = depth[:, :1], depth[:, 1:]
        keep = (da[:, 0] > near) | (db[:, 0] > near)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(da < near, ca + (near - da) / (db - da) * (cb - ca), ca)
            b = np.where(db < near, cb + (near - db) / (da - db) * (ca - cb), cb)
        seg = np.stack([a, b], axis=1)[keep]
        major = self.major[keep]
        h = np.concatenate([seg, np.ones(seg.shape[:2] + (1,))], axis=2) @ self.proj.T
        px = np.stack(
            [
                (h[..., 0] / h[..., 3] + 1) * 0.5 * self.width,
                (1 - h[..., 1] / h[..., 3]) * 0.5 * self.height,
            ],
            axis=-1,
        )
        px = np.round(px * 16).astype(np.int32)  # 4 fractional bits: lines do not jump pixels
        px = np.clip(px, -(2**24), 2**24)
        for sel, colour in ((~major, self.MINOR), (major, self.MAJOR)):
            if sel.any():
                cv2.polylines(out, list(px[sel]), False, colour, 1, cv2.LINE_AA, shift=4)
        out[: self.horizon] = self.base[: self.horizon]  # lines never reach above the horizon
        return out


def _capsule_orientation(v: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) laying a capsule (its axis is z) along v; upright if v is 0."""
    n = float(np.linalg.norm(v))
    return (0.0, 0.0, 0.0, 1.0) if n < 1e-9 else quat_z_onto(v / n)
