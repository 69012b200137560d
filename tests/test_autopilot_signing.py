"""MAVLink 2 signing (issue 7 item 3): with a key, unsigned commands are rejected and counted."""

import threading

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from autopilot.link import parse_signing_key
from autopilot.probe import Probe
from autopilot.simulator import Simulator

pytestmark = pytest.mark.timeout(60)
KEY = bytes(range(32))


def test_signed_link_rejects_unsigned_and_wrongly_signed_commands():
    from sim.params import WorldParams

    with pytest.raises(ValueError, match="signing-key"):
        parse_signing_key("abcd")
    assert parse_signing_key(KEY.hex()) == KEY
    plain, wrong, signed = Probe(), Probe(signing_key=bytes(32)), Probe(signing_key=KEY)
    sinks = [Probe() for _ in range(2)]
    sim = Simulator(
        WorldParams(),
        drone_ports=(plain.port, wrong.port),
        rover_ports=(sinks[0].port, sinks[1].port),
        signing_key=KEY,
    )
    sim.drone.links.append(type(sim.drone.links[0])(signed.port, 1, signing_key=KEY, link_id=2))
    stop = threading.Event()
    th = threading.Thread(target=sim.run, kwargs=dict(stop=stop), daemon=True)
    th.start()
    try:
        for p in (plain, wrong, signed):
            assert p.wait("HEARTBEAT", 3.0) is not None  # telemetry still flows to everyone
        arm = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
        assert plain.command(1, arm, 1, timeout=1.0) is None
        assert wrong.command(1, arm, 1, timeout=1.0) is None
        assert not sim.drone.commander.armed
        assert sum(lk.rejected_unsigned for lk in sim.drone.links) >= 2
        ack = signed.command(1, arm, 1)
        assert ack is not None and ack.result == 0 and sim.drone.commander.armed
    finally:
        stop.set()
        th.join(5)
        sim.close()
        for p in (plain, wrong, signed, *sinks):
            p.close()
