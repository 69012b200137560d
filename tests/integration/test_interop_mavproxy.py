"""MAVProxy (PyPI, 1.8.75 with pymavlink 2.4.50), non-interactively through pexpect, on the drone's
ground-station port of `tetherkite sim` (issue 11, "Must show"): MAVProxy's own PX4 commands
`mode OFFBOARD|LOITER|RTL|LAND`, `arm throttle`, `takeoff 2.5`.

A WireTap between the simulator and MAVProxy records what MAVProxy really sent and what the
vehicle answered (HEARTBEAT mode and armed flag, COMMAND_ACK). Two of the commands cannot work on
PX4 because of MAVProxy itself; the tests show why, as docs/px4-parity-notes.md section 9 says:

- `mode NAME`: MAVProxy's modules/mavproxy_mode.py passes pymavlink's px4_map entry, a
  (base_mode, main, sub) tuple, to mavfile.set_mode(), whose set_mode_px4() sends that tuple as
  COMMAND_LONG param1; packing raises "required argument is not a float" and nothing is sent.
  `long DO_SET_MODE 29 MAIN SUB` sends what it meant to, and the vehicle takes it.
- `takeoff 2.5`: modules/mavproxy_cmdlong.py sends NAV_TAKEOFF with param5 = param6 = 0 and
  param7 = 2.5. PX4 (navigator_main.cpp, takeoff.cpp) reads finite param5/6 as a latitude and
  longitude and param7 as an altitude above mean sea level: 2.5 m AMSL is below the vehicle
  (home at 488 m), so it does not climb. PX4's relative takeoff is NAV_TAKEOFF with NaN params
  and MIS_TAKEOFF_ALT, which `param set` and `long` can send.
"""

from __future__ import annotations

import math
import struct
import time

import pytest
from mavsdk.plugins.offboard import Attitude
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.interop import ground_station, mavsdk_link
from tetherkite.common.px4_modes import Mode

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]

DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
NAV_TAKEOFF = mavlink2.MAV_CMD_NAV_TAKEOFF
ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
# MAVProxy's (pymavlink's px4_map) base mode for PX4's auto modes and OFFBOARD:
# CUSTOM_MODE_ENABLED | AUTO | GUIDED | STABILIZE
BASE = 29


def _commands(tap, command: int, since: float) -> list:
    return [
        s.msg
        for kind in ("COMMAND_LONG", "COMMAND_INT")
        for s in tap.sent(kind, since)
        if s.msg.command == command
    ]


def test_mavproxy_mode_names_fail_inside_mavproxy_for_px4(tmp_path):
    """`mode OFFBOARD|LOITER|RTL|LAND`: MAVProxy's own error, nothing on the wire, the vehicle's
    mode unchanged; the same request typed as `long DO_SET_MODE` goes out and is accepted (the
    positive control, and the marker that MAVProxy had processed the lines before it)."""
    # the cause, in pymavlink itself: the PX4 mode map holds tuples, and MAVLink packs floats
    assert mavutil.px4_map["OFFBOARD"] == (BASE, 6, 0)
    mav = mavlink2.MAVLink(None)
    # what set_mode_px4() builds from `mode LOITER`: the tuple lands in param1
    msg = mav.command_long_encode(1, 0, DO_SET_MODE, 0, mavutil.px4_map["LOITER"], 0, 0, 0, 0, 0, 0)
    with pytest.raises(struct.error, match="required argument is not a float"):
        msg.pack(mav)

    with ground_station("smoke", tmp_path) as gs:
        tap, mp = gs.tap, gs.mavproxy
        gs.wait(lambda: tap.mode() == "AUTO.LOITER", 5, "smoke boots holding (AUTO.LOITER)")
        t0 = mp.send("watch COMMAND_LONG")  # MAVProxy echoes what it sends: '> COMMAND_LONG {...'
        for name in ("OFFBOARD", "LOITER", "RTL", "LAND"):
            mp.send(f"mode {name}")
            mp.expect(rf"ERROR in command \['{name}'\]: required argument is not a float")
        marker = mp.send(f"long DO_SET_MODE {BASE} 4 3")  # AUTO.LOITER, the mode it is in
        mp.expect(r"> COMMAND_LONG \{[^}]*command : 176")
        gs.wait(lambda: ACCEPTED in tap.acks(DO_SET_MODE, marker), 3, "DO_SET_MODE acked")
        # a heartbeat sent after all five lines were handled (HEARTBEAT is 1 Hz)
        acked = tap.received("COMMAND_ACK", marker)[-1].t
        gs.wait(lambda: tap.received("HEARTBEAT", acked + 0.01), 3, "a HEARTBEAT after them")

        sent = [(m.param1, m.param2, m.param3) for m in _commands(tap, DO_SET_MODE, t0)]
        assert sent == [(BASE, 4, 3)], f"only the `long` line may reach the wire: {sent}"
        modes = {
            Mode.from_custom_mode(s.msg.custom_mode).name for s in tap.received("HEARTBEAT", t0)
        }
        assert modes == {"AUTO.LOITER"}, f"the vehicle's mode moved: {modes}"


