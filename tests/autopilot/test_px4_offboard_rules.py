"""PX4's rules as the firmware's plain code applies them (docs/px4-parity-notes.md §1-5):
SET_POSITION_TARGET_* type_mask semantics and frames (mavlink_receiver.cpp), the return
altitude (rtl.cpp), the takeoff handling (Takeoff.cpp), the land detector's stages
(MulticopterLandDetector.cpp), and the PX4 parameters the table serves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.flight_modes import (
    TakeoffHandling,
    TakeoffState,
    return_altitude,
)
from tetherkite.autopilot.land_detector import LandDetector, LandInputs
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.paramtable import ParamTable, drone_entries
from tetherkite.autopilot.position_control import TrajectorySetpoint
from tetherkite.autopilot.setpoints import (
    FLAG_ACCELERATION,
    FLAG_POSITION,
    FLAG_VELOCITY,
    InvalidSetpoint,
    parse_global_target,
    parse_local_target,
)
from tetherkite.common.geodesy import GeodeticOrigin

NAN = math.nan
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _local(mask, frame=mavlink2.MAV_FRAME_LOCAL_NED, pos=(1, 2, -3), vel=(0.1, 0.2, 0.3), **kw):
    acc = kw.get("acc", (0.0, 0.0, 0.0))
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        7, 1, 1, frame, mask, *pos, *vel, *acc, kw.get("yaw", 0.5), kw.get("yaw_rate", 0.25)
    )


def test_mavsdk_masks_give_px4s_setpoints():
    pt = parse_local_target(_local(2552), IDENTITY)  # set_position_ned: position + yaw
    assert pt.position == (1, 2, -3) and all(map(math.isnan, pt.velocity + pt.acceleration))
    assert pt.yaw == 0.5 and math.isnan(pt.yawspeed) and pt.flags == FLAG_POSITION
    pt = parse_local_target(_local(2503), IDENTITY)  # set_velocity_ned: velocity + yaw
    assert all(map(math.isnan, pt.position)) and pt.velocity == pytest.approx((0.1, 0.2, 0.3))
    assert pt.flags == FLAG_VELOCITY
    pt = parse_local_target(_local(2496), IDENTITY)  # position + velocity (feed-forward)
    assert pt.flags == FLAG_POSITION | FLAG_VELOCITY
    pt = parse_local_target(_local(3135, acc=(1, 0, 0)), IDENTITY)  # set_acceleration_ned
    assert pt.flags == FLAG_ACCELERATION and pt.acceleration == (1, 0, 0)
    assert math.isnan(pt.yaw) and math.isnan(pt.yawspeed)
    assert pt.time_boot_ms == 7


def test_body_ned_rotates_velocity_by_the_attitude_and_drops_position():
    yaw90 = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))  # nose east: v_N = -v_y
    mask = 1479  # MAVSDK set_velocity_body: velocity + yaw rate
    pt = parse_local_target(_local(mask, mavlink2.MAV_FRAME_BODY_NED, vel=(1, 0, 0)), yaw90)
    assert pt.velocity == pytest.approx((0.0, 1.0, 0.0))  # forward = east
    assert all(map(math.isnan, pt.position)) and pt.yawspeed == 0.25
    # one velocity component ignored: the whole group is unset, as PX4 does
    with pytest.raises(InvalidSetpoint):
        parse_local_target(_local(mask | 8, mavlink2.MAV_FRAME_BODY_NED), yaw90)


@pytest.mark.parametrize(
    "msg, field",
    [
        (_local(2552, frame=mavlink2.MAV_FRAME_GLOBAL), "coordinate_frame"),
        (_local(0b111111111111), "type_mask"),  # nothing used
        (_local(3135 | 512, acc=(1, 0, 0)), "type_mask"),  # FORCE_SET: force not supported
        (_local(2552, pos=(math.inf, 0, 0)), "x"),
        (_local(2552, pos=(2e4, 0, 0)), "x"),
        (_local(0x1000 | 2552), "type_mask"),  # an unknown bit
    ],
)
def test_unsupported_or_corrupt_local_targets_are_refused(msg, field):
    with pytest.raises(InvalidSetpoint) as e:
        parse_local_target(msg, IDENTITY)
    assert e.value.field == field


def test_a_nan_in_a_used_field_is_not_controlled_as_in_px4():
    pt = parse_local_target(_local(2552, pos=(1.0, 2.0, NAN)), IDENTITY)
    assert pt.position[:2] == (1.0, 2.0) and math.isnan(pt.position[2])


def test_global_int_projects_about_the_origin_and_home():
    origin = GeodeticOrigin()
    lat, lon, _ = origin.to_global(10.0, -5.0, 0.0)
    msg = mavlink2.MAVLink_set_position_target_global_int_message(
        0, 1, 1, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 2552,
        int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)), 2.0, 0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    home_alt = origin.alt + 0.5  # home 0.5 m above the origin
    pt = parse_global_target(msg, origin, home_alt)
    assert pt.position == pytest.approx((10.0, -5.0, -2.5), abs=0.02)  # 1e-7 deg ~ 1 cm
    msg.coordinate_frame = mavlink2.MAV_FRAME_GLOBAL_INT  # altitude AMSL
    msg.alt = origin.alt + 4.0
    assert parse_global_target(msg, origin, home_alt).position[2] == pytest.approx(-4.0)
    msg.type_mask = 2552 | 4  # any position bit ignored: no position at all, as PX4
    with pytest.raises(InvalidSetpoint):
        parse_global_target(msg, origin, home_alt)


def test_return_altitude_follows_px4s_cone_and_clamps():
    p = AutopilotParams()  # RTL_RETURN_ALT 3 m, NAV_ACC_RAD 0.5 m, RTL_MIN_DIST 10 m, 45 deg
    assert return_altitude(0.0, 1.0, 0.2, p) == pytest.approx(1.0)  # 2 d = 0.4: keep 1 m
    assert return_altitude(0.0, 0.1, 0.2, p) == pytest.approx(0.4)  # within NAV_ACC_RAD: 2 d
    assert return_altitude(0.0, 0.5, 1.5, p) == pytest.approx(1.5)  # the cone: d / tan 45
    assert return_altitude(0.0, 0.5, 5.0, p) == pytest.approx(3.0)  # capped at RTL_RETURN_ALT
    assert return_altitude(0.0, 4.0, 5.0, p) == pytest.approx(4.0)  # never descends to it
    assert return_altitude(1.0, 0.0, 50.0, p) == pytest.approx(4.0)  # far: dest + RETURN_ALT


def test_no_thrust_on_the_ground_until_a_setpoint_wants_to_take_off():
    p = AutopilotParams()
    th = TakeoffHandling()
    hold = TrajectorySetpoint(position=np.array([0.0, 0.0, -0.03]))
    climb = TrajectorySetpoint(position=np.array([0.0, 0.0, -2.5]))
    assert not th.wants_takeoff(hold, -0.03) and th.wants_takeoff(climb, -0.03)
    assert th.update(True, True, False, 0.0, p) == TakeoffState.SPOOLUP
    assert th.update(True, True, True, 0.5, p) == TakeoffState.SPOOLUP  # spooling up
    assert th.update(True, True, False, 1.0, p) == TakeoffState.READY_FOR_TAKEOFF
    assert th.update(True, True, False, 5.0, p) == TakeoffState.READY_FOR_TAKEOFF  # holds
    assert th.update(True, True, True, 6.0, p) == TakeoffState.RAMPUP
    th.update(True, False, True, 6.0 + p.MPC_TKO_RAMP_T / 2, p)
    assert th.ramp_vz == pytest.approx(p.MPC_TKO_SPEED / 2)
    assert th.update(True, False, True, 6.0 + p.MPC_TKO_RAMP_T, p) == TakeoffState.FLIGHT
    assert th.update(True, True, False, 20.0, p) == TakeoffState.READY_FOR_TAKEOFF  # landed
    assert th.update(False, True, False, 21.0, p) == TakeoffState.DISARMED
    # armed in the air: in flight at once
    th2 = TakeoffHandling()
    assert th2.update(True, False, False, 0.0, p) == TakeoffState.FLIGHT


def test_land_detector_takes_three_stages_over_lndmc_trig_time():
    p = AutopilotParams()
    hover, thr_min = 0.28, 0.12
    det = LandDetector(landed=False)
    dt = 0.02
    resting = LandInputs(0.0, 0.0, 0.5, 0.12, 0.0, 9.81)
    t, landed_at = 0.0, None
    stages = []
    while t < 3.0:
        if det.update(t, resting, p, hover, thr_min) and landed_at is None:
            landed_at = t
        stages.append((det.ground_contact, det.maybe_landed, det.landed))
        t += dt
    assert landed_at == pytest.approx(p.LNDMC_TRIG_TIME, abs=2 * dt)
    assert (True, False, False) in stages and (True, True, False) in stages  # in order
    # any failed check ends it at once: a climb, high thrust, free fall
    for bad in (
        LandInputs(-0.8, 0.0, -1.0, 0.12, 0.0, 9.81),
        LandInputs(0.0, 0.0, 0.5, 0.3, 0.0, 9.81),
        LandInputs(0.0, 0.0, 0.5, 0.12, 0.0, 0.5),
    ):
        det.force_landed(t)
        assert not det.update(t + dt, bad, p, hover, thr_min), bad
    # hovering at hover thrust is not landed, however long (positive control of the thrust)
    det = LandDetector(landed=False)
    hovering = LandInputs(0.0, 0.0, 0.0, hover, 0.0, 9.81)
    assert not any(det.update(k * dt, hovering, p, hover, thr_min) for k in range(200))


def test_px4_parameters_are_served_with_px4s_defaults_and_the_old_rule_is_gone():
    params = {"p": AutopilotParams()}
    table = ParamTable(
        drone_entries(lambda: 0.28, lambda: 35.2),
        lambda: params["p"],
        lambda v: params.update(p=v),
    )
    values = {e.name: table.value(i) for i, e in enumerate(table.entries)}
    px4 = {
        "MPC_XY_P": 0.95, "MPC_Z_P": 1.0, "MPC_XY_VEL_P_ACC": 1.8, "MPC_XY_VEL_I_ACC": 0.4,
        "MPC_XY_VEL_D_ACC": 0.2, "MPC_Z_VEL_P_ACC": 4.0, "MPC_Z_VEL_I_ACC": 2.0,
        "MPC_XY_VEL_MAX": 12.0, "MPC_Z_VEL_MAX_UP": 3.0, "MPC_Z_VEL_MAX_DN": 1.5,
        "MPC_ACC_HOR": 3.0, "MPC_TKO_SPEED": 1.5, "MIS_TAKEOFF_ALT": 2.5,
        "COM_DISARM_LAND": 2.0, "LNDMC_TRIG_TIME": 1.0, "COM_OF_LOSS_T": 1.0,
    }  # fmt: skip
    for name, v in px4.items():
        assert values[name] == pytest.approx(v), name
    i, err = table.set("MPC_XY_P", 0.5)
    assert err == "" and params["p"].MPC_XY_P == 0.5
    assert table.set("MPC_XY_P", -1.0)[1] and params["p"].MPC_XY_P == 0.5  # invalid: kept
    assert "offboard_min_rate_hz" not in AutopilotParams.model_fields
    assert "offboard_min_time" not in AutopilotParams.model_fields
