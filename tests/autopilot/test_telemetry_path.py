"""The vehicles' telemetry fast path (issue 12) sends what the plain forms sent.

Streams are packed straight from their builders' fields (no pymavlink message object), a physics
step with nothing due on any link costs one compare, and the builders read the step's float
tuples (StepView.vehicles) instead of the full snapshot. Each is checked here against the
straightforward version: the stream table's rule step by step, pymavlink's frames of the message
objects, and the numpy snapshot's values.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.sim import naive_due
from tetherkite.app.scenario import load_scenario, scenario_path
from tetherkite.autopilot.drone import DroneControl, DronePhysics
from tetherkite.autopilot.mavlink_drone import DroneMavlink
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.streams import link_mode, link_rates
from tetherkite.common import frames
from tetherkite.common.mavlink_codec import send_fields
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


class _Frames:
    def __init__(self):
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def _euler(quat_xyzw) -> tuple[float, float, float]:
    return frames.zyx_euler_from_rows(
        frames.rows_enu_flu_to_ned_frd(frames.quat_xyzw_rows(quat_xyzw))
    )


def test_builders_read_the_steps_tuples_as_the_snapshot_holds_them_and_pack_as_objects():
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
        sim.physics_step()  # off the tick: a step whose snapshot nobody has built
        d, r = sim.drone_mavlink, sim.rover_mavlink
        fields = {
            (m, n): m.builders[n]()
            for m in (d, r)
            for n in ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")
        }
        full = sim.state  # the numpy snapshot the builders read before
        ms = d.time_boot_ms
        dp = frames.enu_to_ned_floats(full.drone_pos.tolist())
        dv = frames.enu_to_ned_floats(full.drone_vel.tolist())
        rp = frames.enu_to_ned_floats(full.rover_pos.tolist())
        rv = frames.enu_to_ned_floats(full.rover_vel.tolist())
        assert dp[2] < -1.0 and any(dv)  # flying: the values are not trivial zeros
        assert fields[d, "LOCAL_POSITION_NED"] == (ms, *dp, *dv)
        assert fields[r, "LOCAL_POSITION_NED"] == (ms, *rp, *rv)
        roll, pitch, yaw = _euler(full.rover_quat.tolist())
        rot = frames.quat_xyzw_rows(full.rover_quat.tolist())
        p, q, rr = frames.body_rate_flu_rows(rot, full.rover_omega.tolist())
        assert fields[r, "ATTITUDE"] == (ms, roll, pitch, yaw, p, -q, -rr)
        assert fields[d, "ATTITUDE"][1:4] == _euler(full.drone_quat.tolist())
        for m, pos, vel, quat in ((d, dp, dv, full.drone_quat), (r, rp, rv, full.rover_quat)):
            lat, lon, alt = m.origin.to_global_floats(*pos)
            gpi = fields[m, "GLOBAL_POSITION_INT"]
            assert gpi[1:4] == (int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1e3)))
            assert gpi[5:] == (
                *(int(round(c * 100.0)) for c in vel),
                int(round(math.degrees(_euler(quat.tolist())[2] % (2 * math.pi)) * 100)) % 36000,
            )
        # every builder's fields pack to the frame of the message object build() makes
        for m in (d, r):
            for name in m.builders:
                msg = m.build(name)
                if msg is None:
                    continue
                ref, ours = (mavlink2.MAVLink(_Frames(), m.sysid, 1) for _ in range(2))
                ref.send(msg)
                send_fields(ours, m.classes[name], m.builders[name]())
                assert ours.file.frames == ref.file.frames, name
                assert msg.get_type() == name
    finally:
        sim.close()
        for s in sinks:
            s.close()
