"""Speed of the bare physics world (rover, drone, tether; no controllers) at 240 Hz.

Prints a table of steps per second and real-time factor for N = 5, 10, 20, 40 tether segments,
then, as its last line, one JSON object:
``{"rtf_by_segments": {"5": ..., ...}, "default_segments": N, "us_per_step_by_segments": {...}}``.
The drone hovers on the taut tether (rotors at the speed that carries its weight plus the
tether's pull, attitude free), the rover drives slowly.
"""

from __future__ import annotations

import json
import sys
import time

from sim.params import TetherParams
from sim.world import World

SEGMENTS = (5, 10, 20, 40)
SECONDS = 5.0  # of sim time per case


def measure(n: int, seconds: float = SECONDS) -> float:
    """Wall seconds per physics step for a tether of n segments."""
    w = World({"tether": {"segments": n}})
    w.set_rotor_speeds([w.hover_speed()] * 4)
    w.set_wheel_speeds(1.0, 1.0)
    steps = round(seconds * w.params.physics_hz)
    start = time.perf_counter()
    for _ in range(steps):
        w.step()
    elapsed = time.perf_counter() - start
    w.close()
    return elapsed / steps


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    seconds = float(args[0]) if args else SECONDS
    hz = 240.0
    rtf, us = {}, {}
    print(f"{'segments':>8} {'us/step':>9} {'steps/s':>9} {'real-time x':>12}")
    for n in SEGMENTS:
        per = measure(n, seconds)
        rtf[str(n)] = round(1.0 / (per * hz), 1)
        us[str(n)] = round(per * 1e6, 1)
        print(f"{n:>8} {per * 1e6:>9.1f} {1 / per:>9.0f} {rtf[str(n)]:>12.1f}")
    default = TetherParams().segments
    print(json.dumps({"rtf_by_segments": rtf, "default_segments": default,
                      "us_per_step_by_segments": us}))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
