"""The firmware's two sides: a control side with no protocol, and the MAVLink edge beside it.

The edge turns COMMAND_LONG and COMMAND_INT into one typed Command, sends what the control side
says unasked (its notices) as STATUSTEXT before the step's telemetry and only once, refuses a
stream it cannot build, and a command handler is one entry in its table.
"""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.probe import Probe
from tests.helpers.sim import naive_due
from tests.helpers.wait import wait_until
from tetherkite.autopilot.commander import Result
from tetherkite.autopilot.control import Notice, Severity
from tetherkite.autopilot.drone import DroneControl, DronePhysics
from tetherkite.autopilot.mavlink_drone import DroneMavlink
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.setpoints import parse_attitude_target
from tetherkite.autopilot.streams import StreamScheduler
from tetherkite.autopilot.vehicle import parse_command
from tetherkite.common.px4_modes import LAND, OFFBOARD
from tetherkite.sim.state import WorldState

PHYSICS = DronePhysics(1.0, 2.2e-4, 300.0)


def _state() -> WorldState:
    z3 = np.zeros(3)
    level = np.array([0.0, 0.0, 0.0, 1.0])
    return WorldState(
        t=0.0, rover_pos=z3, rover_quat=level, rover_vel=z3, rover_omega=z3,
        drone_pos=np.array([0.0, 0.0, 5.0]), drone_quat=level, drone_vel=z3, drone_omega=z3,
        rotor_speeds=np.zeros(4), tension_rover=z3, tension_drone=z3,
        tether_points=np.zeros((2, 3)), tether_segment_tension=np.zeros(1), wind_force=z3,
        loadcell=None, drone_contact_ground=False,
    )  # fmt: skip


@pytest.fixture
def drone_and_edge():
    probe = Probe()
    drone = DroneControl(PHYSICS, AutopilotParams())
    edge = DroneMavlink(drone, ports=(probe.port,), unix_time_base=0.0)
    drone.observe(_state())
    yield probe, drone, edge
    edge.close()
    probe.close()


def test_command_long_and_command_int_are_one_command_with_nan_read_as_unused():
    long_ = mavlink2.MAVLink_command_long_message(
        1, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 1, 6, math.nan, 0, 0, 0, 0
    )
    int_ = mavlink2.MAVLink_command_int_message(
        1, 1, 0, mavlink2.MAV_CMD_DO_SET_MODE, 0, 0, 1, 6, math.nan, 0, 0, 0, 0
    )
    for msg in (long_, int_):
        msg.pack(mavlink2.MAVLink(None, srcSystem=255, srcComponent=190))
        cmd = parse_command(msg)
        assert cmd.id == mavlink2.MAV_CMD_DO_SET_MODE and cmd.source == (255, 190)
        assert (cmd.param(1), cmd.param(2), cmd.param(3), cmd.param(3, -1.0)) == (1, 6, 0, -1)


def _types(msgs) -> list[str]:
    return [m.get_type() for m in msgs]


def test_a_notice_leaves_as_statustext_before_the_steps_telemetry_and_once(drone_and_edge):
    probe, drone, edge = drone_and_edge
    drone.request_arm(0.0, True, force=True)
    sp = mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.4)
    drone.set_setpoint(parse_attitude_target(sp), 0.0)
    drone.commander.mode = OFFBOARD
    for t in (0.0, 0.5):  # the setpoint is fresh: nothing to say, telemetry only
        drone.update(t)
        edge.publish_due(t)
        got = _types(probe.recv(0.2))
        assert "ATTITUDE" in got and "STATUSTEXT" not in got
    t = 0.5 + drone.params.COM_OF_LOSS_T + 0.1
    drone.update(t)  # the setpoint stream is lost: the failsafe, and its notice
    assert drone.commander.mode == LAND
    assert drone.notices == [
        Notice("Failsafe: offboard lost, level and descend", Severity.CRITICAL)
    ]
    edge.publish_due(t)
    got = probe.recv(0.2)
    assert got[0].get_type() == "STATUSTEXT" and got[0].text.startswith("Failsafe: offboard lost")
    assert got[0].severity == mavlink2.MAV_SEVERITY_CRITICAL
    assert "ATTITUDE" in _types(got[1:]) and drone.notices == []
    drone.update(t + 0.02)
    edge.publish_due(t + 0.02)
    got = _types(probe.recv(0.2))
    assert "ATTITUDE" in got and "STATUSTEXT" not in got


def _command(probe: Probe, edge: DroneMavlink, cmd: int, *params: float):
    """The COMMAND_ACK the edge gives to COMMAND_LONG ``cmd``."""
    p = list(params) + [0.0] * (7 - len(params))
    probe.send(mavlink2.MAVLink_command_long_message(1, 1, cmd, 0, *p))
    wait_until(lambda: edge.poll(0.0) > 0, 2.0, "the edge read the command")
    return probe.wait("COMMAND_ACK", 1.0, cond=lambda m: m.command == cmd)


def test_a_command_handler_is_one_entry_in_the_table(drone_and_edge):
    probe, drone, edge = drone_and_edge
    edge.publish_due(0.0)
    probe.recv(0.2)  # the vehicle has spoken: the probe answers it from now on
    winch = mavlink2.MAV_CMD_DO_WINCH
    assert _command(probe, edge, winch, 1, 2).result == Result.UNSUPPORTED
    lengths = []

    def do_winch(cmd, now):
        lengths.append(cmd.param(3))
        return Result.ACCEPTED, None

    edge.commands[winch] = do_winch
    assert _command(probe, edge, winch, 1, 1, 4.5).result == Result.ACCEPTED
    assert lengths == [4.5]


def test_a_stream_without_a_builder_is_refused_when_the_edge_is_built():
    class Broken(DroneMavlink):
        streamed = (*DroneMavlink.streamed, "WIND_COV")

    with pytest.raises(TypeError, match="WIND_COV"):
        Broken(DroneControl(PHYSICS, AutopilotParams()), ports=())


def test_streams_are_due_at_their_rates_through_interval_changes():
    """Each stream is due at the multiples of its interval (the rule of naive_due), also after
    SET_MESSAGE_INTERVAL disables, enables, resets or speeds one up past the physics rate."""
    hz = {"HEARTBEAT": 1.0, "ATTITUDE": 50.0, "ATTITUDE_TARGET": 10.0, "BATTERY_STATUS": 0.0}
    s = StreamScheduler(hz)
    ref_iv = {n: (1.0 / v if v > 0 else None) for n, v in hz.items()}
    ref_next = dict.fromkeys(hz, 0.0)
    changes = {
        300: ("ATTITUDE", -1),  # disabled
        500: ("BATTERY_STATUS", 250_000),  # enabled at 4 Hz
        700: ("ATTITUDE", 0),  # back to its default
        900: ("HEARTBEAT", 3_000),  # faster than the physics rate
    }
    sent = 0
    for step in range(1, 1400):
        now = step / 240.0
        if step in changes:
            name, us = changes[step]
            s.set_interval_us(name, us, now)
            if us == 0:
                ref_iv[name] = 1.0 / hz[name]
            else:
                ref_iv[name] = None if us < 0 else us * 1e-6
            ref_next[name] = now
        got = s.due(now)
        assert got == naive_due(ref_iv, ref_next, now), f"step {step}"
        sent += len(got)
    assert sent > 0
