"""Closed loop through the impairment proxy (issue 7, "must show").

Each run is the real thing: `tetherkite sim` and `tetherkite mission` as two processes, joined
through two `UdpProxy` relays (drone link, rover link) on loopback. Judged on the simulator's
truth (truth.npz) with `tetherkite.app.run.criteria`.

The lossy runs are real time: only there does the proxy's delay reach the loop (in lockstep the
sim waits for the setpoint, so delay costs wall time, not sim time). Real time costs its duration
in wall time, so they fly a shortened paper scenario (`_short_realtime`); the full 40 s figures
are in docs/faults.md. The kill, restart and signing runs use lockstep, whose sim time does not
depend on how loaded the machine is.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.scenarios import scenario_variant
from tetherkite.app.proxy import Impairment, UdpProxy
from tetherkite.app.run import criteria
from tetherkite.app.run.command import free_udp_ports
from tetherkite.app.scenario import load_scenario

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]

LOOP = "127.0.0.1"
OFFBOARD = 6  # PX4 main mode


class SimClock(threading.Thread):
    """Listens where the sim sends its drone's ground-station stream and maps wall time to sim
    time from every time_boot_ms it hears (ATTITUDE at 50 Hz): the kill's moment in sim time."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOP, port))
        self.sock.settimeout(0.2)
        self.samples: list[tuple[float, float]] = []  # (monotonic wall, sim s)
        self.stop = threading.Event()
        self.mav = mavlink2.MAVLink(None)
        self.mav.robust_parsing = True

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                continue
            wall = time.monotonic()
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == "ATTITUDE":
                    self.samples.append((wall, m.time_boot_ms / 1000.0))

    def sim_time_at(self, wall: float) -> float:
        """The latest sim time heard at or before `wall` (a lower bound on the sim's clock)."""
        heard = [t for w, t in self.samples if w <= wall]
        return max(heard) if heard else float("nan")

    def close(self) -> None:
        self.stop.set()
        self.join(2)
        self.sock.close()


def fly(
    scenario_file: Path,
    run_dir: Path,
    impairment: Impairment,
    seed: int = 1,
    kill_mission_at: float | None = None,
    key: str | None = None,
    lockstep: bool = False,
    restart: bool = False,
) -> dict:
    """Run sim + mission through the proxies; SIGKILL the mission once the sim reports
    `kill_mission_at` s, and with `restart` start a new mission at once (logs in restart/).
    Returns exit codes, proxy counters, truth and the kill time."""
    run_dir.mkdir(parents=True, exist_ok=True)
    client_drone, client_rover, gcs_drone, gcs_rover = free_udp_ports(4)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    py = [sys.executable, "-m", "tetherkite"]
    signing = ["--signing-key", key] if key else []
    signing += ["--lockstep"] if lockstep else []
    # in real time `tetherkite sim` runs until stopped unless told its end, as PX4 SITL does
    ends = [] if lockstep else ["--duration", str(load_scenario(scenario_file).duration)]
    clock = SimClock(gcs_drone)
    clock.start()
    with (
        UdpProxy((LOOP, 0), (LOOP, client_drone), impairment, seed=seed) as p_drone,
        UdpProxy((LOOP, 0), (LOOP, client_rover), impairment, seed=seed + 1) as p_rover,
        open(run_dir / "mission.out.txt", "w") as mission_out,
        open(run_dir / "sim.err.txt", "w") as sim_err,
    ):

        def start_mission(log_dir: Path) -> subprocess.Popen:
            log_dir.mkdir(exist_ok=True)
            return subprocess.Popen(
                py + ["mission", str(scenario_file), "--drone", f"udpin:{LOOP}:{client_drone}",
                      "--rover", f"udpin:{LOOP}:{client_rover}", "--log-dir", str(log_dir)]
                + signing,
                stdout=mission_out, stderr=subprocess.STDOUT, env=env,
            )  # fmt: skip

        mission = start_mission(run_dir)
        sim = subprocess.Popen(
            py + ["sim", str(scenario_file), "--progress", "--truth-out",
                  str(run_dir / "truth.npz"),
                  "--drone-ports", f"{p_drone.listen_address[1]},{gcs_drone}",
                  "--rover-ports", f"{p_rover.listen_address[1]},{gcs_rover}"] + signing + ends,
            stdout=subprocess.PIPE, stderr=sim_err, text=True, env=env,
        )  # fmt: skip
        killed_wall = None
        try:
            for line in sim.stdout:
                m = re.search(r"progress t=([0-9.]+)", line)
                if m and kill_mission_at is not None and killed_wall is None:
                    if float(m[1]) >= kill_mission_at:
                        mission.send_signal(signal.SIGKILL)
                        killed_wall = time.monotonic()
                        if restart:
                            mission.wait()
                            mission = start_mission(run_dir / "restart")
            sim_rc = sim.wait(timeout=30)
            try:
                mission_rc = mission.wait(timeout=10 if sim_rc == 0 else 1)
            except subprocess.TimeoutExpired:
                mission_rc = None  # still waiting for a sim that is gone
        finally:
            for proc in (sim, mission):
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
            clock.close()
        counters = {"drone": p_drone.snapshot(), "rover": p_rover.snapshot()}
    assert sim_rc == 0, (run_dir / "sim.err.txt").read_text()[-2000:]
    truth = criteria.load_truth(run_dir / "truth.npz")
    return {
        "sim_rc": sim_rc,
        "mission_rc": mission_rc,
        "counters": counters,
        "truth": truth,
        "killed_at": None if killed_wall is None else clock.sim_time_at(killed_wall),
    }


