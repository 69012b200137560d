"""The firmware's own outer loops for the non-OFFBOARD modes (pure functions, ENU/paper frame).

OFFBOARD flies the paper's way: constant collective from the commanded thrust, no altitude loop.
The firmware's own modes need one:

- LAND and the default failsafe: level (phi = theta = 0), hold heading, and track a vertical
  speed of -land_speed with a PI loop on the collective (:class:`VerticalSpeedLoop`);
- LOITER (the loiter-like hold): hold the 3-D position where the mode was engaged with a PID on
  position (tilt from the horizontal acceleration wanted, small-angle inverse of Eq. 2/Eq. 3)
  and the same vertical loop; the integrators learn the tether's pull, so it leans against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class VerticalSpeedLoop:
    """Collective F [N] from a vertical-speed error: F = F_0 + m (k_p e + k_i integral(e)) / c.

    ``F_0`` is the collective in force when the loop starts (bumpless), ``c`` = cos(tilt)
    compensates the tilted thrust. The integral is clamped to keep F within [0, F_max].
    """

    mass: float
    k_p: float
    k_i: float
    f0: float
    integral: float = 0.0

    def update(self, vz_target: float, vz: float, dt: float, tilt_cos: float, f_max: float):
        e = vz_target - vz
        self.integral += e * dt
        lim = f_max / max(self.mass * max(self.k_i, 1e-9), 1e-9)
        self.integral = float(np.clip(self.integral, -lim, lim))
        f = self.f0 + self.mass * (self.k_p * e + self.k_i * self.integral)
        return float(np.clip(f / max(tilt_cos, 0.5), 0.0, f_max))


@dataclass
class PositionHold:
    """Loiter: PID on position. Returns (phi_d, theta_d) and a vertical-speed target.

    Horizontal acceleration wanted a = k_p (p_d - p) - k_d v + k_i integral(p_d - p) in W; in the
    yaw-aligned frame the small-angle Eq. 3 gives a_x' = g theta, a_y' = -g phi.
    """

    target: np.ndarray
    k_p: float = 1.5
    k_d: float = 2.0
    k_i: float = 0.4
    k_z: float = 1.5
    g: float = 9.81
    integral: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def update(self, pos, vel, psi: float, dt: float, max_tilt: float):
        err = self.target[:2] - np.asarray(pos[:2])
        self.integral = np.clip(self.integral + err * dt, -3.0, 3.0)
        a = self.k_p * err - self.k_d * np.asarray(vel[:2]) + self.k_i * self.integral
        c, s = math.cos(psi), math.sin(psi)
        ax_b = c * a[0] + s * a[1]
        ay_b = -s * a[0] + c * a[1]
        theta = float(np.clip(ax_b / self.g, -max_tilt, max_tilt))
        phi = float(np.clip(-ay_b / self.g, -max_tilt, max_tilt))
        vz_target = float(np.clip(self.k_z * (self.target[2] - pos[2]), -1.0, 1.0))
        return phi, theta, vz_target
