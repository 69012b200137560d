"""The shared UDP MAVLink endpoint (tetherkite.common.endpoint): addresses, batching, parsing."""

import select
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.common.endpoint import (
    MAX_BATCH_DATAGRAM,
    LinkError,
    MavlinkEndpoint,
    batch_datagrams,
    parse_address,
    parse_url,
)


def test_urls_and_addresses_parse_and_errors_name_the_field():
    assert parse_url("udpin:127.0.0.1:14540") == ("udpin", "127.0.0.1", 14540)
    assert parse_url("udpout:10.0.0.2:0") == ("udpout", "10.0.0.2", 0)
    assert parse_address("14540") == ("127.0.0.1", 14540)
    assert parse_address("0.0.0.0:9", "--listen") == ("0.0.0.0", 9)
    for bad, says in (
        ("tcp:127.0.0.1:14540", "link url: expected udpin:HOST:PORT or udpout:HOST:PORT"),
        ("udpin:127.0.0.1:x", "link url: port must be an integer, got 'x'"),
        ("udpin:127.0.0.1:70000", "link url: port must be 0..65535, got 70000"),
    ):
        with pytest.raises(LinkError, match=says):
            parse_url(bad)
    with pytest.raises(LinkError, match="--forward: port must be 0..65535, got 65536"):
        parse_address("127.0.0.1:65536", "--forward")
    with pytest.raises(LinkError, match="--listen: expected HOST:PORT, got ':9'"):
        parse_address(":9", "--listen")


def test_batches_keep_the_order_and_stay_under_the_limit():
    assert MAX_BATCH_DATAGRAM == 1400
    frames = [bytes([k]) * n for k, n in enumerate([600, 600, 300, 1500, 10])]
    datagrams = batch_datagrams(frames)
    assert b"".join(datagrams) == b"".join(frames)
    assert [len(d) for d in datagrams] == [1200, 300, 1500, 10]  # a long frame goes alone
    assert batch_datagrams([]) == []


class _Sink(MavlinkEndpoint):
    def write(self, frame: bytes) -> None:
        pass


def test_each_datagram_parses_alone_and_garbage_is_counted_not_raised():
    ep = _Sink("127.0.0.1", 0, 1, 1)
    try:
        hb = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(ep.mav)
        assert ep.parse(hb[:7]) == [] and ep.bad_data == 0  # a frame cut short ...
        assert [m.get_type() for m in ep.parse(hb + hb)] == ["HEARTBEAT"] * 2  # ... is not kept
        assert ep.bad_data == 0
        assert [m.get_type() for m in ep.parse(b"\x00garbage" + hb)] == ["HEARTBEAT"]
        assert ep.bad_data == 1
    finally:
        ep.close()


def test_the_socket_is_bound_non_blocking_and_counts_what_it_reads():
    ep = _Sink("127.0.0.1", 0, 1, 1)
    try:
        host, port = ep.local_address
        assert host == "127.0.0.1" and port > 0
        assert ep.read() is None and ep.datagrams == 0  # nothing waiting: no block, no error
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.sendto(b"x", ep.local_address)
            assert select.select([ep.sock], [], [], 2.0)[0]
            assert ep.read() == (b"x", s.getsockname()) and ep.datagrams == 1
    finally:
        ep.close()
