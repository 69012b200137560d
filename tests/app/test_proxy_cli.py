"""`tetherkite proxy` as a process: help text, bad options, a seeded lossy relay with counters."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import time

LOOP = "127.0.0.1"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LOOP, 0))
        return s.getsockname()[1]


def _proxy(*args: str, **kw) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "tetherkite", "proxy", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=30, **kw)


def test_help_documents_the_topology():
    out = _proxy("--help")
    assert out.returncode == 0
    for word in ("LISTEN", "FORWARD", "forward direction", "reverse direction", "--loss", "--seed"):
        assert word in out.stdout


def test_bad_values_name_the_option():
    out = _proxy("--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9", "--loss", "abc")
    assert out.returncode == 2 and "--loss" in out.stderr
    out = _proxy("--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9", "--dup", "120")
    assert out.returncode == 2 and "--dup" in out.stderr and "[0, 100]" in out.stderr
    out = _proxy("--listen", "127.0.0.1:70000", "--forward", "127.0.0.1:9")
    assert out.returncode == 2 and "--listen" in out.stderr
    out = _proxy("--listen", "127.0.0.1:0", "--listen", "127.0.0.1:0", "--forward", "1")
    assert out.returncode == 2 and "same count" in out.stderr


def test_command_line_proxy_relays_with_the_asked_loss_and_reports_counters():
    listen, client_port = _free_port(), _free_port()
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)  # read after sending
    client.bind((LOOP, client_port))
    client.settimeout(0.5)
    cmd = [sys.executable, "-m", "tetherkite", "proxy", "--listen", f"{LOOP}:{listen}",
           "--forward", f"{LOOP}:{client_port}", "--loss", "20,0", "--seed", "1",
           "--duration", "4"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "proxy listening" in proc.stdout.readline()
        sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        n = 1000
        for i in range(n):
            sim.sendto(i.to_bytes(4, "big"), (LOOP, listen))
            time.sleep(0.0002)
        got = 0
        try:
            while True:
                data, relay = client.recvfrom(64)
                got += 1
        except TimeoutError:
            pass
        client.sendto(b"answer", relay)  # the reverse direction has no loss: it must arrive
        sim.settimeout(1.0)
        assert sim.recv(64) == b"answer"
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        client.close()
    assert proc.returncode == 0, err
    m = re.search(r"forward:received=(\d+),dropped=(\d+)", out)
    assert m, out
    received, dropped = int(m[1]), int(m[2])
    assert received == n
    assert dropped == n - got
    assert abs(dropped / n - 0.20) < 4 * (0.2 * 0.8 / n) ** 0.5
    assert re.search(r"reverse:received=1,dropped=0", out), out
