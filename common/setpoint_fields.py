"""The constructor arguments of the plane SET_POSITION_TARGET_LOCAL_NED both ends build: the ground
client's rover velocity (mission/setpoints.py) and the test probe's position and velocity targets
(tests/helpers/probe.py), in pymavlink's field order."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink


def local_ned_plane_target(
    time_boot_ms: int,
    target_system: int,
    target_component: int,
    type_mask: int,
    x=0.0,
    y=0.0,
    vx=0.0,
    vy=0.0,
) -> tuple:
    """(time_boot_ms, target system and component, MAV_FRAME_LOCAL_NED, type_mask, x, y, z, vx,
    vy, vz, afx, afy, afz, yaw, yaw_rate) with z, vz, the accelerations, yaw and yaw rate 0."""
    return (
        time_boot_ms, target_system, target_component, mavlink.MAV_FRAME_LOCAL_NED, type_mask,
        x, y, 0.0, vx, vy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    )  # fmt: skip
