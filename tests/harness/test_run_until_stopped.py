"""`tetherkite sim` in real time runs until stopped, as PX4 SITL does (issue 11): past its
scenario's `duration`, still sending heartbeats, until SIGTERM (exit 0); `--duration` ends it;
`--lockstep` keeps the scenario's end. The ground truth is recorded only with `--truth-out`.
Real processes, real UDP on free loopback ports."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.wait import wait_until
from tetherkite.app.run.command import free_udp_ports
from tetherkite.app.scenario import load_scenario
from tetherkite.common.endpoint import LOOPBACK, read_datagram, udp_socket

pytestmark = pytest.mark.slow

PY = [sys.executable, "-m", "tetherkite"]
STOPPED = re.compile(r"sim: stopped at t=([0-9.]+) s")


class Listener:
    """The drone's offboard destination port: decodes what the sim sends there and keeps the
    latest sim time (time_boot_ms of any message carrying it) and the heartbeats after it."""

    def __init__(self, port: int):
        self.sock = udp_socket(LOOPBACK, port)
        self.mav = mavlink2.MAVLink(None)
        self.boot_ms = 0
        self.heartbeats: list[tuple[int, object]] = []  # (boot ms seen before it, message)

    def drain(self) -> None:
        while (got := read_datagram(self.sock)) is not None:
            for msg in self.mav.parse_buffer(got[0]) or []:
                if msg.get_srcSystem() != 1:
                    continue
                if msg.get_type() == "HEARTBEAT":
                    self.heartbeats.append((self.boot_ms, msg))
                elif hasattr(msg, "time_boot_ms"):
                    self.boot_ms = max(self.boot_ms, int(msg.time_boot_ms))

    def close(self) -> None:
        self.sock.close()


def _start(args: list[str], out: Path, cwd: Path) -> tuple[subprocess.Popen, object]:
    log = open(out, "w")  # noqa: SIM115 - closed by _finish
    proc = subprocess.Popen(PY + args, stdout=log, stderr=subprocess.STDOUT, cwd=cwd, text=True)
    return proc, log


def _finish(proc: subprocess.Popen, log, timeout: float = 20.0) -> int | None:
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()


def _ports_args(drone: int, rover: int) -> list[str]:
    return ["--drone-ports", f"{drone},0", "--rover-ports", f"{rover},0"]


def test_real_time_runs_past_the_scenarios_duration_until_sigterm(tmp_path):
    """smoke's duration is 6 s: at 10 s of sim time the sim still runs and sends heartbeats."""
    assert load_scenario("smoke").duration < 10.0
    drone, rover = free_udp_ports(2)
    listener = Listener(drone)
    truth, out = tmp_path / "truth.npz", tmp_path / "sim.txt"
    proc, log = _start(["sim", "smoke", "--truth-out", str(truth), *_ports_args(drone, rover)],
                       out, tmp_path)  # fmt: skip
    try:

        def beating_after_10_s():
            listener.drain()
            assert proc.poll() is None, out.read_text()  # it must not have ended by itself
            return any(ms >= 10_000 for ms, _ in listener.heartbeats)

        wait_until(
            beating_after_10_s, 40.0, "a heartbeat after 10 s of sim time", context=out.read_text
        )
        proc.send_signal(signal.SIGTERM)
        rc = _finish(proc, log)
    finally:
        listener.close()
        if proc.poll() is None:
            _finish(proc, log, 0)
    text = out.read_text()
    assert rc == 0, text
    assert "sim: smoke, real time, until stopped" in text
    assert "Traceback" not in text
    stopped = float(STOPPED.search(text)[1])
    assert stopped >= 10.0
    assert f"sim: truth written to {truth}" in text  # asked for: recorded and written
    t = np.load(truth)["t"]
    assert t[-1] >= 10.0 and t[-1] <= stopped + 1e-9


def test_ground_start_without_truth_out_records_nothing_and_stops_on_sigterm(tmp_path):
    """The vehicle as PX4 SITL boots: disarmed on the ground; no truth kept (a sim left running
    must not grow), nothing written; SIGTERM ends it with exit 0."""
    drone, rover = free_udp_ports(2)
    listener = Listener(drone)
    out = tmp_path / "sim.txt"
    proc, log = _start(["sim", "ground-start", *_ports_args(drone, rover)], out, tmp_path)
    try:

        def two_seconds_of_heartbeats():
            listener.drain()
            assert proc.poll() is None, out.read_text()
            return any(ms >= 2_000 for ms, _ in listener.heartbeats)

        wait_until(two_seconds_of_heartbeats, 30.0, "heartbeats for 2 s", context=out.read_text)
        proc.send_signal(signal.SIGTERM)
        rc = _finish(proc, log)
    finally:
        listener.close()
        if proc.poll() is None:
            _finish(proc, log, 0)
    text = out.read_text()
    assert rc == 0, text
    assert "sim: ground-start, real time, until stopped" in text
    assert STOPPED.search(text) and "Traceback" not in text
    armed = [
        bool(m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED) for _, m in listener.heartbeats
    ]
    assert armed and not any(armed)  # landed and disarmed, as it booted
    assert "truth written" not in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim.txt"]


def test_real_time_with_duration_ends_by_itself(tmp_path):
    drone, rover = free_udp_ports(2)
    out = tmp_path / "sim.txt"
    proc, log = _start(["sim", "ground-start", "--duration", "3", *_ports_args(drone, rover)],
                       out, tmp_path)  # fmt: skip
    rc = _finish(proc, log, timeout=30.0)
    text = out.read_text()
    assert rc == 0, text
    assert "real time, 3 s" in text
    assert abs(float(STOPPED.search(text)[1]) - 3.0) < 0.01


def test_lockstep_ends_at_the_scenarios_duration(tmp_path):
    """In lockstep the client (tetherkite's own, as `tetherkite run` pairs them) flies the
    scenario's duration and the sim ends there, with no --duration."""
    drone, rover = free_udp_ports(2)
    duration = load_scenario("smoke").duration
    mission_out = tmp_path / "mission.txt"
    mission, mlog = _start(
        ["mission", "smoke", "--lockstep", "--drone", f"udpin:{LOOPBACK}:{drone}",
         "--rover", f"udpin:{LOOPBACK}:{rover}", "--log-dir", str(tmp_path / "logs")],
        mission_out, tmp_path,
    )  # fmt: skip
    out = tmp_path / "sim.txt"
    proc, log = _start(["sim", "smoke", "--lockstep", *_ports_args(drone, rover)], out, tmp_path)
    rc = _finish(proc, log, timeout=120.0)
    _finish(mission, mlog, timeout=20.0)
    text = out.read_text()
    assert rc == 0, text + mission_out.read_text()
    assert f"sim: smoke, lockstep, {duration:g} s" in text
    assert abs(float(STOPPED.search(text)[1]) - duration) < 0.03
