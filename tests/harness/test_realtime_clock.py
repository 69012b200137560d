"""The real-time clock stays locked to the wall: a stall of the whole simulator process (SIGSTOP,
as a loaded machine deschedules it) shorter than REALTIME_REBASE_S is caught up, so the sim's
time ends where the wall's is; a longer one is rebased and says so in the stop line.

Both run at once, as two `tetherkite sim` processes on free ports, to keep CI time short."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest

from tetherkite.app.run.command import free_udp_ports
from tetherkite.harness.simulator import REALTIME_REBASE_S

pytestmark = pytest.mark.slow

STOP_LINE = re.compile(r"rebased (\d+) times \(([\d.]+) s skipped\), wall drift (-?[\d.]+) ms")


def _start(ports: list[int]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "sim", "smoke", "--duration", "6"]
        + ["--drone-ports", f"{ports[0]},0", "--rover-ports", f"{ports[1]},0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait_started(proc: subprocess.Popen) -> None:
    for line in proc.stdout:
        if line.startswith("sim: ") and "real time" in line:
            return
    raise AssertionError("the simulator never started")


def test_a_short_stall_is_caught_up_and_a_long_one_rebased():
    short_s, long_s = 0.6, REALTIME_REBASE_S + 0.5
    assert short_s < REALTIME_REBASE_S < long_s
    ports = free_udp_ports(4)
    procs = [_start(ports[:2]), _start(ports[2:])]
    try:
        for p in procs:
            _wait_started(p)
        time.sleep(1.5)
        for p in procs:
            p.send_signal(signal.SIGSTOP)
        time.sleep(short_s)
        procs[0].send_signal(signal.SIGCONT)
        time.sleep(long_s - short_s)
        procs[1].send_signal(signal.SIGCONT)
        outs = [p.communicate(timeout=60)[0] for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.kill()
    caught, rebased = (STOP_LINE.search(o) for o in outs)
    assert caught and rebased, outs
    # caught up: no jump, and the sim's 6 s ended where the wall's 6 s did
    assert caught.group(1) == "0", outs[0]
    assert abs(float(caught.group(3))) < 50.0, outs[0]
    # positive control: the same measurement sees a stall it did not catch up
    assert int(rebased.group(1)) >= 1, outs[1]
    assert float(rebased.group(3)) > 1000.0 * (long_s - 0.3), outs[1]
