"""`tetherkite sim` prints where it listens and stops cleanly on SIGINT and SIGTERM, having
written its ground truth."""

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tetherkite.app.run.command import free_udp_ports


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sim_stops_cleanly_on_a_signal(tmp_path, sig):
    drone, rover = free_udp_ports(2)
    truth = tmp_path / "truth.npz"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "sim", "smoke", "--duration", "60"]
        + ["--drone-ports", f"{drone},0", "--rover-ports", f"{rover},0"]
        + ["--truth-out", str(truth)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    try:
        while not any(line.startswith("sim: ") for line in lines):
            line = proc.stdout.readline()
            assert line, "".join(lines)
            lines.append(line)
        time.sleep(1.0)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + out
    assert proc.returncode == 0, text
    assert "drone: udp 127.0.0.1:" in text and f"-> 127.0.0.1:{drone}" in text
    assert f"-> 127.0.0.1:{rover}" in text
    assert "Traceback" not in text and "sim: stopped at t=" in text
    t = np.load(truth)["t"]
    assert len(t) > 10 and t[-1] > 0.5
