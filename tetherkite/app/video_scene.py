"""The 3-D scene of the mission video: one private DIRECT pybullet client that poses the recorded
states and renders them from a chase camera.

A pybullet client cannot be shared between processes, so each render worker builds its own
``Scene``. The renderer is the ``eglRenderer`` plugin (OpenGL over the machine's EGL, Mesa in
software where there is no GPU: about 43 ms a 640x480 frame) when it loads, ER_TINY_RENDERER
(the CPU rasteriser, 2-4x slower) otherwise.
"""

from __future__ import annotations

import math
import pkgutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from tetherkite.common.frames import quat_z_onto
from tetherkite.common.urdf import DRONE_URDF, ROVER_URDF
from tetherkite.sim.vehicles import asset_path

TETHER_RADIUS = 0.015  # m: thicker than a real tether so it stays visible at 640x480
FOV_DEG = 60.0


def tension_colour(tension: float, t_ref: float) -> tuple[float, float, float, float]:
    """RGBA of a tether segment: grey when slack, green near T_ref, red at 2 T_ref and above."""
    if tension <= 1e-3:
        return (0.55, 0.55, 0.55, 1.0)
    x = float(np.clip(tension / (2.0 * t_ref), 0.0, 1.0))
    if x < 0.5:  # blue -> green up to T_ref
        return (0.1, 2 * x, 1.0 - 2 * x, 1.0)
    return (2 * (x - 0.5), 1.0 - 2 * (x - 0.5), 0.0, 1.0)  # green -> red


@dataclass(frozen=True)
class Camera:
    """A chase camera: looks at ``target`` from ``distance`` at ``yaw``/``pitch`` (degrees)."""

    target: tuple[float, float, float]
    distance: float
    yaw: float
    pitch: float


def chase_cameras(rover: np.ndarray, drone: np.ndarray, tau_frames: float = 8.0) -> list[Camera]:
    """One camera per frame keeping both vehicles in view, smoothed over time.

    The target is the midpoint of rover and drone and the distance grows with their separation
    so both stay inside the field of view; an exponential filter (time constant ``tau_frames``)
    stops the picture jittering. Computed once for all frames, before the frames are split among
    workers, so every worker sees the same smooth path.
    """
    gain = 1.0 / max(tau_frames, 1.0)
    mid = 0.5 * (rover + drone)
    span = np.linalg.norm(drone - rover, axis=1)
    # a 60 deg field of view holds a span s at a distance of about s / (2 tan 30 deg) = 0.87 s
    want_dist = 1.5 + 1.3 * span
    cams, tgt, dist = [], mid[0].copy(), float(want_dist[0])
    for i in range(len(mid)):
        tgt += gain * (mid[i] - tgt)
        dist += gain * (float(want_dist[i]) - dist)
        cams.append(Camera((float(tgt[0]), float(tgt[1]), float(tgt[2])), dist, 45.0, -18.0))
    return cams