def test_mavproxy_long_do_set_mode_equivalents_change_the_mode(tmp_path):
    """What `mode NAME` meant to send, typed as `long DO_SET_MODE 29 MAIN SUB` (px4_map's
    numbers), changes the mode in the vehicle's heartbeat: OFFBOARD only while an offboard
    setpoint is fresh (MAVSDK streaming attitude setpoints on the offboard port, PX4's
    offboardCheck.cpp) -- denied before, the positive control -- then LOITER, RTL, LAND."""
    with ground_station("smoke", tmp_path) as gs:
        tap, mp = gs.tap, gs.mavproxy
        gs.wait(lambda: tap.mode() == "AUTO.LOITER", 5, "smoke boots holding (AUTO.LOITER)")

        t = mp.send(f"long DO_SET_MODE {BASE} 6 0")
        gs.wait(lambda: tap.acks(DO_SET_MODE, t), 3, "DO_SET_MODE OFFBOARD acked")
        assert tap.acks(DO_SET_MODE, t)[0] != ACCEPTED, "OFFBOARD without any setpoint"

        with mavsdk_link(gs.sim) as link:
            now = link.attitude()
            hover = link.param.get_param_float("MPC_THR_HOVER")
            # MAVSDK resends the setpoint at 20 Hz from here on, without asking for OFFBOARD
            link.offboard.set_attitude(Attitude(0.0, now.pitch_deg, now.yaw_deg, hover))
            t = mp.send(f"long DO_SET_MODE {BASE} 6 0")
            gs.wait(lambda: ACCEPTED in tap.acks(DO_SET_MODE, t), 3, "OFFBOARD accepted")
            gs.wait(lambda: tap.mode(t) == "OFFBOARD", 3, "OFFBOARD in HEARTBEAT")
            for sub, name in ((3, "AUTO.LOITER"), (5, "AUTO.RTL"), (6, "AUTO.LAND")):
                t = mp.send(f"long DO_SET_MODE {BASE} 4 {sub}")
                gs.wait(lambda t=t: ACCEPTED in tap.acks(DO_SET_MODE, t), 3, f"{name} accepted")
                gs.wait(lambda t=t, n=name: tap.mode(t) == n, 3, f"{name} in HEARTBEAT")
        # MAVProxy names the vehicle's mode from the heartbeat too
        mp.expect(r"AUTO\.LAND|LAND>")


def _height(tap, since: float = 0.0) -> float | None:
    """Height above the start (LOCAL_POSITION_NED z is down), from the ground-station stream."""
    seen = tap.received("LOCAL_POSITION_NED", since)
    return -seen[-1].msg.z if seen else None


def test_mavproxy_arm_throttle_arms_and_disarm_disarms(tmp_path):
    """`arm throttle` (COMPONENT_ARM_DISARM p1 = 1, p2 = 0) arms the landed `ground-start`
    drone: the armed flag in its heartbeat; `disarm` clears it."""
    with ground_station("ground-start", tmp_path) as gs:
        tap, mp = gs.tap, gs.mavproxy
        gs.wait(lambda: tap.armed() is False, 5, "ground-start boots disarmed")
        t = mp.send("arm throttle")
        gs.wait(lambda: tap.armed(t), 3, "armed flag in HEARTBEAT after `arm throttle`")
        (cmd,) = _commands(tap, ARM_DISARM, t)
        assert (cmd.param1, cmd.param2) == (1, 0)
        assert ACCEPTED in tap.acks(ARM_DISARM, t)
        t = mp.send("disarm")
        gs.wait(lambda: tap.armed(t) is False, 3, "armed flag cleared after `disarm`")


