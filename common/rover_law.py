"""The rover's reference velocity of the paper (Eq. 20), once for the ground client and the rover.

Eq. 20 (§4, with Eq. 19 the rover's dynamics):

    ṗ_ir = ρ (p_i^d − p_i) + ṗ_i^d,

p_i the rover's position in W, p_i^d its desired position and ṗ_i^d the desired position's rate.
The gain ρ is k_g^p, one per axis of W (the paper's §6.1: [0.4, 0.4]; wind case [1, 0.1]), and
the feed-forward ṗ_i^d is weighted per axis by k_g^d (§6.1: [1, 1], which is Eq. 20 as printed).
Only the plane (X_W, Y_W) is driven. The ground client computes it at the control rate
(``mission/path.py``), the rover's own paper law at every physics step
(``autopilot/rover.py``).
"""

from __future__ import annotations


def reference_velocity_xy(
    px: float, py: float, goal, goal_rate, k_g_p, k_g_d
) -> tuple[float, float]:
    """Eq. 20 per axis of W: ṗ_ir = k_g^p (p^d − p) + k_g^d ṗ^d, as (vx, vy) floats.

    ``goal`` = p^d (x, y) or None (no position term), ``goal_rate`` = ṗ^d (x, y) or None
    (no feed-forward); ``k_g_p``, ``k_g_d``: the two gains along X_W, Y_W."""
    vx = vy = 0.0
    if goal is not None:
        vx, vy = k_g_p[0] * (goal[0] - px), k_g_p[1] * (goal[1] - py)
    if goal_rate is not None:
        vx, vy = vx + k_g_d[0] * goal_rate[0], vy + k_g_d[1] * goal_rate[1]
    return vx, vy
