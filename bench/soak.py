"""Soak benchmark: the real-time simulator and the ground client left flying, with a ground station
attached, watched for growth and drift (issue 16: "Hours, not minutes").

Three parties on free loopback ports: ``tetherkite sim`` (real time) on a copy of paper-fuzzy
whose ``duration`` outlasts the soak (the rover reaches its goal, the drone then holds its
equilibrium on the tether for as long as the run lasts), ``tetherkite mission`` flying it (logs
written to a temporary folder, as a user's would be), and a scripted pymavlink ground station on
the drone's GCS port that every ~10 s asks for the whole parameter list (PARAM_REQUEST_LIST) and
changes message intervals (SET_MESSAGE_INTERVAL: ATTITUDE between 50 and 10 Hz, SYSTEM_TIME at
2 Hz), and every 0.1 s sends TIMESYNC.

Sampled every minute (every 10 s below 2 minutes): the RSS of both processes (psutil), the p99
input latency (the TIMESYNC round trip: the ground station's datagram is read in the sim's
``select`` between physics steps and answered at once — the path a setpoint takes, which is
then used by the next physics step, at most one step later), messages lost on the GCS link
(MAVLink sequence gaps), PARAM_VALUEs missing from the answers, and the wall drift (sim time in
SYSTEM_TIME.time_boot_ms against the ground station's monotonic clock, change since the first
sample). At the end the sim's own account (its stop lines): lockstep timeouts (0 in real time),
invalid setpoints, bad datagrams, schedule rebases and its wall drift.

    python bench/soak.py [--minutes N]

Last line: JSON {"minutes", "rss_growth_mb_per_hour_sim", "rss_growth_mb_per_hour_mission",
"p99_latency_ms_first", "p99_latency_ms_last", "wall_drift_ms", "reconnect_first_message_s",
"reconnect_params_whole"}; growth is the least-squares slope of RSS [MiB] over time after the first
sample interval, in MiB per hour. At the end the ground station is closed and a new one binds
its port (a GCS restarted after hours): it must be served as at the start (the drone's first
message, the whole parameter list).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
import numpy as np  # noqa: E402
import psutil  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from tetherkite.app.run.command import free_udp_ports  # noqa: E402
from tetherkite.app.scenario import scenario_path  # noqa: E402

PY = [sys.executable, "-m", "tetherkite"]
MIB = 1024.0 * 1024.0


def long_scenario(folder: Path, seconds: float) -> Path:
    """paper-fuzzy with ``duration`` = ``seconds`` (the mission flies until then)."""
    text = Path(str(scenario_path("paper-fuzzy"))).read_text()
    text, n = re.subn(r"(?m)^duration\s*=.*$", f"duration = {seconds:.1f}", text)
    if n != 1:
        raise SystemExit("soak: paper-fuzzy.toml has no single 'duration =' line to lengthen")
    path = folder / "soak-paper-fuzzy.toml"
    path.write_text(text)
    return path


class GroundStation(threading.Thread):
    """A pymavlink ground station on ``port`` (the sim's drone GCS link sends there)."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
        )
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.rtt_ms: list[float] = []  # since the last take()
        self.offsets: list[float] = []  # wall - sim [s] per SYSTEM_TIME, since the last take()
        self.params_seen = 0
        self.params_asked = 0
        self.param_count = 0
        self.received = 0
        self.param_total_seen = 0
        self.param_total_asked = 0

    def _send(self, msg) -> None:
        try:
            self.conn.mav.send(msg)
        except OSError:
            pass  # nobody has spoken yet: udpin has no address to answer

    def _script(self, k: int) -> None:
        """Every 0.1 s: TIMESYNC; every 1 s: HEARTBEAT; every 10 s: parameters and intervals."""
        self._send(mavlink2.MAVLink_timesync_message(0, time.monotonic_ns()))
        if k % 10 == 0:
            self._send(
                mavlink2.MAVLink_heartbeat_message(
                    mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                )
            )
        if k % 100 == 5:
            with self.lock:
                self.param_total_asked += self.param_count or 0
                self.param_total_seen += self.params_seen
                self.params_seen = 0
            self._send(mavlink2.MAVLink_param_request_list_message(1, 1))
            hz = 50.0 if (k // 100) % 2 else 10.0
            for msg_id, rate in ((mavlink2.MAVLINK_MSG_ID_ATTITUDE, hz), (2, 2.0)):
                self._send(
                    mavlink2.MAVLink_command_long_message(
                        1, 1, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                        msg_id, 1e6 / rate, 0, 0, 0, 0, 0,
                    )
                )  # fmt: skip

    def run(self) -> None:
        k, next_script = 0, time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_script:
                self._script(k)
                k += 1
                next_script += 0.1
            msg = self.conn.recv_match(blocking=True, timeout=max(0.0, next_script - now))
            while msg is not None:
                self._handle(msg)
                msg = self.conn.recv_match(blocking=False)

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() != 1:
            return
        with self.lock:
            self.received += 1
            if kind == "TIMESYNC" and msg.tc1 != 0:
                self.rtt_ms.append((time.monotonic_ns() - msg.ts1) / 1e6)
            elif kind == "SYSTEM_TIME":
                self.offsets.append(time.monotonic() - msg.time_boot_ms / 1e3)
            elif kind == "PARAM_VALUE":
                self.params_seen += 1
                self.param_count = int(msg.param_count)

    def take(self) -> tuple[list[float], list[float]]:
        with self.lock:
            out = self.rtt_ms, self.offsets
            self.rtt_ms, self.offsets = [], []
        return out

    def lost(self) -> int:
        """Messages lost on the link (pymavlink's count of sequence gaps, all senders)."""
        return int(self.conn.mav_loss)


def reconnect_check(gs: GroundStation, port: int, out, wait_s: float = 15.0) -> dict:
    """The ground station goes away and a new one binds the same port (a GCS restarted after the
    soak): seconds until the drone's first message reaches it, and whether its first parameter
    list comes back whole, as at the start."""
    gs.stop.set()
    gs.join(5.0)
    gs.conn.close()
    t0 = time.monotonic()
    fresh = GroundStation(port)
    fresh.start()
    first = math.nan
    deadline = t0 + wait_s
    while time.monotonic() < deadline:
        with fresh.lock:
            if math.isnan(first) and fresh.received:
                first = time.monotonic() - t0
            whole = fresh.param_count > 0 and fresh.params_seen >= fresh.param_count
        if whole:
            break
        time.sleep(0.05)
    with fresh.lock:
        params = f"{fresh.params_seen}/{fresh.param_count}"
        whole = fresh.param_count > 0 and fresh.params_seen >= fresh.param_count
    rtt, _ = fresh.take()
    fresh.stop.set()
    fresh.join(5.0)
    fresh.conn.close()
    print(
        f"reconnect: a new ground station on port {port}: first message after {first:.3f} s, "
        f"parameters {params} in {time.monotonic() - t0:.2f} s, "
        f"TIMESYNC p99 {float(np.percentile(rtt, 99)) if rtt else math.nan:.2f} ms",
        file=out,
        flush=True,
    )
    return {"reconnect_first_message_s": round(first, 3), "reconnect_params_whole": whole}


def rss_mib(proc: psutil.Process) -> float:
    try:
        return proc.memory_info().rss / MIB
    except psutil.Error:
        return float("nan")


def slope_per_hour(t_s: list[float], y: list[float]) -> float:
    """Least-squares slope of y over t [s], per hour; NaN with fewer than two points."""
    t, v = np.asarray(t_s, float), np.asarray(y, float)
    ok = np.isfinite(v)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(t[ok], v[ok], 1)[0] * 3600.0)