def figures(truth: dict, t_from: float, t_to: float | None = None) -> dict[str, float]:
    """Tension |F^m|, tether angle, height and ground contact over [t_from, t_to]."""
    t = truth["t"]
    w = (t >= t_from) & (t <= (t[-1] if t_to is None else t_to))
    tension = criteria.tension(truth)[w]
    angle = np.degrees(criteria.tether_angle(truth))[w]
    return {
        "tension_min": float(tension.min()),
        "tension_max": float(tension.max()),
        "angle_min": float(angle.min()),
        "angle_max": float(angle.max()),
        "height_min": float(truth["drone_pos"][w, 2].min()),
        "ground_contacts": int(np.count_nonzero(truth["drone_contact_ground"][w])),
    }


def offboard_since(truth: dict) -> float:
    """First time the drone is in OFFBOARD: in real time the sim does not wait for the client,
    so the drone, disarmed, sinks to the ground first and is flown up by the mission."""
    off = np.nonzero(np.asarray(truth["drone_mode"]).astype(int) == OFFBOARD)[0]
    assert off.size, "the drone never reached OFFBOARD"
    return float(truth["t"][off[0]])


TENSION_LIMIT = 12.0  # N: the paper-fuzzy scenario's own tension_max (3 x T_eq)
MIN_HEIGHT = 0.5  # m: the paper-fuzzy scenario's drone_min_height
SIGNING_KEY = "c3" * 32


def _achieved_loss(counters: dict) -> float:
    c = [counters[v][d] for v in ("drone", "rover") for d in ("forward", "reverse")]
    return sum(x["dropped"] for x in c) / max(1, sum(x["received"] for x in c))


def _report(name: str, r: dict, f: dict) -> None:
    print(f"\n{name}: achieved loss {100 * _achieved_loss(r['counters']):.1f} %, "
          + ", ".join(f"{k} {v:.3g}" for k, v in f.items()))  # fmt: skip


def _lockstep_variant(out: Path, name: str, duration: float, timeout: float) -> Path:
    return scenario_variant(
        out,
        name,
        {
            r"^duration = .*$": f"duration = {duration:g}",
            # a lost marker or setpoint costs the sim this long before it steps on without it
            r"^\[autopilot\]$": f"[autopilot]\nlockstep_timeout = {timeout:g}",
        },
    )


