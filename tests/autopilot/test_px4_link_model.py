"""PX4's link model (issue 11, item 6): each link has its own streams, PX4 SITL's defaults for its
mode, and SET_MESSAGE_INTERVAL / GET_MESSAGE_INTERVAL / REQUEST_MESSAGE act on the link they
arrive on. Two pymavlink clients, one on the offboard port (PX4 mode "onboard") and one on the
ground-station port ("normal" plus px4-rc.mavlink's 50 Hz streams), against the real Simulator.
"""

from __future__ import annotations

import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from tetherkite.autopilot.params import AutopilotParams  # noqa: E402
from tetherkite.autopilot.streams import PX4_STREAM_HZ, SITL_GCS_HZ  # noqa: E402

pytestmark = pytest.mark.timeout(120)
mavutil.set_dialect("common")  # MAVLink 2 (MAVLINK20 set before the import)
mav = mavutil.mavlink


class Client:
    """A pymavlink ground-side connection (``udpin``, as MAVSDK and QGC listen) and what it got."""

    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.got: list = []

    def poll(self) -> list:
        """Everything waiting now (from the drone)."""
        out = []
        while (m := self.conn.recv_match(blocking=False)) is not None:
            if m.get_srcSystem() == 1:
                out.append(m)
        self.got += out
        return out

    def drain(self, seconds: float) -> list:
        return listen(seconds, self)[0]

    def command(self, cmd: int, *params: float, timeout: float = 3.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.conn.recv_match(blocking=True, timeout=0.05)
            if m is None or m.get_srcSystem() != 1:
                continue
            self.got.append(m)
            if m.get_type() == "COMMAND_ACK" and m.command == cmd:
                return m
        return None

    def close(self) -> None:
        self.conn.close()


def listen(seconds: float, *clients: Client) -> list[list]:
    """What each client receives over ``seconds``, all read together (a socket left unread for
    seconds would overflow its kernel buffer at these rates)."""
    out = [[] for _ in clients]
    end = time.monotonic() + seconds
    while True:
        for i, c in enumerate(clients):
            out[i] += c.poll()
        if time.monotonic() >= end:
            return out
        time.sleep(0.002)


def _rate(msgs, kind: str, seconds: float) -> float:
    return sum(m.get_type() == kind for m in msgs) / seconds


@pytest.fixture
def two_links(sim_rig, udp_ports):
    from tetherkite.sim.params import WorldParams

    assert mav.WIRE_PROTOCOL_VERSION == "2.0"
    offb_port, gcs_port = udp_ports(2)
    offb, gcs = sim_rig.client(Client(offb_port)), sim_rig.client(Client(gcs_port))
    sink = sim_rig.probe()
    sim = sim_rig.simulator(
        WorldParams(),
        AutopilotParams(start_airborne=True),
        drone_ports=(offb_port, gcs_port),
        rover_ports=(sink.port, 0),
        record_truth=False,
    )
    sim_rig.start(sim)
    for c in (offb, gcs):
        assert c.conn.wait_heartbeat(timeout=5) is not None
    return sim, offb, gcs


def test_each_link_streams_px4_sitls_defaults_for_its_mode(two_links):
    sim, offb, gcs = two_links
    window = 3.0
    listen(0.5, offb, gcs)  # past the start
    got_o, got_g = listen(window, offb, gcs)
    onboard, normal = PX4_STREAM_HZ["onboard"], {**PX4_STREAM_HZ["normal"], **SITL_GCS_HZ}
    print(
        "\nmeasured Hz (offboard | gcs): "
        + ", ".join(
            f"{k} {_rate(got_o, k, window):.1f} | {_rate(got_g, k, window):.1f}"
            for k in ("ATTITUDE", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "SYS_STATUS", "VFR_HUD")
        )
    )
    for kind in ("ATTITUDE", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "SYS_STATUS", "VFR_HUD",
                 "LOCAL_POSITION_NED", "ALTITUDE"):  # fmt: skip
        assert _rate(got_o, kind, window) == pytest.approx(onboard[kind], rel=0.25), kind
    for kind in ("ATTITUDE", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "VFR_HUD", "LOCAL_POSITION_NED"):
        assert _rate(got_g, kind, window) == pytest.approx(normal[kind], rel=0.3), kind
    # SYSTEM_TIME is an onboard-mode stream only
    assert _rate(got_o, "SYSTEM_TIME", window) > 0 and _rate(got_g, "SYSTEM_TIME", window) == 0


def test_an_interval_set_on_the_offboard_port_leaves_the_gcs_ports_streams(two_links):
    """The offboard client stops GLOBAL_POSITION_INT and slows ATTITUDE to 2 Hz on its link; the
    ground station still gets both at 50 Hz. Positive control: before, both links had them at
    50 Hz or more, and the offboard link's rates really changed."""
    sim, offb, gcs = two_links
    before_o, before_g = listen(1.0, offb, gcs)
    assert _rate(before_o, "GLOBAL_POSITION_INT", 1.0) > 35
    assert _rate(before_g, "GLOBAL_POSITION_INT", 1.0) > 35
    gpi, att = mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_ATTITUDE
    set_iv = mav.MAV_CMD_SET_MESSAGE_INTERVAL
    assert offb.command(set_iv, gpi, -1).result == mav.MAV_RESULT_ACCEPTED
    assert offb.command(set_iv, att, 500_000).result == mav.MAV_RESULT_ACCEPTED
    listen(0.2, offb, gcs)
    after_o, after_g = listen(2.0, offb, gcs)
    assert _rate(after_o, "GLOBAL_POSITION_INT", 2.0) == 0
    assert _rate(after_o, "ATTITUDE", 2.0) == pytest.approx(2.0, abs=1.0)
    assert _rate(after_g, "GLOBAL_POSITION_INT", 2.0) > 35
    assert _rate(after_g, "ATTITUDE", 2.0) > 35
    # GET_MESSAGE_INTERVAL answers each link's own value
    get_iv = mav.MAV_CMD_GET_MESSAGE_INTERVAL

    def interval(client, msg_id):
        client.got.clear()
        assert client.command(get_iv, msg_id).result == mav.MAV_RESULT_ACCEPTED
        client.drain(0.2)
        return [m.interval_us for m in client.got if m.get_type() == "MESSAGE_INTERVAL"][-1]

    assert interval(offb, gpi) == -1 and interval(gcs, gpi) == 20_000
    assert interval(offb, att) == 500_000 and interval(gcs, att) == 20_000
    # 0 restores the link's default: onboard mode's 50 Hz
    assert offb.command(set_iv, gpi, 0).result == mav.MAV_RESULT_ACCEPTED
    assert interval(offb, gpi) == 20_000


def test_request_message_answers_on_the_link_it_came_from(two_links):
    sim, offb, gcs = two_links
    listen(0.3, offb, gcs)
    gcs.got.clear()
    offb.got.clear()
    ack = gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    listen(0.3, offb, gcs)
    assert any(m.get_type() == "AUTOPILOT_VERSION" for m in gcs.got)
    assert not any(m.get_type() == "AUTOPILOT_VERSION" for m in offb.got)
    # positive control: asked on the offboard link, it comes there
    assert (
        offb.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == 0
    )
    offb.drain(0.3)
    assert any(m.get_type() == "AUTOPILOT_VERSION" for m in offb.got)
