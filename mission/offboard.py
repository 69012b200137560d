"""The ground-side offboard client: connect, take control as PX4 requires, fly the force loop.

It knows the vehicles only through MAVLink (PX4's offboard interface and a rover that streams its
load cell as DEBUG_VECT "TETHER"), so it can fly PX4 SITL or a real vehicle unchanged.

Sequence, per PX4's rules: wait for both heartbeats; on the first tick arm both vehicles, put the
drone in AUTO.LOITER (it is already in the air, on its tether), ask for MPC_THR_HOVER and the
stream rates; stream setpoints for `prestream` seconds (PX4 refuses OFFBOARD without a > 2 Hz
stream for > 1 s); ask for OFFBOARD on both; once both accepted, start the rover's path. The
force-feedback controller runs from the first tick whose inputs are complete, so the drone holds
the tether from the moment its OFFBOARD is accepted, whatever the rover's answer.

Ticks: in lockstep a tick runs when the SYSTEM_TIME markers of both vehicles for the same
time_boot_ms are in (docs/interfaces.md), and every setpoint carries that time_boot_ms; in real
time a tick runs on the client's own clock at `control_hz`.
"""

from __future__ import annotations

import math
import select
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tetherkite.mission import frames, setpoints
from tetherkite.mission.config import MissionConfig
from tetherkite.mission.controllers import ControlInputs, make_controller
from tetherkite.mission.force_estimator import ForceEstimator
from tetherkite.mission.link import MavLink, TlogWriter, mavlink, parse_signing_key
from tetherkite.mission.path import desired, reference_velocity
from tetherkite.mission.runlog import CsvLog, JsonlLog
from tetherkite.mission.telemetry import VehicleState

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
PX4_MAIN_AUTO, PX4_SUB_LOITER, PX4_MAIN_OFFBOARD = 4, 3, 6
ACCEPTED, TEMPORARILY_REJECTED = 0, 1
# A command is re-sent every 0.5 s of vehicle time until acknowledged: 20 tries give a lossy
# link (where command or ack may be lost) and a vehicle that is not ready yet 10 s.
COMMAND_TRIES = 20


def _w(v_ned: np.ndarray) -> np.ndarray:
    """NED telemetry vector in the paper's frame W; NaN until the vehicle has reported it."""
    v = np.asarray(v_ned, dtype=float)
    return frames.ned_to_enu(v) if np.all(np.isfinite(v)) else np.full(3, np.nan)


def _paper_attitude(st: VehicleState) -> tuple[float, float, float]:
    if not all(math.isfinite(a) for a in (st.roll, st.pitch, st.yaw)):
        return (math.nan, math.nan, math.nan)
    return frames.attitude_paper_from_mavlink(st.roll, st.pitch, st.yaw)


class MissionError(RuntimeError):
    """The mission cannot go on (no vehicle, a refused command); the message says which."""


@dataclass
class _Pending:
    """A command sent and not yet acknowledged, re-sent until ACCEPTED or refused too often."""

    name: str
    link: str
    command: int
    params: tuple[float, ...]
    sent_at: float = -math.inf
    tries: int = 0


