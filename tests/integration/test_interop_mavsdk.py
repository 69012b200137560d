"""MAVSDK (PyPI `mavsdk` 4.1, unchanged) flies `tetherkite sim` as it flies PX4 SITL (issue 11,
"Must show"): the flows of MAVSDK's own examples (examples/offboard_attitude.py,
offboard_position_ned.py, offboard_velocity_ned.py, takeoff_and_land.py) over real UDP, and its
Param plugin on PX4's parameter names and types.

What PX4 does and these tests expect (docs/px4-parity-notes.md): OFFBOARD is taken as soon as one
setpoint younger than COM_OF_LOSS_T is there (commander offboardCheck.cpp), so MAVSDK's
`set_*` then `start()` at once works; health_all_ok() needs gyro, accelerometer, magnetometer,
local and global position and a home (MAVSDK telemetry_impl.cpp); `takeoff()` sends NAV_TAKEOFF
with NaN params so PX4 climbs to MIS_TAKEOFF_ALT; `return_to_launch()` is DO_SET_MODE AUTO.RTL;
after landing PX4 disarms by itself after COM_DISARM_LAND (Commander.cpp, handleAutoDisarm).
"""

from __future__ import annotations

import math
import time

import pytest
from mavsdk.plugins.offboard import Attitude, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.param import ParamError, ParamResult
from mavsdk.plugins.telemetry import FlightMode, LandedState

from tests.helpers.interop import WireTap, finite, mavsdk_link, running_sim
from tetherkite.app.run.command import free_udp_ports

pytestmark = pytest.mark.timeout(150)

# smoke's [controller] T_eq, alpha_eq and [drone] mass: the collective of Eq. 7, which
# tetherkite's own client flies too. With the bare hover thrust the tether's 3.8 N of downward
# pull would drop the drone while the test watches its pitch.
T_EQ, ALPHA_EQ, MASS, G = 4.0, 1.2217, 1.0, 9.81
F_EQ = math.hypot(T_EQ * math.cos(ALPHA_EQ), T_EQ * math.sin(ALPHA_EQ) + MASS * G)


def _pitch(tel) -> float:
    return tel.attitude_euler().pitch_deg


def test_offboard_attitude_flow_enters_offboard_and_the_pitch_follows(tmp_path):
    """examples/offboard_attitude.py on the airborne `smoke` drone: arm, one set_attitude, then
    start() at once -> OFFBOARD in the heartbeat, and the pitch within 3 deg of the command in
    1.5 s. The command is 5 deg from the current pitch, so holding still cannot pass."""
    with running_sim("smoke", tmp_path, duration=60) as sim, mavsdk_link(sim) as link:
        tel, off, act = link.telemetry, link.offboard, link.action
        link.attitude()
        link.wait(lambda: tel.flight_mode() != FlightMode.UNKNOWN, 5, "a PX4 mode in HEARTBEAT")
        thrust = F_EQ / link.param.get_param_float("TK_MAX_THRUST")
        assert 0.0 < thrust < 1.0, thrust

        act.arm()  # the drone is airborne and armed already; PX4 accepts arming again
        now = tel.attitude_euler()
        # nose down 5 deg further (MAVLink pitch < 0 tilts thrust forwards, away from the rover)
        command = now.pitch_deg - 5.0
        off.set_attitude(Attitude(0.0, command, now.yaw_deg, thrust))
        started = time.monotonic()
        off.start()  # at once after one setpoint, as the example does
        start_error = abs(_pitch(tel) - command)

        link.wait(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 2.0, "OFFBOARD in HEARTBEAT")
        left = 1.5 - (time.monotonic() - started)
        link.wait(
            lambda: abs(_pitch(tel) - command) <= 3.0,
            max(0.0, left),
            f"pitch within 3 deg of {command:.2f} deg within 1.5 s of start()",
            every=0.01,
        )
        # and it stays there (a swing through the band would have passed the wait above)
        worst, end = 0.0, time.monotonic() + 1.0
        while time.monotonic() < end:
            worst = max(worst, abs(_pitch(tel) - command))
            time.sleep(0.02)
        assert worst <= 3.0, f"pitch left the 3 deg band of {command:.2f}: {worst:.2f}"
        assert start_error > 3.0, start_error  # the step was real
        assert off.is_active() and tel.flight_mode() == FlightMode.OFFBOARD
        off.stop()


