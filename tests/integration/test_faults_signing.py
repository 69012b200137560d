"""MAVLink 2 signing on the running simulator (issue 7): with a key, unsigned or wrongly signed
orders (arm, setpoints) are refused and counted, signed ones obeyed; a stranger without the key
can neither lock the signed client out nor take its telemetry, nor grow the vehicle's memory.

The last three failed before autopilot commit 7c37dc7: pymavlink 2.4.50's `check_signature`
stores a stream's timestamp *before* it has checked the signature, and `UdpLink.receive` followed
the source of any good message, unsigned heartbeats included. See docs/faults.md.
"""

from __future__ import annotations

import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.probe import Probe
from tests.helpers.wait import wait_until
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.harness.simulator import Simulator

pytestmark = pytest.mark.timeout(60)

KEY = bytes.fromhex("a5" * 32)
OTHER_KEY = bytes.fromhex("5a" * 32)
ARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
Q_LEVEL_EAST = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]  # yaw 90 deg NED


@pytest.fixture
def signed_sim(sim_rig):
    from tetherkite.sim.params import WorldParams

    sim, probes = sim_rig.with_probes(
        WorldParams(seed=11), AutopilotParams(), signing_key=KEY, record_truth=False
    )
    sim_rig.start(sim)
    assert probes[0].wait("HEARTBEAT", 3.0) is not None
    return sim, probes[0]


def _client(sim: Simulator, key: bytes | None, sysid: int = 255) -> Probe:
    """A ground client writing to the drone's offboard socket (signed with `key`, or not)."""
    c = Probe(sysid=sysid, signing_key=key)
    c.peer = sim.drone_mavlink.links[0].local_address
    return c


def _forged(msg, sysid: int, compid: int, link_id: int, timestamp: int) -> bytes:
    """`msg` framed as signed by (link_id, sysid, compid) with `timestamp`, signature garbage."""

    class _Sink:
        def write(self, _b):
            pass

    mav = mavlink2.MAVLink(_Sink(), srcSystem=sysid, srcComponent=compid)
    frame = bytearray(msg.pack(mav))
    frame[2] |= mavlink2.MAVLINK_IFLAG_SIGNED
    body = frame[:-2]
    crc = mavlink2.x25crc(body[1:])
    crc.accumulate(struct.pack("B", msg.crc_extra))
    return (
        bytes(body)
        + struct.pack("<H", crc.crc)
        + bytes([link_id])[:1]
        + (timestamp.to_bytes(6, "little") + b"\x00" * 6)
    )


def _rejected(sim: Simulator) -> int:
    return sum(lk.rejected_unsigned for lk in sim.drone_mavlink.links)


def _signed_orders_are_obeyed(sim: Simulator, drone: Probe) -> None:
    """The signed client's arm and setpoint on the same socket take effect: the refusals the
    tests check are the key's doing, not a path that would have observed nothing anyway."""
    ack = drone.command(1, ARM, 1)
    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert sim.drone.commander.armed
    drone.attitude_target(Q_LEVEL_EAST, 0.5, time_boot_ms=1234)
    wait_until(lambda: sim.drone.setpoint is not None, 2.0, "the signed setpoint taken")
    assert sim.drone.setpoint.time_boot_ms == 1234


def test_unsigned_arm_and_setpoint_are_refused_and_counted(signed_sim):
    sim, drone = signed_sim
    stranger = _client(sim, None)
    try:
        r0 = _rejected(sim)
        assert stranger.command(1, ARM, 1, timeout=0.7) is None  # no answer to an unsigned order
        for k in range(20):
            stranger.attitude_target(Q_LEVEL_EAST, 0.5, time_boot_ms=k)
        # every order reached the vehicle and was refused there
        wait_until(lambda: _rejected(sim) - r0 >= 21, 5.0, "21 unsigned orders refused")
        assert _rejected(sim) - r0 == 21
        assert not sim.drone.commander.armed
        assert sim.drone.setpoint is None, "an unsigned setpoint was taken"
    finally:
        stranger.close()
    _signed_orders_are_obeyed(sim, drone)