def test_mavproxy_takeoff_sends_an_amsl_altitude_and_lat_lon_zero(tmp_path):
    """`takeoff 2.5` puts NAV_TAKEOFF p5 = p6 = 0, p7 = 2.5 on the wire: for PX4 a target at
    latitude 0, longitude 0, 2.5 m above mean sea level, below the vehicle: no climb. The
    positive control: PX4's relative takeoff typed by hand (`param set MIS_TAKEOFF_ALT 2.5`,
    `long NAV_TAKEOFF 0 0 0 nan nan nan nan`) climbs to 2.5 m."""
    with ground_station("ground-start", tmp_path) as gs:
        tap, mp = gs.tap, gs.mavproxy
        gs.wait(lambda: _height(tap) is not None, 5, "LOCAL_POSITION_NED on the GCS link")
        ground = _height(tap)
        mp.send("arm throttle")
        gs.wait(lambda: tap.armed(), 3, "armed")

        t = mp.send("takeoff 2.5")
        mp.expect("Taking off to 2.5 meters")
        gs.wait(lambda: _commands(tap, NAV_TAKEOFF, t), 3, "NAV_TAKEOFF on the wire")
        (cmd,) = _commands(tap, NAV_TAKEOFF, t)
        params = [cmd.param1, cmd.param2, cmd.param3, cmd.param4, cmd.param5, cmd.param6]
        assert params == [0.0] * 6 and cmd.param7 == 2.5, (params, cmd.param7)
        gs.wait(lambda: tap.acks(NAV_TAKEOFF, t), 3, "NAV_TAKEOFF acked")
        mp.expect("Already higher than takeoff altitude")  # PX4's takeoff.cpp, as STATUSTEXT
        # no climb: watch the height for longer than a 2.5 m takeoff takes to pass the first
        # metre (PX4's MPC_TKO_SPEED 1.5 m/s after its 3 s ramp; the positive control below
        # passes 2.2 m in about 4.5 s)
        top, end = ground, time.monotonic() + 4.5
        while time.monotonic() < end:
            top = max(top, _height(tap) or ground)
            mp.pump(0.05)
        assert top - ground < 1.0, (
            f"`takeoff 2.5` climbed {top - ground:.2f} m (acks {tap.acks(NAV_TAKEOFF, t)}, "
            f"mode {tap.mode()})"
        )

        if not tap.armed():  # PX4 disarms a landed vehicle after COM_DISARM_PRFLT
            mp.send("arm throttle")
            gs.wait(lambda: tap.armed(), 3, "armed again")
        gs.wait(lambda: "Saved" in mp.transcript.getvalue(), 10, "MAVProxy has the parameters")
        t = mp.send("param set MIS_TAKEOFF_ALT 2.5")
        gs.wait(
            lambda: any(
                s.msg.param_id == "MIS_TAKEOFF_ALT" and s.msg.param_value == 2.5
                for s in tap.received("PARAM_VALUE", t)
            ),
            3,
            "PARAM_VALUE MIS_TAKEOFF_ALT = 2.5 after `param set`",
        )
        t = mp.send("long NAV_TAKEOFF 0 0 0 nan nan nan nan")
        gs.wait(lambda: ACCEPTED in tap.acks(NAV_TAKEOFF, t), 3, "NaN-param NAV_TAKEOFF accepted")
        (cmd,) = _commands(tap, NAV_TAKEOFF, t)
        assert math.isnan(cmd.param5) and math.isnan(cmd.param6) and math.isnan(cmd.param7)
        gs.wait(
            lambda: (_height(tap, t) or ground) - ground >= 2.2,
            15,
            "NaN-param NAV_TAKEOFF climbs to MIS_TAKEOFF_ALT",
        )