def _ned(tel) -> tuple[float, float, float]:
    p = tel.position_velocity_ned().position
    return p.north_m, p.east_m, p.down_m


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.2f}" for x in v) + ")"


def _sideways(north: float, east: float, metres: float) -> tuple[float, float]:
    """``metres`` at right angles to the drone's offset from the origin, where the rover
    stands: the tether's length to the rover grows least, so it stays slack."""
    r = math.hypot(north, east)
    if r < 0.1:
        return metres, 0.0
    return -east / r * metres, north / r * metres


@pytest.mark.slow
def test_mavsdk_examples_flow_on_ground_start(tmp_path):
    """On `ground-start`, as MAVSDK's examples do: health_all_ok() within 20 s; arm; takeoff to
    2.5 m (MIS_TAKEOFF_ALT); set_position_ned then start() at once; reach a point 1.5 m away
    within 0.3 m in 15 s; set_velocity_ned 0.5 m/s for 2 s moves 0.5-1.5 m; offboard.stop()
    (Hold); return_to_launch(); on the ground near home and disarmed by itself."""
    with running_sim("ground-start", tmp_path, duration=150) as sim, mavsdk_link(sim) as link:
        tel, off, act = link.telemetry, link.offboard, link.action
        link.wait(tel.health_all_ok, 20, "health_all_ok()")
        link.wait(lambda: tel.landed_state() == LandedState.ON_GROUND, 5, "landed at start")
        assert not tel.armed()
        home = link.wait(lambda: (h := _ned(tel)) and finite(*h) and h, 5, "LOCAL_POSITION_NED")

        act.arm()
        link.wait(tel.armed, 2, "armed in HEARTBEAT")
        act.set_takeoff_altitude(2.5)
        assert act.get_takeoff_altitude() == pytest.approx(2.5)
        act.takeoff()
        link.wait(
            lambda: tel.position().relative_altitude_m >= 2.2,
            15,
            lambda: f"relative altitude >= 2.2 m after takeoff() (at {tel.position()})",
            every=0.1,
        )
        link.wait(lambda: tel.landed_state() == LandedState.IN_AIR, 5, "IN_AIR after takeoff")
        # PX4 holds (AUTO.LOITER) once the takeoff altitude is reached
        link.wait(lambda: tel.flight_mode() == FlightMode.HOLD, 10, "Hold after takeoff")

        north, east, down = _ned(tel)
        yaw = tel.attitude_euler().yaw_deg
        dn, de = _sideways(north, east, 1.5)
        target = (north + dn, east + de, down)
        off.set_position_ned(PositionNedYaw(*target, yaw))
        started = time.monotonic()
        off.start()
        link.wait(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 2.0, "OFFBOARD in HEARTBEAT")
        link.wait(
            lambda: math.dist(_ned(tel), target) <= 0.3,
            max(0.0, 15.0 - (time.monotonic() - started)),
            lambda: f"within 0.3 m of {_fmt(target)} in 15 s (at {_fmt(_ned(tel))})",
            every=0.1,
        )

        before = _ned(tel)
        un, ue = dn / 1.5, de / 1.5
        off.set_velocity_ned(VelocityNedYaw(0.5 * un, 0.5 * ue, 0.0, yaw))
        # 2 s on the vehicle's clock (ATTITUDE's time_boot_ms): a loaded machine runs the
        # real-time simulator a little slower than the wall clock
        t_cmd = tel.attitude_euler().timestamp_us
        link.wait(lambda: tel.attitude_euler().timestamp_us - t_cmd >= 2_000_000, 6, "2 s pass")
        after = _ned(tel)
        off.set_position_ned(PositionNedYaw(*after, yaw))  # stop there before leaving OFFBOARD
        moved = math.dist(before[:2], after[:2])
        assert 0.5 <= moved <= 1.5, f"set_velocity_ned 0.5 m/s for 2 s moved {moved:.2f} m"

        off.stop()  # MAVSDK stops its stream and asks for Hold
        link.wait(lambda: tel.flight_mode() == FlightMode.HOLD, 2.0, "Hold after offboard.stop()")
        act.return_to_launch()
        link.wait(lambda: tel.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 2.0, "RTL in HEARTBEAT")
        assert tel.armed()  # the positive control of the disarm below: nobody has disarmed yet
        link.wait(
            lambda: tel.landed_state() == LandedState.ON_GROUND,
            45,
            "ON_GROUND after return_to_launch()",
            every=0.1,
        )
        link.wait(lambda: not tel.armed(), 10, "disarmed by itself (COM_DISARM_LAND)")
        landed = _ned(tel)
        off_home = math.dist(landed[:2], home[:2])
        assert off_home <= 1.0, f"RTL landed {off_home:.2f} m from home"
        assert tel.position().relative_altitude_m == pytest.approx(0.0, abs=0.3)