def stop_lines(text: str) -> dict[str, float]:
    """The sim's stop lines (tetherkite.app.sim_cli) as numbers."""
    out = {}
    for key, pattern in {
        "lockstep_timeouts": r"lockstep timeouts (\d+)",
        "invalid_setpoints": r"invalid setpoints (\d+)",
        "bad_datagrams": r"bad datagrams (\d+)",
        "rebases": r"rebased (\d+) times",
        "sim_wall_drift_ms": r"wall drift (-?[\d.]+) ms",
    }.items():
        m = re.search(pattern, text)
        out[key] = float(m.group(1)) if m else float("nan")
    return out


def soak(minutes: float, out=sys.stdout) -> dict:
    every = 60.0 if minutes >= 2 else 10.0
    total = minutes * 60.0
    work = Path(tempfile.mkdtemp(prefix="tetherkite-soak-"))
    scen = long_scenario(work, total + 600.0)
    drone, gcs, rover = free_udp_ports(3)
    gs = GroundStation(gcs)
    sim_out = open(work / "sim.out", "w")  # noqa: SIM115 - closed below
    sim = subprocess.Popen(
        PY + ["sim", str(scen), "--drone-ports", f"{drone},{gcs}", "--rover-ports", f"{rover},0"],
        stdout=sim_out, stderr=subprocess.STDOUT,
    )  # fmt: skip
    mission = subprocess.Popen(
        PY + ["mission", str(scen), "--log-dir", str(work / "logs")]
        + ["--drone", f"udpin:127.0.0.1:{drone}", "--rover", f"udpin:127.0.0.1:{rover}"],
        stdout=subprocess.DEVNULL, stderr=open(work / "mission.err", "w"),
    )  # fmt: skip
    procs = {"sim": psutil.Process(sim.pid), "mission": psutil.Process(mission.pid)}
    gs.start()
    rows: list[dict] = []
    first_offset = None
    start = time.monotonic()
    print(
        f"soak: {minutes:g} min, sample every {every:g} s, folder {work} "
        f"(other processes on this machine share the CPU)",
        file=out,
        flush=True,
    )
    header = (
        f"{'t [s]':>7} {'sim RSS':>8} {'mis RSS':>8} {'p99 ms':>7} {'max ms':>7} "
        f"{'lost':>5} {'params':>9} {'msgs':>7} {'drift ms':>9}"
    )
    print(header, file=out, flush=True)
    try:
        for i in range(1, int(round(total / every)) + 1):
            time.sleep(max(0.0, start + i * every - time.monotonic()))
            if sim.poll() is not None or mission.poll() is not None:
                raise SystemExit(f"soak: a process ended early (see {work})")
            rtt, offsets = gs.take()
            if first_offset is None and offsets:
                first_offset = float(np.median(offsets))
            drift = (
                1e3 * (float(np.median(offsets)) - first_offset)
                if offsets and first_offset is not None
                else float("nan")
            )
            with gs.lock:
                params = f"{gs.param_total_seen}/{gs.param_total_asked}"
                msgs = gs.received
            row = {
                "t": time.monotonic() - start,
                "rss_sim": rss_mib(procs["sim"]),
                "rss_mission": rss_mib(procs["mission"]),
                "p99": float(np.percentile(rtt, 99)) if rtt else float("nan"),
                "max": max(rtt) if rtt else float("nan"),
                "lost": gs.lost(),
                "drift_ms": drift,
            }
            rows.append(row)
            print(
                f"{row['t']:7.0f} {row['rss_sim']:8.2f} {row['rss_mission']:8.2f} "
                f"{row['p99']:7.2f} {row['max']:7.2f} {row['lost']:5d} {params:>9} {msgs:7d} "
                f"{row['drift_ms']:9.2f}",
                file=out,
                flush=True,
            )
        reconnect = reconnect_check(gs, gcs, out)
    finally:
        gs.stop.set()
        for p in (mission, sim):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in (mission, sim):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
        sim_out.close()
    account = stop_lines((work / "sim.out").read_text())
    print(
        "sim at stop: "
        + ", ".join(f"{k} {v:g}" for k, v in account.items())
        + f" (RSS in MiB; log folder {work})",
        file=out,
        flush=True,
    )
    later = rows[1:] if len(rows) > 2 else rows
    result = {
        "minutes": minutes,
        "rss_growth_mb_per_hour_sim": round(
            slope_per_hour([r["t"] for r in later], [r["rss_sim"] for r in later]), 3
        ),
        "rss_growth_mb_per_hour_mission": round(
            slope_per_hour([r["t"] for r in later], [r["rss_mission"] for r in later]), 3
        ),
        "p99_latency_ms_first": round(rows[0]["p99"], 3) if rows else None,
        "p99_latency_ms_last": round(rows[-1]["p99"], 3) if rows else None,
        "wall_drift_ms": round(rows[-1]["drift_ms"], 3) if rows else None,
        **reconnect,
    }
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--minutes", type=float, default=10.0, help="how long to fly (default 10)")
    args = p.parse_args(argv)
    if not args.minutes > 0:
        raise SystemExit(f"--minutes: expected > 0, got {args.minutes}")
    print(json.dumps(soak(args.minutes)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
