"""The rover's winch over MAVLink (issue 15, item 3): a plain pymavlink client on the rover's port.

Against the real Simulator and PyBullet world over real UDP, stepped here (no client of ours):
WINCH_STATUS arrives at 10 Hz with the tension in kg (the load cell's newtons / g_0),
MAV_CMD_DO_WINCH rate control pays out and reels in at the commanded rate (within 5 %, measured
on WINCH_STATUS's own line_length and time_usec), a relative length past max_length or
min_length and a rate above max_speed are DENIED with a STATUSTEXT naming the limit, and a
parted tether is told once as a CRITICAL STATUSTEXT and the ABANDON_LINE flag.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from tetherkite.app.run.command import free_udp_ports  # noqa: E402
from tetherkite.autopilot.mavlink_rover import G0, MAV_WINCH_STATUS_ABANDON_LINE  # noqa: E402
from tetherkite.autopilot.params import AutopilotParams  # noqa: E402
from tetherkite.harness.simulator import Simulator  # noqa: E402
from tetherkite.sim.params import TetherParams, WinchParams, WorldParams  # noqa: E402

pytestmark = pytest.mark.timeout(120)
mavutil.set_dialect("common")
mav = mavutil.mavlink
ROVER = 2
WINCH = WinchParams(initial_length=5.0, min_length=3.0, max_length=8.0, max_speed=0.5)


class RoverClient:
    """A pymavlink ground station (``udpin``) on the rover's offboard port, stepping the sim."""

    def __init__(self, breaking_load: float | None = None, winch: WinchParams | None = WINCH):
        (port,) = free_udp_ports(1)
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        world = WorldParams(seed=2, winch=winch, tether=TetherParams(breaking_load=breaking_load))
        self.sim = Simulator(
            world,
            AutopilotParams(start_airborne=True),
            drone_ports=(0, 0),
            rover_ports=(port, 0),
            record_truth=False,
        )
        self.got: list = []

    def run(self, seconds: float) -> list:
        """Step physics for ``seconds`` of sim time, handling what arrives; what the rover sent."""
        out = []
        for _ in range(int(round(seconds * 240))):
            self.sim.poll()
            self.sim.physics_step()
            out += self._drain()
        return out

    def _drain(self) -> list:
        out = []
        while (m := self.conn.recv_match(blocking=False)) is not None:
            if m.get_srcSystem() == ROVER:
                out.append(m)
        self.got += out
        return out

    def do_winch(self, action: int, length: float = math.nan, rate: float = math.nan):
        """MAV_CMD_DO_WINCH (instance 1) and, once handled, (its COMMAND_ACK, STATUSTEXTs)."""
        self.conn.mav.command_long_send(
            ROVER, 1, mav.MAV_CMD_DO_WINCH, 0, 1, action, length, rate, math.nan, math.nan, 0
        )
        got = self.run(0.05)
        acks = [
            m for m in got if m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_DO_WINCH
        ]
        assert len(acks) == 1, [m.get_type() for m in got]
        return acks[0], [m.text for m in got if m.get_type() == "STATUSTEXT"]

    def close(self) -> None:
        self.sim.close()
        self.conn.close()


@pytest.fixture
def rover():
    client = RoverClient()
    client.run(0.3)  # the rover speaks first: then the client (udpin) knows where to answer
    client.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    client.run(0.5)
    yield client
    client.close()


def _status(msgs):
    return [m for m in msgs if m.get_type() == "WINCH_STATUS"]


def _measured_rate(msgs) -> float:
    """Least-squares slope [m/s] of line_length over time_usec."""
    t = np.array([m.time_usec for m in msgs]) / 1e6
    length = np.array([m.line_length for m in msgs])
    return float(np.polyfit(t, length, 1)[0])


def test_winch_status_at_10_hz_with_tension_in_kg(rover):
    got = rover.run(2.0)
    status = _status(got)
    dt = np.diff([m.time_usec for m in status]) / 1e6
    assert 19 <= len(status) <= 21 and np.allclose(dt, 0.1, atol=1e-5), dt
    s = status[-1]
    assert s.line_length == pytest.approx(5.0, abs=1e-3) and abs(s.speed) < 1e-6
    assert s.status & mav.MAV_WINCH_STATUS_HEALTHY and not s.status & MAV_WINCH_STATUS_ABANDON_LINE
    assert math.isnan(s.voltage) and math.isnan(s.current) and s.temperature == 32767
    # kg: the load cell's newtons (DEBUG_VECT "TETHER" of the same instant) over g_0
    cell = {m.time_usec: m for m in got if m.get_type() == "DEBUG_VECT"}
    pairs = [(m.tension, cell[m.time_usec]) for m in status if m.time_usec in cell]
    assert len(pairs) >= 10
    for kg, sample in pairs:
        newtons = math.sqrt(sample.x**2 + sample.y**2 + sample.z**2)
        assert newtons > 0.3  # the tether carries the drone's pull: a real comparison
        assert kg == pytest.approx(newtons / G0, rel=0.02), (kg, newtons)


