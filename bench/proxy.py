"""Measure what the impairment proxy really does on this machine: achieved loss, delay
percentiles and the relay's own latency, at a 50 Hz-like and a flood-like packet rate.

    python bench/proxy.py [--n 2000]

Prints one line per setting; the figures in docs/faults.md come from here.
"""

from __future__ import annotations

import argparse
import socket
import struct
import threading
import time

import numpy as np

from tetherkite.app.proxy import Impairment, UdpProxy

LOOP = "127.0.0.1"


def measure(imp: Impairment, n: int, spacing_s: float, seed: int = 1) -> dict[str, float]:
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
    client.bind((LOOP, 0))
    client.settimeout(0.5)
    sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    delays: list[float] = []

    def receive() -> None:
        while True:
            try:
                data = client.recv(2048)
            except TimeoutError:
                return
            delays.append(time.time() - struct.unpack("!d", data[:8])[0])

    with UdpProxy((LOOP, 0), client.getsockname(), imp, seed=seed) as proxy:
        reader = threading.Thread(target=receive, daemon=True)
        reader.start()
        for _ in range(n):
            sim.sendto(struct.pack("!d", time.time()) + b"x" * 40, proxy.listen_address)
            time.sleep(spacing_s)
        reader.join()
        snap = proxy.snapshot()["forward"]
    client.close()
    sim.close()
    d = np.array(delays) * 1000.0
    return {
        "sent": n,
        "loss_pct": 100.0 * (1 - len(d) / n),
        "mean_ms": float(d.mean()),
        "std_ms": float(d.std()),
        "p1_ms": float(np.percentile(d, 1)),
        "p50_ms": float(np.percentile(d, 50)),
        "p99_ms": float(np.percentile(d, 99)),
        "counted_drop": snap["dropped"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=2000)
    n = ap.parse_args().n
    cases = [
        ("no impairment, 50 Hz", Impairment(), 0.02),
        ("no impairment, 5 kHz", Impairment(), 0.0002),
        ("10 % loss, 20 ± 10 ms, 500 Hz", Impairment(10, 20, 10), 0.002),
        ("30 % loss, 500 Hz", Impairment(30), 0.002),
    ]
    for name, imp, spacing in cases:
        count = n if spacing < 0.01 else min(n, 300)
        r = measure(imp, count, spacing)
        print(
            f"{name:32s} sent {r['sent']:5d}  loss {r['loss_pct']:5.2f} %  delay mean "
            f"{r['mean_ms']:6.2f} ms  std {r['std_ms']:5.2f}  p1 {r['p1_ms']:6.2f}  "
            f"p50 {r['p50_ms']:6.2f}  p99 {r['p99_ms']:6.2f}"
        )


if __name__ == "__main__":
    main()
