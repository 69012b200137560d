"""Lockstep clock: tick markers, setpoints carrying the tick time, identical telemetry twice."""

import math
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.autopilot.test_offboard import q_from_zyx
from tests.helpers.probe import Probe
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.harness.simulator import Simulator

pytestmark = pytest.mark.timeout(120)
TICKS = 120  # 2.4 s of sim time at 50 Hz


def _nan_as_text(v):
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    if isinstance(v, (list, tuple)):
        return tuple(_nan_as_text(x) for x in v)
    return v


def _fields(m) -> dict:
    """A message's fields, NaN (what PX4 sends for "unknown") as "nan": equal runs compare equal."""
    return {k: _nan_as_text(v) for k, v in m.to_dict().items()}


def fly_lockstep(seed: int):
    """Run a lockstep sim against a scripted client; return per-tick telemetry of both links."""
    from tetherkite.sim.params import WorldParams

    drone, dgcs, rover, rgcs = (Probe() for _ in range(4))
    sim = Simulator(
        WorldParams(seed=seed),
        AutopilotParams(lockstep_timeout=5.0),
        control_hz=50,
        lockstep=True,
        drone_ports=(drone.port, dgcs.port),
        rover_ports=(rover.port, rgcs.port),
    )
    th = threading.Thread(target=sim.run, kwargs=dict(duration=TICKS / 50), daemon=True)
    wall = time.monotonic()
    th.start()
    buckets: dict[int, list] = {}
    pending = {1: [], 2: []}
    markers = {1: -1, 2: -1}
    k = 0
    thrust = 0.3875
    try:
        while k <= TICKS and th.is_alive():
            for sysid, probe in ((1, drone), (2, rover)):
                for m in probe.recv(0.0 if pending[sysid] else 0.002):
                    pending[sysid].append(m)
                    if m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == 20 * k:
                        markers[sysid] = k
            if markers[1] != k or markers[2] != k:
                continue
            if k > 0:
                buckets[k] = [
                    (s, m.get_type(), tuple(sorted(_fields(m).items())))
                    for s in (1, 2)
                    for m in pending[s]
                ]
            pending = {1: [], 2: []}
            ms = 20 * k
            if k == 0:
                for probe, sysid in ((drone, 1), (rover, 2)):
                    assert probe.command(sysid, 400, 1).result == 0
                assert drone.command(1, mavlink2.MAV_CMD_DO_SET_MODE, 1, 4, 3).result == 0
            if k == 60:
                for probe, sysid in ((drone, 1), (rover, 2)):
                    ack = probe.command(sysid, mavlink2.MAV_CMD_DO_SET_MODE, 1, 6, 0)
                    assert ack.result == 0
            pitch = -0.1005 + 0.1 * math.sin(k / 10.0)
            drone.attitude_target(q_from_zyx(0.0, pitch, math.pi / 2), thrust, time_boot_ms=ms)
            rover.position_target(x=1.0, y=-1.0, time_boot_ms=ms)
            k += 1
        th.join(30)
    finally:
        elapsed = time.monotonic() - wall
        timeouts = sim.lockstep_timeouts
        truth = {n: np.asarray(v) for n, v in sim.truth.rows.items()}
        sim.close()
        for p in (drone, dgcs, rover, rgcs):
            p.close()
    return buckets, truth, timeouts, elapsed


def test_same_seed_same_telemetry_and_tick_protocol():
    a, truth_a, timeouts_a, wall_a = fly_lockstep(11)
    b, truth_b, timeouts_b, wall_b = fly_lockstep(11)
    print(f"lockstep: {TICKS} ticks in {wall_a:.2f} s and {wall_b:.2f} s wall")
    assert timeouts_a == timeouts_b == 0
    # the final tick's marker may race the sim's exit; every tick before it must be there
    assert set(range(1, TICKS)) <= set(a) and set(range(1, TICKS)) <= set(b)
    for k in range(1, TICKS):
        assert a[k] == b[k], f"tick {k} differs"
    for name in ("drone_pos", "drone_quat", "rover_pos", "rotor_speeds", "drone_mode"):
        assert np.array_equal(truth_a[name], truth_b[name]), name
    assert len(truth_a["t"]) == TICKS + 1
    # each tick ends with the markers, carrying the tick time
    for k, msgs in a.items():
        for sysid in (1, 2):
            last = [m for m in msgs if m[0] == sysid][-1]
            assert last[1] == "SYSTEM_TIME" and dict(last[2])["time_boot_ms"] == 20 * k
    # DEBUG_VECT "TETHER" at the load cell's own sample times (80 Hz), NED newtons
    tether = [dict(m[2]) for k in sorted(a) for m in a[k] if m[1] == "DEBUG_VECT"]
    assert tether and all(t["name"] == "TETHER" for t in tether)
    times = np.array([t["time_usec"] for t in tether]) * 1e-6
    assert np.allclose(np.diff(times), 1 / 80, atol=1 / 240 + 1e-6)
    modes = [
        dict(m[2])["custom_mode"]
        for k in sorted(a)
        for m in a[k]
        if m[1] == "HEARTBEAT" and m[0] == 1
    ]
    assert (4 << 16 | 3 << 24) in modes and 6 << 16 in modes  # LOITER, then OFFBOARD
    # the rover drove toward its goal (north 1, east -1 in NED = W (-1, 1))
    assert truth_a["rover_pos"][-1][0] < truth_a["rover_pos"][0][0]


def test_a_timed_out_client_is_waited_for_again_once_it_sends_any_setpoint():
    """A restarted client, or one a tick behind a sim that stopped waiting for it, answers an
    earlier tick than the sim's: it is present again and waited for from that tick on, which
    brings it back into step (waiting only for a setpoint of the sim's own tick would leave it
    one tick behind for good)."""
    from tetherkite.app.run.command import free_udp_ports
    from tetherkite.sim.params import WorldParams

    a, b, c, d = free_udp_ports(4)
    sim = Simulator(
        WorldParams(), control_hz=50, lockstep=True, drone_ports=(a, b), rover_ports=(c, d),
        record_truth=False,
    )  # fmt: skip
    drone, rover = sim.mavlink
    schedule = sim.schedule
    try:
        drone.last_setpoint_ms = rover.last_setpoint_ms = 20
        assert schedule.waiting_for(40) == {0, 1}
        schedule.time_out(40, {0, 1})  # both clients gone: not waited for
        assert schedule.waiting_for(60) == set() and sim.lockstep_timeouts == 1
        drone.last_setpoint_ms = 40  # the drone's client is back, a tick behind
        assert schedule.waiting_for(80) == {0}  # waited for at this tick; the rover's still gone
        drone.last_setpoint_ms = 80
        assert schedule.waiting_for(80) == set()
        rover.last_setpoint_ms = 80  # the rover's client back, in step at once
        assert schedule.waiting_for(80) == set() and schedule.waiting_for(100) == {0, 1}
    finally:
        sim.close()