class Scene:
    """Rover, drone, ground and tether segments in a fresh DIRECT client."""

    def __init__(
        self,
        segments: int,
        segment_length: float,
        width: int,
        height: int,
        drone_variant: str = "paper",
    ):
        self.width, self.height = width, height
        self.client = p.connect(p.DIRECT)
        self.renderer, self.renderer_name = p.ER_TINY_RENDERER, "tiny"
        egl = pkgutil.get_loader("eglRenderer")
        if egl is not None:
            plugin = p.loadPlugin(
                egl.get_filename(), "_eglRendererPlugin", physicsClientId=self.client
            )
            if plugin >= 0:
                self.renderer, self.renderer_name = p.ER_BULLET_HARDWARE_OPENGL, "egl"
        c = self.client
        p.configureDebugVisualizer(p.COV_ENABLE_SHADOWS, 1, physicsClientId=c)
        self._ground()
        self.rover = self._body(asset_path(ROVER_URDF), (0.3, 0.25, 0.12), (0.2, 0.3, 0.8, 1))
        self.drone = self._body(
            asset_path(DRONE_URDF[drone_variant]), (0.3, 0.3, 0.06), (0.85, 0.2, 0.2, 1)
        )
        shape = p.createVisualShape(
            p.GEOM_CAPSULE,
            radius=TETHER_RADIUS,
            length=max(segment_length, 1e-3),
            rgbaColor=(0.5, 0.5, 0.5, 1),
            physicsClientId=c,
        )
        self.segments = [
            p.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, physicsClientId=c)
            for _ in range(segments)
        ]

    def _ground(self) -> None:
        c = self.client
        tile = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=(50, 50, 0.01),
            rgbaColor=(0.55, 0.62, 0.5, 1),
            physicsClientId=c,
        )
        p.createMultiBody(
            baseMass=0, baseVisualShapeIndex=tile, basePosition=(0, 0, -0.01), physicsClientId=c
        )
        # a 1 m grid of thin lines so motion reads against the ground
        line = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=(10, 0.006, 0.001),
            rgbaColor=(0.4, 0.45, 0.38, 1),
            physicsClientId=c,
        )
        quarter = p.getQuaternionFromEuler((0, 0, math.pi / 2))
        for k in range(-10, 11):
            p.createMultiBody(
                baseMass=0, baseVisualShapeIndex=line, basePosition=(0, k, 0.001), physicsClientId=c
            )
            p.createMultiBody(
                baseMass=0,
                baseVisualShapeIndex=line,
                basePosition=(k, 0, 0.001),
                baseOrientation=quarter,
                physicsClientId=c,
            )

    def _body(self, urdf: Path, box: tuple[float, float, float], rgba) -> int:
        """The vehicle's URDF, or a box of its size and colour if pybullet cannot load it."""
        try:
            return p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=self.client)
        except p.error:
            pass
        shape = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[b / 2 for b in box],
            rgbaColor=rgba,
            physicsClientId=self.client,
        )
        return p.createMultiBody(
            baseMass=0, baseVisualShapeIndex=shape, physicsClientId=self.client
        )

    def pose(
        self, rover_pos, rover_quat, drone_pos, drone_quat, points, seg_tension, t_ref
    ) -> None:
        """Place the vehicles and the tether's segments (capsules along each segment)."""
        c = self.client
        p.resetBasePositionAndOrientation(self.rover, rover_pos, rover_quat, physicsClientId=c)
        p.resetBasePositionAndOrientation(self.drone, drone_pos, drone_quat, physicsClientId=c)
        for i, body in enumerate(self.segments):
            a, b = np.asarray(points[i], float), np.asarray(points[i + 1], float)
            p.resetBasePositionAndOrientation(
                body, 0.5 * (a + b), _capsule_orientation(b - a), physicsClientId=c
            )
            tension = float(seg_tension[i]) if i < len(seg_tension) else 0.0
            p.changeVisualShape(
                body, -1, rgbaColor=tension_colour(tension, t_ref), physicsClientId=c
            )

    def render(self, cam: Camera) -> np.ndarray:
        """The current scene as an RGB uint8 image (height, width, 3)."""
        c = self.client
        view = p.computeViewMatrixFromYawPitchRoll(
            cam.target, cam.distance, cam.yaw, cam.pitch, 0, 2, physicsClientId=c
        )
        proj = p.computeProjectionMatrixFOV(
            FOV_DEG, self.width / self.height, 0.05, 200, physicsClientId=c
        )
        _, _, rgba, _, _ = p.getCameraImage(
            self.width, self.height, view, proj, renderer=self.renderer, shadow=1, physicsClientId=c
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3]

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)


def _capsule_orientation(v: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) laying a capsule (its axis is z) along v; upright if v is 0."""
    n = float(np.linalg.norm(v))
    return (0.0, 0.0, 0.0, 1.0) if n < 1e-9 else quat_z_onto(v / n)