def _paper_criteria(scen: Path, truth: dict) -> dict:
    scenario = load_scenario(scen)
    return {c.name: c for c in criteria.evaluate(scenario, truth, None)}


def _short_realtime(out: Path, name: str) -> Path:
    """The paper scenario in real time, shortened for CI: 20 s with the goal at (-2, 2) instead
    of 40 s to (-5, 5), so the rover arrives and the settled window is reached in time. Same
    drone, tether, controller, gains and [expect] criteria as printed."""
    return scenario_variant(
        out,
        name,
        {r"^duration = .*$": "duration = 20.0", r"^goal = .*$": "goal = [-2.0, 2.0]"},
    )


def _assert_paper_criteria(scen: Path, r: dict, name: str) -> None:
    c = _paper_criteria(scen, r["truth"])
    f = figures(r["truth"], offboard_since(r["truth"]) + 1.0)
    _report(name, r, f)
    print({k: v.value for k, v in c.items()})
    assert r["sim_rc"] == 0 and r["mission_rc"] == 0
    for crit in c.values():
        assert crit.passed, crit


def test_paper_fuzzy_through_10pct_loss_and_20ms_jitter(tmp_path):
    """Real time, 10 % loss and 20 +- 10 ms each way on both links: every criterion of the
    paper scenario holds as printed (no bound relaxed)."""
    scen = _short_realtime(tmp_path, "lossy")
    r = fly(scen, tmp_path / "run", Impairment(loss_pct=10, delay_ms=20, jitter_ms=10))
    assert abs(_achieved_loss(r["counters"]) - 0.10) < 0.02
    _assert_paper_criteria(scen, r, "10 % loss, 20 +- 10 ms")


def test_30pct_loss_degrades_without_crash_or_overtension(tmp_path):
    """Real time, 30 % loss each way: both processes end cleanly, no ground contact, the worst
    tension under the scenario's 12 N limit (measured: see docs/faults.md)."""
    scen = _short_realtime(tmp_path, "lossier")
    r = fly(scen, tmp_path / "run", Impairment(loss_pct=30), seed=3)
    assert abs(_achieved_loss(r["counters"]) - 0.30) < 0.03
    assert r["sim_rc"] == 0 and r["mission_rc"] == 0
    f = figures(r["truth"], offboard_since(r["truth"]) + 1.0)
    _report("30 % loss", r, f)
    assert f["ground_contacts"] == 0 and f["height_min"] >= MIN_HEIGHT
    assert f["tension_max"] <= TENSION_LIMIT


def test_killed_signed_mission_hands_over_to_the_failsafe(tmp_path):
    """A signed client flies the paper scenario and is SIGKILLed at 6 s: the drone leaves
    OFFBOARD within COM_OF_LOSS_T + 0.2 s, descends, and meets the ground slower than 1 m/s;
    the tether's tension stays under the limit throughout."""
    scen = _lockstep_variant(tmp_path, "killed", 26.0, 0.5)
    r = fly(scen, tmp_path / "run", Impairment(), kill_mission_at=6.0, key=SIGNING_KEY,
            lockstep=True)  # fmt: skip
    truth, killed = r["truth"], r["killed_at"]
    assert killed is not None and np.isfinite(killed)
    t, mode = truth["t"], np.asarray(truth["drone_mode"]).astype(int)
    t_off = offboard_since(truth)
    flown = figures(truth, t_off + 1.0, killed)
    _report("signed, until the kill", r, flown)
    # the signed client really flew: airborne, on a taut tether, in OFFBOARD until the kill
    assert flown["ground_contacts"] == 0 and flown["height_min"] >= MIN_HEIGHT
    assert flown["tension_min"] > 1.0  # taut all the way
    assert np.all(mode[(t >= t_off + 1.0) & (t <= killed)] == OFFBOARD)
    left = np.nonzero((t > killed) & (mode != OFFBOARD))[0]
    assert left.size, "the drone stayed in OFFBOARD after the client died"
    delay = float(t[left[0]]) - killed
    com_of_loss_t = 1.0  # AutopilotParams default, the scenario does not change it
    after = figures(truth, killed)
    contact = np.nonzero(truth["drone_contact_ground"] & (t > killed))[0]
    assert contact.size, "the failsafe did not bring the drone down within the run"
    touchdown = float(np.abs(truth["drone_vel"][max(0, contact[0] - 2) : contact[0] + 1, 2]).max())
    print(f"killed at {killed:.2f} s, failsafe after {delay:.3f} s (mode {mode[left[0]]}), "
          f"touchdown at {t[contact[0]]:.2f} s, {touchdown:.2f} m/s, "
          f"tension max {max(flown['tension_max'], after['tension_max']):.2f} N")  # fmt: skip
    assert delay <= com_of_loss_t + 0.2
    assert touchdown <= 1.0
    assert max(flown["tension_max"], after["tension_max"]) <= TENSION_LIMIT