class OffboardMission:
    def __init__(self, cfg: MissionConfig, lockstep: bool = False, log_dir: Path | None = None):
        self.cfg = cfg
        self.lockstep = lockstep
        key = parse_signing_key(cfg.link.signing_key)
        src = (cfg.link.source_system, cfg.link.source_component)
        # links first: a port that cannot be bound fails before any file is written
        self.links = {
            "drone": MavLink(cfg.link.drone, *src, signing_key=key),
            "rover": MavLink(cfg.link.rover, *src, signing_key=key),
        }
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self._tlog = None
        self._csv = self._explain = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            self._tlog = TlogWriter(self.log_dir / "telemetry.tlog")
            self._csv = CsvLog(self.log_dir / "log.csv")
            self._explain = JsonlLog(self.log_dir / "explain.jsonl")
            for link in self.links.values():
                link.tlog = self._tlog
        self.state = {"drone": VehicleState(), "rover": VehicleState()}
        self.controller = make_controller(cfg.controller, cfg.drone_mass, cfg.gravity)
        self.estimator = ForceEstimator(cfg.controller.estimator)
        self.phase = "connect"
        self._pending: list[_Pending] = []
        self._phase_t0 = 0.0
        self._path_t0: float | None = None
        self._last_ref_vel = np.zeros(2)
        self._last_marker_ms: int | None = None
        self.ticks = 0
        self.stopped_reason = ""
        self._last_cmd = None

    # ---------------------------------------------------------------- plumbing
    def _pump(self, timeout: float) -> None:
        """Wait up to `timeout` wall seconds for datagrams, then fold in everything waiting."""
        socks = list(self.links.values())
        ready, _, _ = select.select(socks, [], [], max(0.0, timeout))
        for name, link in self.links.items():
            if link in ready or timeout == 0.0:
                for msg in link.poll():
                    self._handle(name, msg)

    def _handle(self, name: str, msg) -> None:
        st = self.state[name]
        sysid = msg.get_srcSystem()
        if st.sysid is None:
            # The vehicle is the first system on this link that says it is an autopilot.
            if msg.get_type() == "HEARTBEAT" and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                st.sysid = sysid
            else:
                return
        if sysid != st.sysid:
            return  # another system on the same port (a GCS, a stranger): not our vehicle
        st.handle(msg)

    def _target(self, name: str) -> tuple[int, int]:
        return self.state[name].sysid or 1, 1

    def _command(self, name: str, link: str, command: int, *params: float) -> None:
        full = tuple(params) + (0.0,) * (7 - len(params))
        self._pending.append(_Pending(name, link, command, full))

    def _send_pending(self, now: float) -> None:
        """(Re)send unacknowledged commands every 0.5 s of vehicle time (deterministic in
        lockstep, where wall time is meaningless)."""
        for p in self._pending:
            if now - p.sent_at < 0.5:
                continue
            if p.tries >= COMMAND_TRIES:
                raise MissionError(f"{p.link}: {p.name} was not accepted after {p.tries} tries")
            sysid, compid = self._target(p.link)
            self.links[p.link].send(
                mavlink.MAVLink_command_long_message(sysid, compid, p.command, p.tries, *p.params)
            )
            p.sent_at, p.tries = now, p.tries + 1

    def _settle_acks(self) -> None:
        keep = []
        for p in self._pending:
            queue = self.state[p.link].acks.get(p.command)
            result = queue.pop(0) if queue else None
            if result is None:
                keep.append(p)
            elif result == TEMPORARILY_REJECTED:
                keep.append(p)  # e.g. OFFBOARD before the vehicle counts our stream: ask again
            elif result != ACCEPTED:
                raise MissionError(f"{p.link}: {p.name} refused with MAV_RESULT {result}")
        self._pending = keep

    # ---------------------------------------------------------------- the loop
    def connect(self) -> None:
        deadline = time.monotonic() + self.cfg.link.heartbeat_timeout
        while not all(s.sysid is not None for s in self.state.values()):
            if time.monotonic() > deadline:
                missing = [n for n, s in self.state.items() if s.sysid is None]
                raise MissionError(
                    f"no heartbeat from {', '.join(missing)} within "
                    f"{self.cfg.link.heartbeat_timeout:.0f} s on "
                    + ", ".join(self.links[n].url for n in missing)
                )
            self._pump(0.2)
        self.phase = "init"

    def run(self) -> int:
        try:
            self.connect()
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
        finally:
            self.close()
        return 0

    def _run_lockstep(self) -> None:
        idle_since = time.monotonic()
        while self.phase != "done":
            d, r = self.state["drone"], self.state["rover"]
            marker = d.marker_ms
            if (
                marker is not None
                and marker == r.marker_ms
                and (self._last_marker_ms is None or marker > self._last_marker_ms)
            ):
                self._last_marker_ms = marker
                self.tick(marker / 1e3, marker)
                idle_since = time.monotonic()
                continue
            if time.monotonic() - idle_since > max(5.0, self.cfg.link.heartbeat_timeout):
                self.stopped_reason = "the simulator stopped sending tick markers"
                break
            self._pump(0.05)

    def _stream_requests(self) -> list[tuple[str, int, float]]:
        """SET_MESSAGE_INTERVAL requests (link, message id, interval µs; -1 stops a stream).

        The loop needs the drone's attitude and both positions at the control rate; the rover's
        heading only for the log; the attitude quaternion and target it never reads, so they are
        stopped (PX4 streams per link, so a ground station elsewhere keeps its own)."""
        tick = 1e6 / self.cfg.control_hz
        m = mavlink
        return [
            ("drone", m.MAVLINK_MSG_ID_ATTITUDE, tick),
            ("drone", m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, tick),
            ("drone", m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, -1),
            ("drone", m.MAVLINK_MSG_ID_ATTITUDE_TARGET, -1),
            ("rover", m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, tick),
            ("rover", m.MAVLINK_MSG_ID_ATTITUDE, max(tick, 1e5)),
        ]

    def _fresh_telemetry(self) -> bool:
        """Both vehicles heard within `telemetry_timeout` wall seconds (always, in lockstep,
        where the simulator waits for us)."""
        if self.lockstep:
            return True
        limit = self.cfg.link.telemetry_timeout
        return all(link.heard_ago() <= limit for link in self.links.values())

    def _run_realtime(self) -> None:
        period = 1.0 / self.cfg.control_hz
        next_t = time.monotonic()
        silence = self.cfg.link.silence_timeout
        while self.phase != "done":
            for name, link in self.links.items():
                if link.heard_ago() > silence:
                    raise MissionError(
                        f"{name}: no telemetry for {silence:g} s on {link.url}: vehicle lost"
                    )
            self._pump(max(0.0, next_t - time.monotonic()))
            if time.monotonic() >= next_t:
                next_t += period
                t = self.state["drone"].time_s
                self.tick(t, None)

    def tick(self, t: float, tick_ms: int | None) -> None:
        """One control tick at vehicle time t; sends commands then one setpoint per vehicle."""
        self._pump(0.0)  # everything already delivered belongs to this tick
        cfg = self.cfg
        if cfg.mission_stop_at is not None and t >= cfg.mission_stop_at:
            self.phase, self.stopped_reason = "done", f"mission_stop_at {cfg.mission_stop_at} s"
            return
        if t >= cfg.duration:
            self.phase, self.stopped_reason = "done", "end of scenario"
            return
        self._settle_acks()
        drone, rover = self.state["drone"], self.state["rover"]
        for sample in rover.take_samples():
            self.estimator.update(sample.t, _w(sample.force_ned))

        if self.phase == "init":
            self._command("arm rover", "rover", MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            self._command("arm drone", "drone", MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            self._command(
                "AUTO.LOITER",
                "drone",
                MAV_CMD_DO_SET_MODE,
                MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                PX4_MAIN_AUTO,
                PX4_SUB_LOITER,
            )
            for link, msg_id, interval_us in self._stream_requests():
                self._command(
                    f"interval {msg_id}", link, MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us
                )
            sysid, compid = self._target("drone")
            self.links["drone"].send(
                mavlink.MAVLink_param_request_read_message(sysid, compid, b"MPC_THR_HOVER", -1)
            )
            self.phase, self._phase_t0 = "prestream", t
        elif self.phase == "prestream":
            if "MPC_THR_HOVER" not in drone.params:
                if int(round((t - self._phase_t0) * cfg.control_hz)) % 25 == 0:
                    sysid, compid = self._target("drone")
                    self.links["drone"].send(
                        mavlink.MAVLink_param_request_read_message(
                            sysid, compid, b"MPC_THR_HOVER", -1
                        )
                    )
            if (
                t - self._phase_t0 >= cfg.prestream
                and not self._pending
                and "MPC_THR_HOVER" in drone.params
            ):
                for link in ("drone", "rover"):
                    self._command(
                        "OFFBOARD",
                        link,
                        MAV_CMD_DO_SET_MODE,
                        MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                        PX4_MAIN_OFFBOARD,
                    )
                self.phase = "offboard"
        elif self.phase == "offboard" and not self._pending:
            self.phase, self._path_t0 = "fly", t

        self._send_pending(t)
        self._send_setpoints(t, tick_ms, drone, rover)
        self.ticks += 1

    def _send_setpoints(self, t: float, tick_ms, drone: VehicleState, rover: VehicleState) -> None:
        cfg = self.cfg
        boot_ms = int(round(t * 1e3)) if tick_ms is None else tick_ms
        dt = 1.0 / cfg.control_hz
        force, force_rate = self.estimator.estimate(t)
        drone_pos, drone_vel = _w(drone.pos_ned), _w(drone.vel_ned)
        rover_pos, rover_vel = _w(rover.pos_ned), _w(rover.vel_ned)
        roll, pitch, yaw = _paper_attitude(drone)
        rover_yaw = _paper_attitude(rover)[2]

        flying = self.phase == "fly"
        if flying and np.all(np.isfinite(rover_pos)):
            point = desired(cfg.path, t - self._path_t0 - cfg.path.start_delay)
            ref_vel = reference_velocity(cfg.path, point, rover_pos)
        else:
            point, ref_vel = None, np.zeros(2)
        ref_acc = (ref_vel - self._last_ref_vel) / dt
        self._last_ref_vel = ref_vel

        inputs = ControlInputs(
            t=t,
            force=force,
            force_rate=force_rate,
            drone_pos=drone_pos,
            drone_vel=drone_vel,
            drone_yaw=yaw,
            rover_pos=rover_pos,
            rover_vel=rover_vel,
            rover_ref_vel=np.array([ref_vel[0], ref_vel[1], 0.0]),
            rover_ref_acc=np.array([ref_acc[0], ref_acc[1], 0.0]),
            drone_attitude=np.array([roll, pitch, yaw]) if math.isfinite(yaw) else None,
        )
        hover = drone.params.get("MPC_THR_HOVER", math.nan)
        max_thrust = cfg.drone_mass * cfg.gravity / hover if hover > 0 else math.nan
        # The force loop runs from the first tick its inputs are all there, not only once the
        # path has started: a drone whose OFFBOARD is accepted before the rover's must already get
        # the tether-holding attitude and thrust, not a level hover that lets it sink.
        fresh = self._fresh_telemetry()
        ready = (
            self.phase != "init"
            and self.estimator.ready
            and math.isfinite(max_thrust)
            and np.all(np.isfinite(drone_pos))
            and np.all(np.isfinite(drone_vel))
            and math.isfinite(yaw)
            and fresh
        )
        cmd = self.controller.step(inputs, dt) if ready else None
        if cmd is None and self._last_cmd is not None and not fresh:
            cmd = self._last_cmd  # blind for a moment: keep the last command, do not guess
        self._last_cmd = cmd
        if cmd is None:
            # Before OFFBOARD the setpoint is only streamed (the drone is in LOITER): level, its
            # own heading, hover thrust.
            att = (0.0, 0.0, yaw if math.isfinite(yaw) else 0.0)
            yaw_rate = None
            thrust = hover if math.isfinite(hover) else 0.5
        else:
            att = (cmd.roll, cmd.pitch, cmd.yaw if cmd.yaw is not None else yaw)
            yaw_rate = cmd.yaw_rate
            thrust = min(1.0, max(0.0, cmd.thrust_force / max_thrust))
        self.links["drone"].send(
            setpoints.attitude_target(boot_ms, self._target("drone"), att, thrust, yaw_rate)
        )
        self.links["rover"].send(
            setpoints.rover_velocity_target(boot_ms, self._target("rover"), ref_vel)
        )
        self._log(t, drone, rover, inputs, cmd, att, yaw_rate, thrust, point, ref_vel, rover_yaw)

    def _log(self, t, drone, rover, inputs, cmd, att, yaw_rate, thrust, point, ref_vel, rover_yaw):
        if self._csv is None:
            return
        lc = rover.last_sample
        lc_w = _w(lc.force_ned) if lc is not None else np.full(3, np.nan)
        f, fr = inputs.force, inputs.force_rate
        roll_pitch = inputs.drone_attitude if inputs.drone_attitude is not None else (None, None)
        tension = float(np.linalg.norm(f))
        angle = math.atan2(-f[2], math.hypot(f[0], f[1])) if tension > 0 else math.nan
        wind = cmd.wind_estimate if cmd is not None and cmd.wind_estimate is not None else None
        w = wind if wind is not None else (None, None, None)
        row = {
            "t": t,
            "drone_mode": drone.mode,
            "armed": drone.armed,
            "rover_x": inputs.rover_pos[0],
            "rover_y": inputs.rover_pos[1],
            "rover_z": inputs.rover_pos[2],
            "rover_vx": inputs.rover_vel[0],
            "rover_vy": inputs.rover_vel[1],
            "rover_vz": inputs.rover_vel[2],
            "rover_yaw": rover_yaw,
            "drone_x": inputs.drone_pos[0],
            "drone_y": inputs.drone_pos[1],
            "drone_z": inputs.drone_pos[2],
            "drone_vx": inputs.drone_vel[0],
            "drone_vy": inputs.drone_vel[1],
            "drone_vz": inputs.drone_vel[2],
            "drone_roll": roll_pitch[0],
            "drone_pitch": roll_pitch[1],
            "drone_yaw": inputs.drone_yaw,
            "loadcell_x": lc_w[0],
            "loadcell_y": lc_w[1],
            "loadcell_z": lc_w[2],
            "fm_x": f[0],
            "fm_y": f[1],
            "fm_z": f[2],
            "fm_rate_x": fr[0],
            "fm_rate_y": fr[1],
            "fm_rate_z": fr[2],
            "tension": tension,
            "tether_angle": angle,
            "in1_pitch": cmd.in1_pitch if cmd else None,
            "in2_pitch": cmd.in2_pitch if cmd else None,
            "in1_yaw": cmd.in1_yaw if cmd else None,
            "in2_yaw": cmd.in2_yaw if cmd else None,
            "theta_f": cmd.theta_f if cmd else None,
            "psi_f": cmd.psi_f if cmd else None,
            "yaw_rate_d": yaw_rate,
            "roll_d": att[0],
            "pitch_d": att[1],
            "yaw_d": att[2],
            "thrust": thrust,
            "wind_est_x": w[0],
            "wind_est_y": w[1],
            "wind_est_z": w[2],
            "rover_goal_x": point.pos[0] if point is not None else None,
            "rover_goal_y": point.pos[1] if point is not None else None,
            "rover_cmd_vx": ref_vel[0],
            "rover_cmd_vy": ref_vel[1],
        }
        self._csv.write(row)
        if self._explain is not None:
            expl = cmd.explanation if cmd is not None and cmd.explanation else {}
            self._explain.write({"t": t, "pitch": expl.get("pitch"), "yaw": expl.get("yaw")})

    def close(self) -> None:
        for link in self.links.values():
            link.close()
        for f in (self._csv, self._explain, self._tlog):
            if f is not None:
                f.close()
        if self.stopped_reason:
            print(f"mission: stopped: {self.stopped_reason}", file=sys.stderr)
