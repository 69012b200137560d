"""The ground-side offboard client: connect, take control as PX4 requires, fly the force loop.

It knows the vehicles only through MAVLink (PX4's offboard interface and a rover that streams its
load cell as DEBUG_VECT "TETHER"), so it can fly PX4 SITL or a real vehicle unchanged. Its parts,
one job each: ``tetherkite.mission.vehicles`` (links, who is who, PX4's take-control sequence
with its commands and retries), ``tetherkite.mission.control_step`` (the force loop: telemetry in,
setpoints out), ``tetherkite.mission.setpoints`` (the MAVLink setpoint messages) and
``tetherkite.mission.runlog`` (the records).

Ticks: in lockstep a tick runs when the SYSTEM_TIME markers of both vehicles for the same
time_boot_ms are in (docs/interfaces.md), and every setpoint carries that time_boot_ms; in real
time a tick runs on the client's own clock at `control_hz`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

from tetherkite.common.signing import parse_signing_key
from tetherkite.common.transport import UDP
from tetherkite.mission import setpoints
from tetherkite.mission.config import MissionConfig
from tetherkite.mission.control_step import ControlStep
from tetherkite.mission.errors import MissionError
from tetherkite.mission.link import TlogWriter
from tetherkite.mission.runlog import RunLog
from tetherkite.mission.vehicles import TakeControl, Vehicles

__all__ = ["MissionError", "OffboardMission"]


class OffboardMission:
    """One flight of the scenario's mission against the two vehicles."""

    def __init__(
        self,
        cfg: MissionConfig,
        lockstep: bool = False,
        log_dir: Path | None = None,
        network=UDP,
    ):
        self.cfg = cfg
        self.lockstep = lockstep
        # links first: a port that cannot be bound fails before any file is written
        self.vehicles = Vehicles(cfg, parse_signing_key(cfg.link.signing_key), network)
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self._tlog: TlogWriter | None = None
        self._log: RunLog | None = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            self._tlog = TlogWriter(self.log_dir / "telemetry.tlog")
            self._log = RunLog(self.log_dir)
            for link in self.vehicles.links.values():
                link.tlog = self._tlog
        self.control = TakeControl(cfg, self.vehicles)
        self.step = ControlStep(cfg)
        self._last_marker_ms: int | None = None
        self.ticks = 0
        self.stopped_reason = ""

    def stop(self, reason: str) -> None:
        """End the flight at the next tick (a signal, the end of the scenario)."""
        self.control.phase, self.stopped_reason = "done", reason

    @property
    def phase(self) -> str:
        return self.control.phase

    def run(self, on_connected: Callable[[], None] | None = None) -> int:
        """Wait for both vehicles, call ``on_connected``, fly until done; 0, or MissionError."""
        try:
            self.vehicles.wait_for_heartbeats(self.cfg.link.heartbeat_timeout)
            if on_connected is not None:
                on_connected()
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
        finally:
            self.close()
        return 0

    def lockstep_tick(self) -> bool:
        """Run the next lockstep tick if both vehicles' markers for it are in; True if it ran.

        The driver of a run in one process (tetherkite.app.run.inprocess) calls this (after
        ``vehicles.pump(0.0)``) once the simulator has sent a tick."""
        state = self.vehicles.state
        marker = state["drone"].marker_ms
        if (
            marker is not None
            and marker == state["rover"].marker_ms
            and (self._last_marker_ms is None or marker > self._last_marker_ms)
        ):
            self._last_marker_ms = marker
            self.tick(marker / 1e3, marker)
            return True
        return False

    def _run_lockstep(self) -> None:
        idle_since = time.monotonic()
        while self.phase != "done":
            if self.lockstep_tick():
                idle_since = time.monotonic()
                continue
            if time.monotonic() - idle_since > max(5.0, self.cfg.link.heartbeat_timeout):
                self.stopped_reason = "the simulator stopped sending tick markers"
                break
            self.vehicles.pump(0.05)

    def _fresh_telemetry(self) -> bool:
        """Both vehicles heard within `telemetry_timeout` wall seconds (always, in lockstep,
        where the simulator waits for us)."""
        if self.lockstep:
            return True
        limit = self.cfg.link.telemetry_timeout
        return all(link.heard_ago() <= limit for link in self.vehicles.links.values())

    def _run_realtime(self) -> None:
        period = 1.0 / self.cfg.control_hz
        next_t = time.monotonic()
        silence = self.cfg.link.silence_timeout
        while self.phase != "done":
            for name, link in self.vehicles.links.items():
                if link.heard_ago() > silence:
                    raise MissionError(
                        f"{name}: no telemetry for {silence:g} s on {link.url}: vehicle lost"
                    )
            self.vehicles.pump(max(0.0, next_t - time.monotonic()))
            if time.monotonic() >= next_t:
                next_t += period
                self.tick(self.vehicles.state["drone"].time_s, None)

    def tick(self, t: float, tick_ms: int | None) -> None:
        """One control tick at vehicle time t; sends commands then one setpoint per vehicle."""
        self.vehicles.pump(0.0)  # everything already delivered belongs to this tick
        cfg = self.cfg
        if cfg.mission_stop_at is not None and t >= cfg.mission_stop_at:
            self.stop(f"mission_stop_at {cfg.mission_stop_at} s")
            return
        if t >= cfg.duration:
            self.stop("end of scenario")
            return
        drone, rover = self.vehicles.state["drone"], self.vehicles.state["rover"]
        self.control.advance(t)
        self.step.absorb(rover.take_samples())
        self.control.send_commands(t)

        path_t0 = self.control.path_t0 if self.phase == "fly" else None
        out = self.step.step(
            t,
            drone,
            rover,
            started=self.phase != "init",
            path_t=None if path_t0 is None else t - path_t0,
            fresh=self._fresh_telemetry(),
            winch=self.vehicles.winch,
        )
        boot_ms = int(round(t * 1e3)) if tick_ms is None else tick_ms
        v = self.vehicles
        v.send(
            "drone",
            setpoints.attitude_target(
                boot_ms, v.target("drone"), out.attitude, out.thrust, out.yaw_rate
            ),
        )
        v.send("rover", setpoints.rover_velocity_target(boot_ms, v.target("rover"), out.ref_vel))
        if self._log is not None:
            self._log.write(t, drone, rover, out)
        self.ticks += 1

    def close(self) -> None:
        try:
            self.vehicles.close()
        finally:
            # the run log's buffered rows are written out whatever the links did on closing
            for f in (self._log, self._tlog):
                if f is not None:
                    f.close()
        if self.stopped_reason:
            print(f"mission: stopped: {self.stopped_reason}", file=sys.stderr)
