"""Hostile input over UDP: 10,000 random or corrupted datagrams plus out-of-range setpoints.

No exception escapes, no invalid setpoint reaches the physics (counted, reported in STATUSTEXT),
and valid traffic keeps being served."""

import math
import random
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.autopilot.test_offboard import q_from_zyx, running_sim, stream  # noqa: F401
from tests.helpers.wait import wait_until

pytestmark = pytest.mark.timeout(120)


def _valid_packets(probe):
    msgs = [
        mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.4),
        mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
        mavlink2.MAVLink_param_request_list_message(1, 1),
        mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
    ]
    return [bytes(m.pack(probe.mav)) for m in msgs]


def _drained(sim, timeout: float = 30.0) -> None:
    """Wait until the simulator has read the flood: its datagram counters stop moving.

    On a loaded machine the sim thread drains 10,000 datagrams more slowly than they are sent,
    and what comes next must not be lost in a full socket buffer (UDP drops it, as it should)."""
    end = time.monotonic() + timeout
    last, since = None, time.monotonic()
    while time.monotonic() < end:
        n = sum(link.datagrams for m in sim.mavlink for link in m.links)
        if n != last:
            last, since = n, time.monotonic()
        elif time.monotonic() - since > 0.3:
            return
        time.sleep(0.05)


def _empty(probe) -> None:
    """Read everything waiting (a recv(0) returns about one datagram)."""
    while probe.recv(0.0):
        pass


def test_garbage_and_bad_setpoints_are_contained(running_sim):  # noqa: F811
    sim, (drone, _, rover, _) = running_sim
    assert drone.wait("HEARTBEAT", 3.0) is not None and rover.wait("HEARTBEAT", 3.0) is not None
    assert drone.command(1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    good_q = q_from_zyx(0.0, -0.1, math.pi / 2)
    stream(drone, good_q, 0.38, 0.3)
    base = list(sim.drone.rotor_speeds)
    assert np.all(np.isfinite(base))

    rng = random.Random(7)
    seeds = _valid_packets(drone)
    for i in range(10_000):
        r = rng.random()
        if r < 0.4:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
        else:
            data = bytearray(rng.choice(seeds))
            for _ in range(rng.randrange(1, 6)):  # flip bytes, keep the framing plausible
                data[rng.randrange(len(data))] = rng.randrange(256)
            if r > 0.8:
                data = data[: rng.randrange(1, len(data))]
            data = bytes(data)
        (drone if i % 2 else rover).write(data)
        if i % 500 == 0:
            _empty(drone)
            _empty(rover)
    _drained(sim)
    # read what queued meanwhile: a full socket buffer would drop the STATUSTEXT asked for below
    _empty(drone)
    _empty(rover)

    nan = float("nan")
    bad = [
        dict(q=[nan, 0, 0, 0], thrust=0.4),
        dict(q=[0.2, 0.1, 0.0, 0.0], thrust=0.4),  # not unit
        dict(q=good_q, thrust=-0.5),
        dict(q=good_q, thrust=1.5),
        dict(q=good_q, thrust=nan),
        dict(q=good_q, thrust=0.4, type_mask=7 | 8 | 16),  # unknown bits
        dict(q=good_q, thrust=0.4, type_mask=3, yaw_rate=float("inf")),
    ]
    before = sim.drone_mavlink.invalid_setpoints
    rover_before = sim.rover_mavlink.invalid_setpoints
    for kw in bad:
        drone.attitude_target(
            kw["q"],
            kw["thrust"],
            type_mask=kw.get("type_mask", 7),
            yaw_rate=kw.get("yaw_rate", 0.0),
        )
    rover.position_target(x=nan, y=1.0, type_mask=0b110111111000)
    rover.position_target(x=1.0, y=1.0, type_mask=0xF000)
    # each one reached its vehicle and was counted there
    wait_until(
        lambda: (
            sim.drone_mavlink.invalid_setpoints - before >= len(bad)
            and sim.rover_mavlink.invalid_setpoints - rover_before >= 2
        ),
        5.0,
        "every bad setpoint counted",
    )
    # and is reported in STATUSTEXT, at most once a second of sim time (a flood must not become
    # a STATUSTEXT flood): a second after these, the next bad setpoint is reported
    counted_at = sim.t
    wait_until(lambda: sim.t > counted_at + 1.0, 5.0, "a second of sim time")
    _empty(drone)
    _empty(rover)
    drone.attitude_target(good_q, 1.5)
    assert drone.wait("STATUSTEXT", 3.0, cond=lambda m: "Rejected" in m.text) is not None
    # the last setpoint in force is still the good one
    sp = sim.drone.setpoint
    assert sp.thrust == pytest.approx(0.38) and np.allclose(sp.q, good_q, atol=1e-6)
    assert np.all(np.isfinite(sim.state.rotor_speeds))
    assert max(sim.state.rotor_speeds) <= sim.drone.physics.max_rotor_speed + 1e-9

    # valid traffic still served on both vehicles
    _empty(drone)
    _empty(rover)
    ack = drone.command(
        1, mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    )
    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert drone.wait("AUTOPILOT_VERSION", 2.0) is not None
    drone.send(mavlink2.MAVLink_param_request_read_message(1, 1, b"MPC_THR_HOVER", -1))
    pv = drone.wait("PARAM_VALUE", 2.0, cond=lambda m: m.param_id == "MPC_THR_HOVER")
    phys = sim.drone.physics
    assert pv.param_value == pytest.approx(phys.mass * phys.gravity / phys.max_thrust, rel=1e-6)
    ack = rover.command(2, mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert sim.drone_mavlink.links[0].bad_data + sim.rover_mavlink.links[0].bad_data > 1000
