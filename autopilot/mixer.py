"""Control allocation for the paper's "+" quadrotor (Eq. 8, Eq. 10).

Rotor layout (docs/interfaces.md, sim/assets/quadrotor.urdf): rotor 1 at +X_B (front), 2 at +Y_B
(left), 3 at -X_B (rear), 4 at -Y_B (right), arm length L. From Eq. 10 the body moments are
roll L(f2 - f4), pitch L(f3 - f1), yaw M1 - M2 + M3 - M4 (rotors 1, 3 spin clockwise seen from
above, so their drag torque is +z). A positive deviation on an axis must raise that moment, so

    [w1]         [ 0  -1  +1]
    [w2] = w_h + [+1   0  -1] [d_omega_phi, d_omega_theta, d_omega_psi]^T
    [w3]         [ 0  +1  +1]
    [w4]         [-1   0  -1]

with w_h the common speed that gives the collective thrust F: F = 4 k_f w_h^2 (Eq. 8). Each rotor
is then clipped to [0, w_max]; clipping is the rotor limit, it does not redistribute.
"""

from __future__ import annotations

import math


def hover_speed(collective: float, k_f: float) -> float:
    """omega^h = sqrt(F / (4 k_f)) (Eq. 8) for a collective thrust F [N] >= 0."""
    if not k_f > 0:
        raise ValueError(f"k_f: expected a positive rotor thrust constant, got {k_f}")
    return math.sqrt(max(0.0, collective) / (4.0 * k_f))


def max_thrust(k_f: float, max_rotor_speed: float) -> float:
    """Collective at full rotor speed: 4 k_f w_max^2, the thrust that normalised 1.0 means."""
    return 4.0 * k_f * max_rotor_speed**2


def mix_rotors(
    omega_h: float, d_phi: float, d_theta: float, d_psi: float, max_rotor_speed: float
) -> tuple[float, float, float, float]:
    """Rotor speeds 1..4 [rad/s] = omega_h + the matrix above times the deviation, clipped to
    [0, w_max] (the matrix's entries are 0 and +-1: each row is a sum of deviations)."""
    speeds = (
        omega_h + (d_psi - d_theta),
        omega_h + (d_phi - d_psi),
        omega_h + (d_theta + d_psi),
        omega_h + (-d_phi - d_psi),
    )
    w1, w2, w3, w4 = (min(max(w, 0.0), max_rotor_speed) for w in speeds)
    return w1, w2, w3, w4