def test_restarted_mission_takes_control_again_without_restarting_the_sim(tmp_path):
    """The client is SIGKILLed at 6 s and a new one started at once, the sim running on: the
    new client re-arms, gets OFFBOARD again and flies the drone on the taut tether."""
    # The sim holds the tick the killed client left unanswered for lockstep_timeout wall
    # seconds, then flies on without a client at its full speed: 1 s of sim time later the
    # offboard failsafe lands the drone, ~10 s of sim time (a fraction of a wall second)
    # later it is down. So the new client's process must be up within the timeout (4 s was
    # missed once on a loaded CI machine), and the sim must wait for it again as soon as it
    # answers any tick (Lockstep.waiting_for: before, a client one tick behind a sim that no
    # longer waited stayed behind, and the drone landed); the flight after it is judged as
    # before.
    scen = _lockstep_variant(tmp_path, "restarted", 30.0, 15.0)
    r = fly(scen, tmp_path / "run", Impairment(), kill_mission_at=6.0, restart=True,
            lockstep=True)  # fmt: skip
    truth, killed = r["truth"], r["killed_at"]
    t, mode = truth["t"], np.asarray(truth["drone_mode"]).astype(int)
    t_off = offboard_since(truth)
    again = np.nonzero((t > killed) & (mode == OFFBOARD))[0]
    print(f"killed at {killed:.2f} s; modes after: {sorted(set(mode[t > killed].tolist()))}")
    assert again.size, "the restarted client never got OFFBOARD"
    f = figures(truth, t_off + 1.0)
    end = figures(truth, float(t[-1]) - 3.0)
    _report("restarted client", r, f)
    print("last 3 s:", end)
    assert r["mission_rc"] == 0
    assert f["ground_contacts"] == 0 and f["height_min"] >= MIN_HEIGHT
    assert f["tension_max"] <= TENSION_LIMIT
    assert 3.5 <= end["tension_min"] and end["tension_max"] <= 4.5


def test_signed_client_flies_the_paper_scenario(tmp_path):
    """Signing on at both ends (a shared key), lockstep: the paper scenario shortened as in
    `_short_realtime` (20 s, goal (-2, 2)), every one of its [expect] criteria as printed. The
    full 40 s signed run is in docs/faults.md."""
    scen = scenario_variant(
        tmp_path,
        "signed",
        {r"^duration = .*$": "duration = 20.0", r"^goal = .*$": "goal = [-2.0, 2.0]"},
    )
    r = fly(scen, tmp_path / "run", Impairment(), key=SIGNING_KEY, lockstep=True)
    c = _paper_criteria(scen, r["truth"])
    print({k: v.value for k, v in c.items()})
    assert r["mission_rc"] == 0
    for name, crit in c.items():
        assert crit.passed, (name, crit)
