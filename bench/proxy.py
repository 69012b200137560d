"""Measure what the impairment proxy really does on this machine: achieved loss, delay
percentiles and the relay's own latency, at a 50 Hz-like and a flood-like packet rate.

    python bench/proxy.py [--n 2000]

Prints one line per setting, then one JSON object of the figures as its last line; the figures
in docs/faults.md come from here. The end-to-end delay is split into what the impairment drew
(the proxy's schedule, from its trace) and the proxy's own lateness in carrying it out: the
latter is this machine's scheduling noise, which the tests judge only on its median.
"""

from __future__ import annotations

import argparse
import json
import socket
import struct
import threading
import time

import numpy as np

from tetherkite.app.proxy import LATE_S, Impairment, UdpProxy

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

    with UdpProxy((LOOP, 0), client.getsockname(), imp, seed=seed, trace=True) as proxy:
        reader = threading.Thread(target=receive, daemon=True)
        reader.start()
        for _ in range(n):
            sim.sendto(struct.pack("!d", time.time()) + b"x" * 40, proxy.listen_address)
            time.sleep(spacing_s)
        reader.join()
        snap = proxy.snapshot()["forward"]
        late = np.array([d.sent - d.due for d in proxy.departures]) * 1000.0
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
        "late_p50_ms": float(np.percentile(late, 50)),
        "late_p99_ms": float(np.percentile(late, 99)),
        "late_max_ms": float(late.max()),
        "late_count": snap["late"],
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
    figures = {}
    for name, imp, spacing in cases:
        count = n if spacing < 0.01 else min(n, 300)
        r = measure(imp, count, spacing)
        figures[name] = r
        print(
            f"{name:32s} sent {r['sent']:5d}  loss {r['loss_pct']:5.2f} %  delay mean "
            f"{r['mean_ms']:6.2f} ms  std {r['std_ms']:5.2f}  p1 {r['p1_ms']:6.2f}  "
            f"p50 {r['p50_ms']:6.2f}  p99 {r['p99_ms']:6.2f}  | proxy late p50 "
            f"{r['late_p50_ms']:5.2f} p99 {r['late_p99_ms']:5.2f} max {r['late_max_ms']:6.2f} ms"
            f" ({r['late_count']} over {LATE_S * 1000:.0f} ms)"
        )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