@pytest.mark.parametrize("rate", [0.3, -0.3], ids=["pay-out", "reel-in"])
def test_rate_control_changes_the_length_at_that_rate(rover, rate):
    ack, texts = rover.do_winch(mav.WINCH_RATE_CONTROL, rate=rate)
    assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
    rover.run(0.5)  # the drum's acceleration limit (1 m/s^2): up to speed within 0.3 s
    status = _status(rover.run(3.0))
    measured = _measured_rate(status)
    print(f"\nDO_WINCH rate {rate:+.2f} m/s: WINCH_STATUS length changes at {measured:+.5f} m/s")
    assert measured == pytest.approx(rate, rel=0.05)
    assert all(m.speed == pytest.approx(rate, rel=0.05) for m in status)
    assert all(m.status & mav.MAV_WINCH_STATUS_MOVING for m in status)
    # the length is the world's own (WinchState), not a firmware estimate
    assert rover.sim.state.winch.length == pytest.approx(status[-1].line_length, abs=0.2)


def test_a_rate_stops_at_the_limit_and_past_it_is_refused(rover):
    ack, _ = rover.do_winch(mav.WINCH_RATE_CONTROL, rate=-0.5)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    status = _status(rover.run(5.5))  # 2 m to min_length 3 m at 0.5 m/s, then it holds
    last = status[-1]
    assert last.line_length == pytest.approx(WINCH.min_length, abs=0.01), last
    assert last.status & mav.MAV_WINCH_STATUS_FULLY_RETRACTED
    assert not last.status & mav.MAV_WINCH_STATUS_MOVING
    assert min(m.line_length for m in status) >= WINCH.min_length - 0.01
    ack, texts = rover.do_winch(mav.WINCH_RATE_CONTROL, rate=-0.2)
    assert ack.result == mav.MAV_RESULT_DENIED and any("min length 3" in t for t in texts), texts


@pytest.mark.parametrize(
    ("length", "rate", "words"),
    [
        (4.0, math.nan, "max length 8"),
        (-2.5, math.nan, "min length 3"),
        (math.nan, 0.9, "max speed"),
    ],
    ids=["past-max-length", "past-min-length", "above-max-speed"],
)
def test_a_do_winch_past_a_limit_is_denied_with_a_statustext(rover, length, rate, words):
    action = mav.WINCH_RATE_CONTROL if math.isnan(length) else mav.WINCH_RELATIVE_LENGTH_CONTROL
    ack, texts = rover.do_winch(action, length=length, rate=rate)
    assert ack.result == mav.MAV_RESULT_DENIED
    assert any(words in t for t in texts), texts
    rover.run(1.0)
    assert rover.sim.state.winch.length == pytest.approx(5.0, abs=1e-3)  # nothing moved
    # positive control: within the limits the same action is accepted and moves the line
    ok_len, ok_rate = (1.0, math.nan) if action != mav.WINCH_RATE_CONTROL else (math.nan, 0.4)
    ack, texts = rover.do_winch(action, length=ok_len, rate=ok_rate)
    assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
    rover.run(1.5)
    assert rover.sim.state.winch.length > 5.2


@pytest.mark.slow
def test_relative_length_relax_and_unsupported_actions(rover):
    ack, _ = rover.do_winch(mav.WINCH_RELATIVE_LENGTH_CONTROL, length=-1.5, rate=0.25)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    status = _status(rover.run(8.0))
    assert status[-1].line_length == pytest.approx(3.5, abs=0.01)
    assert max(abs(m.speed) for m in status) == pytest.approx(0.25, rel=0.05)  # param4 caps it
    ack, _ = rover.do_winch(mav.WINCH_RELAXED)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    status = _status(rover.run(0.5))
    assert status[-1].status & mav.MAV_WINCH_STATUS_CLUTCH_ENGAGED
    ack, texts = rover.do_winch(mav.WINCH_DELIVER)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED and texts


def test_a_parted_tether_is_told_once_as_critical_statustext_and_abandon_line():
    """Reeling in against the drone's position hold pulls the tether past its 6 N rating."""
    client = RoverClient(breaking_load=6.0)
    try:
        client.run(0.3)
        client.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        before = client.run(0.5)
        assert not [m for m in before if m.get_type() == "STATUSTEXT" and "parted" in m.text]
        ack, _ = client.do_winch(mav.WINCH_RATE_CONTROL, rate=-0.5)
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        got = client.run(4.0)
        w = client.sim.state.winch
        assert w.broken and w.break_end == 1, w
        parted = [m for m in got if m.get_type() == "STATUSTEXT" and "parted" in m.text]
        assert len(parted) == 1, [m.text for m in parted]
        assert parted[0].severity == mav.MAV_SEVERITY_CRITICAL
        assert parted[0].text == f"Tether parted at the rover end at t={w.break_t:.2f} s"
        after = [m for m in _status(got) if m.time_usec / 1e6 > w.break_t + 0.1]
        assert after and all(m.status & MAV_WINCH_STATUS_ABANDON_LINE for m in after)
        assert not any(m.status & mav.MAV_WINCH_STATUS_HEALTHY for m in after)
        assert all(m.tension < 0.01 for m in after)  # nothing on the drum any more
        ack, texts = client.do_winch(mav.WINCH_RATE_CONTROL, rate=0.2)
        assert ack.result == mav.MAV_RESULT_DENIED and any("parted" in t for t in texts)
    finally:
        client.close()


def test_without_a_winch_no_winch_status_and_do_winch_is_unsupported():
    """The paper's fixed tether: the rover says nothing of a winch it does not have."""
    client = RoverClient(winch=None)
    try:
        got = client.run(1.5)
        assert any(m.get_type() == "LOCAL_POSITION_NED" for m in got)  # the link works
        assert not _status(got)
        ack, texts = client.do_winch(mav.WINCH_RATE_CONTROL, rate=0.2)
        assert ack.result == mav.MAV_RESULT_UNSUPPORTED and any("none fitted" in t for t in texts)
    finally:
        client.close()
