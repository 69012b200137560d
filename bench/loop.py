"""Closed-loop speed: the paper's fuzzy scenario in lockstep over UDP beside the bare world.

Both are measured in this one run, on the same scenario's world:

- closed loop: `tetherkite sim --lockstep` and `tetherkite mission --lockstep` as two processes
  joined by MAVLink on loopback, timed from the moment the mission is up until the simulator has
  stepped through the whole scenario;
- bare physics: the same `tetherkite.sim.world.World` stepped for the same sim time with constant
  rotor speeds and no controllers, no MAVLink, no processes.

    python bench/loop.py [SCENARIO] [--repeat N]

Prints a table, then as its last line
`{"closed_loop_rtf": ..., "bare_physics_rtf": ..., "overhead_ratio": ...}` (best of N).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tetherkite.app.run import free_udp_ports  # noqa: E402
from tetherkite.app.scenario import load_scenario, scenario_path  # noqa: E402


def closed_loop_seconds(scenario: Path, folder: Path) -> float:
    a, c = free_udp_ports(2)  # no ground-station links, as `tetherkite run` has none
    sim = subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "sim", str(scenario), "--lockstep"]
        + ["--drone-ports", f"{a},0", "--rover-ports", f"{c},0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    mission = subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "mission", str(scenario), "--lockstep"]
        + ["--drone", f"udpin:127.0.0.1:{a}", "--rover", f"udpin:127.0.0.1:{c}"]
        + ["--log-dir", str(folder)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    mission.stdout.readline()  # "tetherkite mission: ..." once its links are open
    start = time.perf_counter()
    sim.wait(timeout=900)
    elapsed = time.perf_counter() - start
    mission.wait(timeout=60)
    if sim.returncode != 0:
        raise SystemExit(f"the simulator failed with exit code {sim.returncode}")
    return elapsed


def bare_seconds(scenario: Path) -> float:
    from tetherkite.sim.world import World

    scen = load_scenario(scenario)
    world = World(scen.world)
    try:
        hover = world.hover_speed()
        world.set_rotor_speeds([hover] * 4)
        world.set_rover_brake(True)
        steps = int(round(scen.duration * scen.world.physics_hz))
        start = time.perf_counter()
        for _ in range(steps):
            world.step()
        return time.perf_counter() - start
    finally:
        world.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="paper-fuzzy")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    scenario = scenario_path(args.scenario)
    duration = load_scenario(scenario).duration
    loop, bare = [], []
    for _ in range(max(1, args.repeat)):
        with tempfile.TemporaryDirectory(prefix="tk-loop-") as tmp:
            loop.append(closed_loop_seconds(scenario, Path(tmp)))
        bare.append(bare_seconds(scenario))
    closed_rtf = duration / min(loop)
    bare_rtf = duration / min(bare)
    print(f"scenario {scenario.stem}, {duration:g} s of sim time, best of {len(loop)}")
    print(f"{'':<24}{'wall s':>10}{'real-time x':>14}")
    print(f"{'closed loop (lockstep)':<24}{min(loop):>10.2f}{closed_rtf:>14.1f}")
    print(f"{'bare physics':<24}{min(bare):>10.2f}{bare_rtf:>14.1f}")
    print(
        json.dumps(
            {
                "closed_loop_rtf": round(closed_rtf, 2),
                "bare_physics_rtf": round(bare_rtf, 2),
                "overhead_ratio": round(bare_rtf / closed_rtf, 2),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