def test_param_round_trips_on_px4_names_and_types(tmp_path):
    """MAVSDK's Param on PX4 names: a float (MPC_XY_VEL_MAX) and an int32 (COM_OBL_RC_ACT) read
    with their PX4 defaults and types, set, and read back by a second MAVSDK on the
    ground-station link (so the value is the vehicle's, not a cache's). MAVSDK refuses the
    wrong getter (WrongType): the types on the wire are PX4's."""
    (gcs_port,) = free_udp_ports(1)
    with running_sim("smoke", tmp_path, duration=60, gcs_port=gcs_port) as sim:
        with mavsdk_link(sim) as link, mavsdk_link(sim, port=gcs_port) as other:
            p, q = link.param, other.param
            assert p.get_param_float("MPC_XY_VEL_MAX") == pytest.approx(12.0)  # PX4's default
            # an int32 (PX4's default is 0, Position mode; the sim's own default is its call)
            action = p.get_param_int("COM_OBL_RC_ACT")
            assert action in range(8), action  # PX4's 0..7
            other_action = 5 if action != 5 else 4  # Hold, or Land

            p.set_param_float("MPC_XY_VEL_MAX", 7.5)
            p.set_param_int("COM_OBL_RC_ACT", other_action)
            assert p.get_param_float("MPC_XY_VEL_MAX") == pytest.approx(7.5)
            assert p.get_param_int("COM_OBL_RC_ACT") == other_action
            assert q.get_param_float("MPC_XY_VEL_MAX") == pytest.approx(7.5)
            assert q.get_param_int("COM_OBL_RC_ACT") == other_action

            for getter, name in ((q.get_param_int, "MPC_XY_VEL_MAX"),
                                 (q.get_param_float, "COM_OBL_RC_ACT")):  # fmt: skip
                with pytest.raises(ParamError) as err:
                    getter(name)
                assert err.value.result == ParamResult.WRONG_TYPE, (name, err.value)


def test_ground_station_link_keeps_its_streams_when_mavsdk_sets_its_rates(tmp_path):
    """PX4 keeps stream rates per link (mavlink_main.cpp: one Mavlink instance per port):
    MAVSDK's set_rate_attitude_euler(2) on the offboard port slows ATTITUDE there -- the
    positive control -- and leaves the ground-station port's ATTITUDE at its rate."""
    mavsdk_port, gcs_client = free_udp_ports(2)
    with WireTap(mavsdk_port) as offboard, WireTap(gcs_client) as gcs:
        with (
            running_sim("smoke", tmp_path, gcs_port=gcs.port, offboard_port=offboard.port) as sim,
            mavsdk_link(sim, port=mavsdk_port) as link,
        ):
            link.attitude()
            gcs_before = link.wait(
                lambda: (offboard.rate("ATTITUDE") or 0.0) > 5.0 and gcs.rate("ATTITUDE"),
                5,
                "ATTITUDE streaming on both links",
            )
            asked = time.monotonic()
            link.telemetry.set_rate_attitude_euler(2.0)
            link.wait(
                lambda: time.monotonic() - asked > 1.2 and offboard.rate("ATTITUDE") <= 3.0,
                5,
                lambda: f"ATTITUDE at 2 Hz on the offboard link ({offboard.rate('ATTITUDE')} Hz)",
            )
            gcs_after = gcs.rate("ATTITUDE")
            assert gcs_after >= 0.8 * gcs_before, (gcs_before, gcs_after)
            assert gcs_before >= 10.0, gcs_before
