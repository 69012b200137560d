"""The vehicles' telemetry: which streams each physics step sends on each link, and what the
messages say about the simulator's state (the frames of docs/interfaces.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.sim import naive_due
from tetherkite.app.scenario import load_scenario, scenario_path
from tetherkite.autopilot.drone import DroneControl, DronePhysics
from tetherkite.autopilot.mavlink_drone import DroneMavlink
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.streams import link_mode, link_rates
from tetherkite.common import frames
from tetherkite.common.transport import MemoryNetwork
from tetherkite.harness.simulator import Simulator
from tetherkite.sim.state import WorldState

DT = 1.0 / 240.0
PORTS = (14540, 14550)


def _state(t: float) -> WorldState:
    """A drone climbing and turning: every stream has something to say."""
    z3 = np.zeros(3)
    yaw = 0.3 + t
    quat = np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
    return WorldState(
        t=t, rover_pos=z3, rover_quat=np.array([0.0, 0.0, 0.0, 1.0]), rover_vel=z3,
        rover_omega=z3, drone_pos=np.array([1.0 + t, -2.0, 5.0 + t]), drone_quat=quat,
        drone_vel=np.array([1.0, 0.0, 1.0]), drone_omega=np.array([0.0, 0.0, 1.0]),
        rotor_speeds=np.zeros(4), tension_rover=z3, tension_drone=z3,
        tether_points=np.zeros((2, 3)), tether_segment_tension=np.zeros(1), wind_force=z3,
        loadcell=None, drone_contact_ground=False,
    )  # fmt: skip


def _received(sink) -> list[str]:
    """The types of the frames waiting at ``sink``, in order (its inbox emptied)."""
    parser = mavlink2.MAVLink(None)
    out = []
    while sink.inbox:
        data, _ = sink.inbox.popleft()
        out += [m.get_type() for m in parser.parse_buffer(data) or []]
    return out


def test_each_step_sends_the_stream_tables_messages_on_each_link_and_a_late_switch_on():
    net = MemoryNetwork()
    sinks = [net.open("127.0.0.1", p) for p in PORTS]
    drone = DroneControl(DronePhysics(1.0, 2.2e-4, 300.0), AutopilotParams())
    edge = DroneMavlink(drone, ports=PORTS, unix_time_base=0.0, network=net)
    try:
        ref = []
        for i in range(len(PORTS)):
            hz = link_rates(link_mode(i), edge.streamed)
            intervals = {n: (1.0 / v if v > 0 else None) for n, v in hz.items()}
            ref.append((intervals, dict.fromkeys(hz, 0.0)))
        got = {}
        for step in range(600):
            now = step * DT
            if step == 400:  # off everywhere but the GCS link's HEARTBEAT: a quiet stretch
                for i, link in enumerate(edge.links):
                    for name in edge.streamed:
                        if (i, name) != (1, "HEARTBEAT"):
                            link.streams.set_interval_us(name, -1, now)
                            ref[i][0][name] = None
            if step == 457:  # then ALTITUDE at 25 Hz on the offboard link, on its scheduler
                edge.links[0].streams.set_interval_us("ALTITUDE", 40_000, now)
                ref[0][0]["ALTITUDE"], ref[0][1]["ALTITUDE"] = 0.04, now
            drone.observe(_state(now))
            edge.publish_due(now)
            for i, sink in enumerate(sinks):
                got[step, i] = _received(sink)
                assert got[step, i] == naive_due(*ref[i], now), (step, i)
        assert sum(len(v) for v in got.values()) > 800
        assert all(got[step, 0] == [] for step in range(401, 457))
        # at once, then at 25 Hz: the multiples of 40 ms (1.92 s, 1.96 s)
        assert got[457, 0] == ["ALTITUDE"]
        assert [s for s in range(458, 480) if got[s, 0]] == [461, 471]
        assert got[480, 1] == ["HEARTBEAT"] and got[457, 1] == []
    finally:
        edge.close()
        for s in sinks:
            s.close()


def _euler(quat_xyzw) -> tuple[float, float, float]:
    return frames.zyx_euler_from_rows(
        frames.rows_enu_flu_to_ned_frd(frames.quat_xyzw_rows(quat_xyzw))
    )


def test_telemetry_says_what_the_simulator_state_is():
    """A drone in flight at a tick, the rover beside it: LOCAL_POSITION_NED, ATTITUDE and
    GLOBAL_POSITION_INT of both, as the vehicles build them, against the simulator's state."""
    sc = load_scenario(scenario_path("paper-fuzzy"))
    net = MemoryNetwork()
    sinks = [net.open("127.0.0.1", p) for p in (14540, 14541)]
    sim = Simulator(
        sc.world, sc.autopilot, control_hz=sc.rates.control_hz, lockstep=True,
        drone_ports=(14540, 0), rover_ports=(14541, 0), record_truth=False,
        origin=sc.origin, network=net,
    )  # fmt: skip
    try:
        sim.start_lockstep()
        for _ in range(25):
            sim.tick += 1
            sim.advance_tick()
        sim.physics_step()  # off the tick as well
        full = sim.state
        d, r = sim.drone_mavlink, sim.rover_mavlink
        f32 = {"rel": 1e-6, "abs": 1e-6}  # the messages' float32 fields
        for m, pos, vel, quat, omega in (
            (d, full.drone_pos, full.drone_vel, full.drone_quat, full.drone_omega),
            (r, full.rover_pos, full.rover_vel, full.rover_quat, full.rover_omega),
        ):
            ned, ned_vel = frames.enu_to_ned(pos), frames.enu_to_ned(vel)
            lp = m.build("LOCAL_POSITION_NED")
            assert lp.time_boot_ms == m.time_boot_ms
            assert (lp.x, lp.y, lp.z) == pytest.approx(tuple(ned), **f32)
            assert (lp.vx, lp.vy, lp.vz) == pytest.approx(tuple(ned_vel), **f32)
            att = m.build("ATTITUDE")
            assert (att.roll, att.pitch, att.yaw) == pytest.approx(_euler(quat), **f32)
            rate_flu = frames.body_rate_flu_rows(frames.quat_xyzw_rows(quat), omega)
            frd = (rate_flu[0], -rate_flu[1], -rate_flu[2])
            assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx(frd, **f32)
            gpi = m.build("GLOBAL_POSITION_INT")
            lat, lon, alt = m.origin.to_global(*ned)
            assert gpi.lat == round(float(lat) * 1e7) and gpi.lon == round(float(lon) * 1e7)
            assert gpi.alt == round(float(alt) * 1e3)
            assert (gpi.vx, gpi.vy, gpi.vz) == tuple(round(c * 100.0) for c in ned_vel)
        assert full.drone_pos[2] > 1.0 and np.any(full.drone_vel)  # flying: not trivial zeros
    finally:
        sim.close()
        for s in sinks:
            s.close()
