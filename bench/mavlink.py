"""Benchmark of the firmware's MAVLink edge.

1. Real time: p99 delay from a SET_ATTITUDE_TARGET datagram leaving a client process to the
   physics step that first uses it (target: one physics step + 1 ms). The client runs in its own
   process (no shared GIL) and stamps each setpoint's send time on CLOCK_MONOTONIC, which is
   system-wide on Linux; the setpoint's time_boot_ms carries a sequence number (PX4 ignores it).
2. Lockstep: wall cost per simulated second of the sim + a client answering every 50 Hz tick,
   against the bare World stepping alone; ratio = (lockstep - bare) / bare. The client waits
   on both links at once and answers the moment it holds both tick markers, so the figure is
   the simulator's cost (firmware, telemetry, sockets), not the client's.
3. Closed loop: CPU seconds (user + system, from the kernel's rusage of the child) of the
   `tetherkite sim --lockstep` process over the whole paper-fuzzy scenario (40 s of sim time,
   9,600 physics steps) flown by `tetherkite mission`, start-up included, and that run's wall
   time. Skipped with --no-closed-loop.
4. Signing: the cost of the signature check of a signed link (``VerifyingMAVLink
   .check_signature``, best of 5 batches of 2,000 SET_ATTITUDE_TARGET frames, so that other
   processes on the machine do not count; target a few microseconds, < 10 us), and of parsing a
   whole signed frame against an unsigned one.


    python bench/mavlink.py [--seconds S] [--sim-seconds S] [--no-closed-loop]

Last line: JSON {"p99_setpoint_latency_ms": ..., "lockstep_overhead_ratio": ...,
"check_signature_us": ..., "parse_signed_us": ..., "parse_unsigned_us": ...,
"closed_loop_sim_cpu_s": ..., "closed_loop_wall_s": ...}.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import select
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np


def _rt_client(port_q, result_q, n: int, rate: float):
    from tests.helpers.probe import Probe

    p = Probe()
    port_q.put(p.port)
    assert p.wait("HEARTBEAT", 10.0) is not None
    sent = {}
    q = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    next_t = time.monotonic()
    for seq in range(1, n + 1):
        next_t += 1.0 / rate
        while time.monotonic() < next_t:
            p.recv(max(0.0, next_t - time.monotonic()))
        sent[seq] = time.monotonic()
        p.attitude_target(q, 0.38, time_boot_ms=seq)
    p.recv(0.2)
    result_q.put(sent)
    p.close()


def _lockstep_client(port_q, ticks: int):
    from tests.helpers.probe import Probe

    drone, rover = Probe(), Probe()
    port_q.put((drone.port, rover.port))
    by_sock = {drone.sock: (1, drone), rover.sock: (2, rover)}
    marks = {1: -1, 2: -1}
    k = 0
    while k <= ticks:
        ready, _, _ = select.select(list(by_sock), [], [], 1.0)
        for sock in ready:
            sysid, probe = by_sock[sock]
            for m in probe.recv(0.0):
                if m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == 20 * k:
                    marks[sysid] = k
        if marks[1] == k and marks[2] == k:
            drone.attitude_target([1, 0, 0, 0], 0.38, time_boot_ms=20 * k)
            rover.position_target(x=1.0, y=0.0, time_boot_ms=20 * k)
            k += 1
    drone.close()
    rover.close()


def _sink_ports(n):
    from tests.helpers.probe import Probe

    return [Probe() for _ in range(n)]


def realtime_latency(seconds: float) -> dict:
    from tetherkite.harness.simulator import Simulator
    from tetherkite.sim.params import WorldParams

    ctx = mp.get_context("spawn")
    port_q, result_q = ctx.Queue(), ctx.Queue()
    n = int(seconds * 50)
    proc = ctx.Process(target=_rt_client, args=(port_q, result_q, n, 50.0))
    proc.start()
    port = port_q.get(timeout=30)
    sinks = _sink_ports(3)
    sim = Simulator(
        WorldParams(),
        drone_ports=(port, sinks[0].port),
        rover_ports=(sinks[1].port, sinks[2].port),
        trace_setpoints=True,
        record_truth=False,
    )
    sim.drone.request_arm(0.0, True, force=True)
    stop = threading.Event()
    th = threading.Thread(target=sim.run, kwargs=dict(stop=stop), daemon=True)
    th.start()
    sent = result_q.get(timeout=seconds + 60)
    stop.set()
    th.join(5)
    proc.join(10)
    used = {seq: t for seq, t in sim.trace}
    delays = np.array([used[s] - t for s, t in sent.items() if s in used]) * 1e3
    sim.close()
    for s in sinks:
        s.close()
    return {
        "setpoints": len(sent),
        "used": int(delays.size),
        "p50_ms": float(np.percentile(delays, 50)),
        "p99_ms": float(np.percentile(delays, 99)),
        "max_ms": float(delays.max()),
        "physics_step_ms": 1000.0 * sim.dt,
    }


def lockstep_overhead(sim_seconds: float) -> dict:
    from tetherkite.harness.simulator import Simulator
    from tetherkite.sim.params import WorldParams
    from tetherkite.sim.world import World

    wp = WorldParams()
    w = World(wp)
    steps = int(round(sim_seconds * wp.physics_hz))
    w.set_rotor_speeds(np.full(4, 124.5))
    t0 = time.perf_counter()
    for _ in range(steps):
        w.step()
        w.state()
    bare = time.perf_counter() - t0
    w.close()

    ctx = mp.get_context("spawn")
    port_q = ctx.Queue()
    ticks = int(round(sim_seconds * 50))
    proc = ctx.Process(target=_lockstep_client, args=(port_q, ticks))
    proc.start()
    dport, rport = port_q.get(timeout=30)
    sinks = _sink_ports(2)
    sim = Simulator(
        wp,
        control_hz=50,
        lockstep=True,
        drone_ports=(dport, sinks[0].port),
        rover_ports=(rport, sinks[1].port),
        record_truth=False,
    )
    t0 = time.perf_counter()
    sim.run(duration=sim_seconds)
    lock = time.perf_counter() - t0
    proc.join(10)
    timeouts = sim.lockstep_timeouts
    sim.close()
    for s in sinks:
        s.close()
    return {
        "bare_s_per_sim_s": bare / sim_seconds,
        "lockstep_s_per_sim_s": lock / sim_seconds,
        "ratio": (lock - bare) / bare,
        "timeouts": timeouts,
    }


class _Sink:
    def write(self, _frame: bytes) -> None:
        pass


def signature_cost(n: int = 2000, batches: int = 5) -> dict:
    """Seconds per frame of the signature check (best of ``batches``) and of ``parse_buffer``
    on signed and unsigned SET_ATTITUDE_TARGET frames."""
    from pymavlink.dialects.v20 import common as mavlink2

    from tetherkite.common.signing import VerifyingMAVLink, signing_clock

    key, now = bytes(range(32)), signing_clock()
    signer = mavlink2.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    signer.signing.secret_key, signer.signing.sign_outgoing = key, True
    signer.signing.link_id, signer.signing.timestamp = 0, now
    msg = mavlink2.MAVLink_set_attitude_target_message(
        0, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.1, 0.5
    )
    signed = [bytearray(msg.pack(signer)) for _ in range(batches * n)]  # timestamps increase
    unsigned = bytes(msg.pack(mavlink2.MAVLink(_Sink(), srcSystem=255, srcComponent=190)))

    def verifier(with_key: bool) -> VerifyingMAVLink:
        mav = VerifyingMAVLink(_Sink(), srcSystem=1, srcComponent=1, clock=lambda: now)
        if with_key:
            mav.signing.secret_key, mav.signing.timestamp = key, now
        return mav

    mav = verifier(True)
    best = math.inf
    for b in range(batches):
        batch = signed[b * n : (b + 1) * n]
        t0 = time.perf_counter()
        ok = sum(mav.check_signature(f, 255, 190) for f in batch)
        best = min(best, (time.perf_counter() - t0) / n)
        if ok != n:
            raise SystemExit(f"signature check: {n - ok} of {n} genuine frames refused")
    parse = {}
    for name, m, frames in (
        ("signed", verifier(True), [bytes(f) for f in signed[:n]]),
        ("unsigned", verifier(False), [unsigned] * n),
    ):
        t0 = time.perf_counter()
        got = sum(len(m.parse_buffer(f)) for f in frames)
        parse[name] = (time.perf_counter() - t0) / n
        if got != n:
            raise SystemExit(f"parse_buffer ({name}): {got} of {n} frames parsed")
    return {
        "check_s": best,
        "parse_signed_s": parse["signed"],
        "parse_unsigned_s": parse["unsigned"],
    }


def closed_loop_cpu(scenario: str = "paper-fuzzy") -> dict:
    """CPU seconds of the lockstep simulator process over a whole scenario flown by the mission."""
    from tetherkite.app.run.command import free_udp_ports

    drone_port, rover_port = free_udp_ports(2)
    with tempfile.TemporaryDirectory(prefix="tk-bench-") as tmp:
        start = time.perf_counter()
        sim = subprocess.Popen(
            [sys.executable, "-m", "tetherkite", "sim", scenario, "--lockstep"]
            + ["--drone-ports", f"{drone_port},0", "--rover-ports", f"{rover_port},0"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        mission = subprocess.Popen(
            [sys.executable, "-m", "tetherkite", "mission", scenario, "--lockstep"]
            + ["--drone", f"udpin:127.0.0.1:{drone_port}"]
            + ["--rover", f"udpin:127.0.0.1:{rover_port}", "--log-dir", tmp],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        # wait4 hands back the child's own rusage (the sim has no children of its own)
        _, status, usage = os.wait4(sim.pid, 0)
        wall = time.perf_counter() - start
        sim.returncode = os.waitstatus_to_exitcode(status)
        mission.wait(timeout=60)
    if sim.returncode != 0:
        raise SystemExit(f"the simulator failed with exit code {sim.returncode}")
    return {"sim_cpu_s": usage.ru_utime + usage.ru_stime, "wall_s": wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="real-time run length [s]")
    ap.add_argument("--sim-seconds", type=float, default=10.0, help="lockstep run length [s]")
    ap.add_argument(
        "--no-closed-loop", action="store_true", help="skip the paper-fuzzy closed-loop CPU run"
    )
    args = ap.parse_args(argv)
    rt = realtime_latency(args.seconds)
    print(
        f"real time: {rt['used']}/{rt['setpoints']} setpoints used; delay p50 "
        f"{rt['p50_ms']:.2f} ms, p99 {rt['p99_ms']:.2f} ms, max {rt['max_ms']:.2f} ms; "
        f"target one step + 1 ms = {rt['physics_step_ms'] + 1:.2f} ms"
    )
    ls = lockstep_overhead(args.sim_seconds)
    print(
        f"lockstep 50 Hz: bare world {1e3 * ls['bare_s_per_sim_s']:.1f} ms per sim s, with "
        f"MAVLink exchange {1e3 * ls['lockstep_s_per_sim_s']:.1f} ms per sim s "
        f"(timeouts {ls['timeouts']})"
    )
    sig = signature_cost()
    print(
        f"signing: check_signature {sig['check_s'] * 1e6:.2f} us per frame (best of 5 x 2000; "
        f"target < 10 us); parse_buffer signed {sig['parse_signed_s'] * 1e6:.1f} us, unsigned "
        f"{sig['parse_unsigned_s'] * 1e6:.1f} us per frame"
    )
    result = {
        "p99_setpoint_latency_ms": round(rt["p99_ms"], 3),
        "lockstep_overhead_ratio": round(ls["ratio"], 3),
        "check_signature_us": round(sig["check_s"] * 1e6, 2),
        "parse_signed_us": round(sig["parse_signed_s"] * 1e6, 1),
        "parse_unsigned_us": round(sig["parse_unsigned_s"] * 1e6, 1),
    }
    if not args.no_closed_loop:
        cl = closed_loop_cpu()
        print(
            f"closed loop paper-fuzzy (40 s, lockstep): simulator process {cl['sim_cpu_s']:.2f} "
            f"CPU s, run {cl['wall_s']:.2f} s of wall time (both processes' start-up included)"
        )
        result["closed_loop_sim_cpu_s"] = round(cl["sim_cpu_s"], 2)
        result["closed_loop_wall_s"] = round(cl["wall_s"], 2)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
