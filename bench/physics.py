"""Speed of the bare physics world (rover, drone, tether; no controllers) at 240 Hz.

One physics step is measured as the autopilot drives it (``autopilot/simulator.py``): rotor and
wheel commands, ``step()``, then ``state()`` (the firmware's per-step read, which the truth and
the tick's telemetry read too). Prints a table of microseconds per step, steps per second and
real-time factor for N = 5, 10, 20, 40 tether segments (best of ``REPEATS`` runs: the machine is
shared), with the cost of ``step()`` alone and of a step with ``state()`` at every step beside it,
then, as its last line, one JSON object:
``{"rtf_by_segments": {"5": ..., ...}, "default_segments": N, "converged_segments": N,
"us_per_step_by_segments": {...}, "step_only_us_by_segments": {...},
"state_every_step_us_by_segments": {...}}``.

``converged_segments`` is not measured here: it is read from ``bench/convergence.json``, which
``bench/convergence.py`` writes (the paper's two cases flown at N = 5, 10, 20, 40; null when that
file is missing).

The drone starts at the paper's equilibrium (T_eq = 4 N, alpha_eq = 70 deg) with its rotors at
omega_h of Eq. 8 (the collective F_eq of Eq. 7) and its attitude free, so the tether stays taut;
the rover drives slowly.

Usage: ``python bench/physics.py [SECONDS_OF_SIM_TIME_PER_RUN]``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from tetherkite.sim.params import TetherParams
from tetherkite.sim.world import World

SEGMENTS = (5, 10, 20, 40)
SECONDS = 5.0  # of sim time per run
REPEATS = 3
CONTROL_HZ = 50.0  # the scenarios' control rate: the full snapshot's rate
T_EQ, ALPHA_EQ = 4.0, math.radians(70.0)
CONVERGENCE = Path(__file__).with_name("convergence.json")


def converged_segments() -> int | None:
    """bench/convergence.py's result (None when it has not been run)."""
    if not CONVERGENCE.is_file():
        return None
    return json.loads(CONVERGENCE.read_text(encoding="utf-8")).get("converged_segments")


def measure(n: int, seconds: float = SECONDS) -> tuple[float, float, float]:
    """Wall seconds per physics step for a tether of n segments: (commands + step + view, the
    full snapshot at the control ticks; step alone; commands + step + state at every step),
    each the best of ``REPEATS`` runs."""
    full, bare, every = math.inf, math.inf, math.inf
    for _ in range(REPEATS):
        w = World({"tether": {"segments": n}})
        f_eq = math.hypot(
            T_EQ * math.cos(ALPHA_EQ), T_EQ * math.sin(ALPHA_EQ) + w.drone_mass * 9.81
        )
        rotors = [math.sqrt(f_eq / (4.0 * w.k_f))] * 4  # Eq. 8
        steps = round(seconds * w.params.physics_hz)
        start = time.perf_counter()
        for _ in range(steps):
            w.set_rotor_speeds(rotors)
            w.set_rover_brake(False)
            w.set_wheel_speeds(1.0, 1.0)
            w.step()
            w.state()  # the firmware's read (the truth's at the ticks is the same object)
        full = min(full, (time.perf_counter() - start) / steps)
        start = time.perf_counter()
        for _ in range(steps):
            w.set_rotor_speeds(rotors)
            w.set_rover_brake(False)
            w.set_wheel_speeds(1.0, 1.0)
            w.step()
            w.state()
        every = min(every, (time.perf_counter() - start) / steps)
        start = time.perf_counter()
        for _ in range(steps):
            w.step()
        bare = min(bare, (time.perf_counter() - start) / steps)
        w.close()
    return full, bare, every


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    seconds = float(args[0]) if args else SECONDS
    hz = 240.0
    rtf, us, bare_us, every_us = {}, {}, {}, {}
    print(
        f"{'segments':>8} {'us/step':>9} {'steps/s':>9} {'real-time x':>12} {'step() us':>10}"
        f" {'state() every step us':>22}"
    )
    for n in SEGMENTS:
        per, bare, every = measure(n, seconds)
        rtf[str(n)] = round(1.0 / (per * hz), 1)
        us[str(n)] = round(per * 1e6, 1)
        bare_us[str(n)] = round(bare * 1e6, 1)
        every_us[str(n)] = round(every * 1e6, 1)
        print(
            f"{n:>8} {per * 1e6:>9.1f} {1 / per:>9.0f} {rtf[str(n)]:>12.1f} {bare * 1e6:>10.1f}"
            f" {every * 1e6:>22.1f}"
        )
    default = TetherParams().segments
    print(json.dumps({"rtf_by_segments": rtf, "default_segments": default,
                      "converged_segments": converged_segments(),
                      "us_per_step_by_segments": us,
                      "step_only_us_by_segments": bare_us,
                      "state_every_step_us_by_segments": every_us}))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
