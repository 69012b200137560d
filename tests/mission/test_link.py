"""The ground client's MAVLink link over real loopback sockets: address lock, signing."""

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from tests.helpers.wait import wait_until
from tetherkite.mission.link import MavLink

KEY = bytes(range(32))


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


def _exchange(link, sock, frame: bytes) -> list[str]:
    """Send one datagram from ``sock`` and return the types of the messages the link accepts,
    once it has read that datagram (so an empty list means refused, not "not arrived yet")."""
    read, out = link.datagrams, []

    def arrived():
        out.extend(m.get_type() for m in link.poll())
        return link.datagrams > read

    sock.sendto(frame, link.local_address)
    wait_until(arrived, 2.0, "the datagram read by the link")
    return out


def test_a_forged_future_timestamp_does_not_lock_out_the_signed_vehicle():
    link = MavLink("udpin:127.0.0.1:0", signing_key=KEY)
    mav, sock = _vehicle(KEY)
    try:
        assert _exchange(link, sock, _heartbeat(mav)) == ["HEARTBEAT"]
        # the same stream's next frame with the timestamp pushed to 2^48 - 1: signature wrong
        forged = bytearray(_heartbeat(mav))
        forged[-12:-6] = (2**48 - 1).to_bytes(6, "little")
        assert _exchange(link, sock, bytes(forged)) == []
        # genuine, an ordinary timestamp
        assert _exchange(link, sock, _heartbeat(mav)) == ["HEARTBEAT"]
        assert len(link.mav.signing.stream_timestamps) == 1
    finally:
        sock.close()
        link.close()


def test_unsigned_telemetry_is_refused_when_a_key_is_set():
    link = MavLink("udpin:127.0.0.1:0", signing_key=KEY)
    mav, sock = _vehicle(None)
    signed_mav, _ = _vehicle(KEY)
    try:
        assert _exchange(link, sock, _heartbeat(mav)) == []
        # positive control: the same heartbeat signed with the key is taken
        assert _exchange(link, sock, _heartbeat(signed_mav)) == ["HEARTBEAT"]
    finally:
        sock.close()
        link.close()


def test_a_stranger_cannot_take_the_link_while_the_vehicle_is_alive():
    link = MavLink("udpin:127.0.0.1:0")
    (mav, vehicle), (smav, stranger) = _vehicle(), _vehicle(sysid=1)
    try:
        assert _exchange(link, vehicle, _heartbeat(mav)) == ["HEARTBEAT"]
        assert _exchange(link, stranger, _heartbeat(smav)) == [] and link.foreign == 1
        assert link.peer == vehicle.getsockname()
        assert _exchange(link, vehicle, _heartbeat(mav)) == ["HEARTBEAT"]  # still the vehicle's
    finally:
        vehicle.close()
        stranger.close()
        link.close()


def test_a_truncated_datagram_does_not_swallow_the_next_one():
    link = MavLink("udpin:127.0.0.1:0")
    mav, sock = _vehicle()
    try:
        assert _exchange(link, sock, _heartbeat(mav)[:7]) == []  # a frame cut short
        assert _exchange(link, sock, _heartbeat(mav)) == ["HEARTBEAT"]
    finally:
        sock.close()
        link.close()


def test_each_frame_the_client_sends_has_the_next_sequence_number():
    """PX4 counts lost frames by gaps in MAVLink's sequence numbers: the client numbers its
    frames 0, 1, 2, ... (wrapping at 256), as any MAVLink sender must."""
    mav, sock = _vehicle()
    link = MavLink(f"udpout:127.0.0.1:{sock.getsockname()[1]}", 255, 190)
    try:
        sock.settimeout(2.0)
        parser = mavlink.MAVLink(None)
        seqs = []
        for _ in range(258):
            link.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
            (msg,) = parser.parse_buffer(sock.recv(512))
            seqs.append(msg.get_seq())
        assert seqs == [i % 256 for i in range(258)]
    finally:
        link.close()
        sock.close()


def _tlog_records(path) -> list[tuple[int, bytes]]:
    """(stamp [us], frame) of each record of a .tlog (8-byte big-endian stamp, MAVLink 2 frame)."""
    data, i, out = path.read_bytes(), 0, []
    while i < len(data):
        stamp = int.from_bytes(data[i : i + 8], "big")
        i += 8
        n = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        out.append((stamp, data[i : i + n]))
        i += n
    return out


def test_the_tlog_holds_each_good_frame_stamped_sent_and_received(tmp_path):
    """Every frame of a datagram is logged (garbage between them is not), each with the
    datagram's arrival time; a sent frame with its own; and mavutil reads the file back."""
    from pymavlink import mavutil

    from tetherkite.mission.link import TlogWriter

    tlog = TlogWriter(tmp_path / "t.tlog")
    link = MavLink("udpin:127.0.0.1:0", tlog=tlog)
    mav, sock = _vehicle()
    try:
        frames = [
            mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav),
            mavlink.MAVLink_system_time_message(5, 6).pack(mav),
            mavlink.MAVLink_attitude_message(7, 0.1, 0.2, 0.3, 0, 0, 0).pack(mav),
        ]
        before = time.time()
        got = _exchange(link, sock, frames[0] + b"\x00garbage" + frames[1] + frames[2])
        assert got == ["HEARTBEAT", "SYSTEM_TIME", "ATTITUDE"]
        assert _exchange(link, sock, b"\xfd\x01garbage only") == []
        sent = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        link.send(sent)
        after = time.time()
    finally:
        sock.close()
        link.close()
        tlog.close()
    records = _tlog_records(tmp_path / "t.tlog")
    assert [f for _, f in records] == [*frames, bytes(sent.get_msgbuf())]
    stamps = [s for s, _ in records]
    assert stamps[0] == stamps[1] == stamps[2] <= stamps[3]
    assert int(before * 1e6) <= stamps[0] and stamps[3] <= int(after * 1e6)
    log = mavutil.mavlink_connection(str(tmp_path / "t.tlog"))
    types = []
    while (m := log.recv_match()) is not None:
        types.append(m.get_type())
    assert types == ["HEARTBEAT", "SYSTEM_TIME", "ATTITUDE", "HEARTBEAT"]
