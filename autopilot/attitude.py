"""The drone's attitude loop of the paper's §5.3: PD on roll, pitch and yaw (Eq. 30-32).

Angles are the paper's (phi, theta, psi) in W/FLU (Eq. 3, Z-X-Y); under the paper's small-angle
assumption the angle rates are the body rates (p, q, r) in FLU, which is what we feed back, as
the paper does (text after Eq. 10). The output is a rotor-speed deviation per axis [rad/s],
turned into rotor speeds by :mod:`tetherkite.autopilot.mixer`.
"""

from __future__ import annotations

from typing import NamedTuple

from tetherkite.common.frames import wrap_pi


class AttitudeTarget(NamedTuple):
    """Desired attitude in the paper's angles and desired angle rates (rad, rad/s).

    Immutable: a new target replaces the one in force."""

    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.0
    phi_rate: float = 0.0
    theta_rate: float = 0.0
    psi_rate: float = 0.0


def pd_axes(
    target: AttitudeTarget,
    eta: tuple[float, float, float],
    eta_rate: tuple[float, float, float],
    k_p: tuple[float, float, float],
    k_d: tuple[float, float, float],
) -> tuple[float, float, float]:
    """(d_omega_phi, d_omega_theta, d_omega_psi) of Eq. 30-32.

    d_omega^phi = k^p_phi (phi^d - phi) + k^d_phi (phi_dot^d - phi_dot)   (30)
    d_omega^theta, d_omega^psi likewise (31, 32). The yaw error is wrapped to (-pi, pi] so that a
    target across the +-pi seam turns the short way.
    """
    phi, theta, psi = eta
    p, q, r = eta_rate
    kp0, kp1, kp2 = k_p
    kd0, kd1, kd2 = k_d
    return (
        kp0 * (target.phi - phi) + kd0 * (target.phi_rate - p),
        kp1 * (target.theta - theta) + kd1 * (target.theta_rate - q),
        kp2 * wrap_pi(target.psi - psi) + kd2 * (target.psi_rate - r),
    )
