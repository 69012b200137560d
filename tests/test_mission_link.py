"""The ground client's MAVLink link over real loopback sockets: address lock, signing."""

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from tetherkite.mission.link import MavLink


def _vehicle(key=None, sysid=1):
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.link_id = 0
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    return mav, sock


def _heartbeat(mav):
    return mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav)


def _poll(link, timeout=1.0):
    end, out = time.monotonic() + timeout, []
    while time.monotonic() < end and not out:
        out = link.poll()
        time.sleep(0.01)
    return out


def test_a_forged_future_timestamp_does_not_lock_out_the_signed_vehicle():
    key = bytes(range(32))
    link = MavLink("udpin:127.0.0.1:0", signing_key=key)
    dest = ("127.0.0.1", link.local_port)
    mav, sock = _vehicle(key)
    try:
        sock.sendto(_heartbeat(mav), dest)
        assert [m.get_type() for m in _poll(link)] == ["HEARTBEAT"]
        # the same stream's next frame with the timestamp pushed to 2^48 - 1: signature wrong
        forged = bytearray(_heartbeat(mav))
        forged[-12:-6] = (2**48 - 1).to_bytes(6, "little")
        sock.sendto(bytes(forged), dest)
        assert _poll(link, 0.3) == []
        sock.sendto(_heartbeat(mav), dest)  # genuine, an ordinary timestamp
        assert [m.get_type() for m in _poll(link)] == ["HEARTBEAT"]
        assert len(link.mav.signing.stream_timestamps) == 1
    finally:
        sock.close()
        link.close()


def test_unsigned_telemetry_is_refused_when_a_key_is_set():
    link = MavLink("udpin:127.0.0.1:0", signing_key=bytes(32))
    mav, sock = _vehicle(None)
    try:
        sock.sendto(_heartbeat(mav), ("127.0.0.1", link.local_port))
        assert _poll(link, 0.3) == []
    finally:
        sock.close()
        link.close()


def test_a_stranger_cannot_take_the_link_while_the_vehicle_is_alive():
    link = MavLink("udpin:127.0.0.1:0")
    dest = ("127.0.0.1", link.local_port)
    (mav, vehicle), (smav, stranger) = _vehicle(), _vehicle(sysid=1)
    try:
        vehicle.sendto(_heartbeat(mav), dest)
        assert len(_poll(link)) == 1
        stranger.sendto(_heartbeat(smav), dest)
        assert _poll(link, 0.3) == [] and link.foreign == 1
        assert link.peer == vehicle.getsockname()
    finally:
        vehicle.close()
        stranger.close()
        link.close()


def test_a_truncated_datagram_does_not_swallow_the_next_one():
    link = MavLink("udpin:127.0.0.1:0")
    dest = ("127.0.0.1", link.local_port)
    mav, sock = _vehicle()
    try:
        sock.sendto(_heartbeat(mav)[:7], dest)  # a frame cut short
        time.sleep(0.05)
        assert link.poll() == []
        sock.sendto(_heartbeat(mav), dest)
        assert [m.get_type() for m in _poll(link)] == ["HEARTBEAT"]
    finally:
        sock.close()
        link.close()