def test_wrongly_signed_arm_is_refused(signed_sim):
    sim, drone = signed_sim
    impostor = _client(sim, OTHER_KEY)
    signing = sim.drone_mavlink.links[0].mav.signing
    try:
        assert impostor.command(1, ARM, 1, timeout=0.7) is None
        wait_until(lambda: signing.badsig_count >= 1, 2.0, "the impostor's arm read")
        assert not sim.drone.commander.armed
    finally:
        impostor.close()
    _signed_orders_are_obeyed(sim, drone)


def test_signed_arm_and_setpoint_are_obeyed(signed_sim):
    sim, drone = signed_sim
    _signed_orders_are_obeyed(sim, drone)
    assert _rejected(sim) == 0


def test_a_forged_future_timestamp_does_not_lock_out_the_signed_client(signed_sim):
    sim, drone = signed_sim
    attacker = _client(sim, None)
    try:
        hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        signing = sim.drone_mavlink.links[0].mav.signing
        bad0 = signing.badsig_count
        # the signed client's own stream key (link 0, sysid 255, compid 190), time at the maximum
        attacker.sock.sendto(_forged(hb, 255, 190, 0, 2**48 - 1), attacker.peer)
        wait_until(lambda: signing.badsig_count > bad0, 2.0, "the forged frame read")
        ack = drone.command(1, ARM, 1)
        assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    finally:
        attacker.close()


def test_an_unsigned_stranger_cannot_take_the_telemetry(signed_sim):
    sim, drone = signed_sim
    link = sim.drone_mavlink.links[0]
    hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    stranger = _client(sim, None)
    newcomer = _client(sim, KEY, sysid=254)
    try:
        read = link.datagrams
        stranger.send(hb)
        wait_until(lambda: link.datagrams > read, 2.0, "the stranger's heartbeat read")
        drone.recv(0.0)
        assert drone.wait("HEARTBEAT", 2.5) is not None, "telemetry went to the stranger"
        # positive control: a signed newcomer does take the telemetry, and the client sees it go
        newcomer.send(hb)
        assert newcomer.wait("HEARTBEAT", 2.5) is not None
        drone.recv(0.0)
        assert drone.wait("HEARTBEAT", 1.5) is None  # heartbeats are 1 Hz
    finally:
        stranger.close()
        newcomer.close()


def test_forged_signatures_from_many_sources_do_not_grow_the_stream_table(signed_sim):
    sim, _ = signed_sim
    attacker = _client(sim, None)
    signer = _client(sim, KEY, sysid=254)
    signing = sim.drone_mavlink.links[0].mav.signing
    try:
        hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        now = int((time.time() - 1420070400) * 1e5)
        bad0, known = signing.badsig_count, set(signing.stream_timestamps)
        for i in range(3000):
            attacker.sock.sendto(_forged(hb, i % 256, i // 256, 7, now), attacker.peer)
            if i % 200 == 0:
                time.sleep(0.01)  # pacing: the socket buffer must not overflow
        wait_until(lambda: signing.badsig_count - bad0 >= 3000, 10.0, "3000 forgeries read")
        # only streams that proved the key may be remembered: none of these
        kept = set(signing.stream_timestamps) - known
        assert kept == set(), f"{len(kept)} stream keys kept from forged frames"
        # positive control: a real signer's stream is remembered, and the check sees it
        signer.send(hb)
        wait_until(lambda: set(signing.stream_timestamps) - known, 2.0, "the signer remembered")
        assert set(signing.stream_timestamps) - known == {(0, 254, 190)}
    finally:
        attacker.close()
        signer.close()


def test_sim_binds_loopback_unless_asked():
    from tetherkite.sim.params import WorldParams

    sim = Simulator(WorldParams(seed=1), AutopilotParams(), record_truth=False,
                    drone_ports=(40100, 40101), rover_ports=(40102, 40103))  # fmt: skip
    try:
        hosts = {host for links in sim.listening().values() for host, _, _ in links}
        assert hosts == {"127.0.0.1"}
    finally:
        sim.close()
