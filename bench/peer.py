"""Side by side with the nearest peer: gym-pybullet-drones' CtrlAviary against our closed loop.

The two are run interleaved on this machine (peer, ours, peer, ours, ...) so both see the same
load: gym-pybullet-drones' `CtrlAviary` with one cf2x, 240 Hz physics, its DSL PID at 48 Hz, no
GUI, everything in one process and no tether, flying a circle of waypoints as its `pid.py`
example does; ours is `bench/loop.py` (the paper's fuzzy scenario, closed loop through MAVLink
frames, tether and load cell), whose last JSON line this script reads.

gym-pybullet-drones is not on PyPI: give a checkout of it (its repository, any recent commit)
with `--gym-path`; it needs `gymnasium` and `transforms3d` (``pip install gymnasium
transforms3d``) besides what tetherkite already installs (pybullet, numpy, scipy, pillow).

    python bench/peer.py --gym-path ../gym-pybullet-drones [--repeat 3] [--seconds 20]

Prints a table of every run, then as its last line
`{"peer_rtf": [...], "closed_loop_rtf": [...], "ratio_median": ...}` (ratio = ours / peer).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PEER_CODE = r"""
import sys, time, json
import numpy as np
sys.path.insert(0, sys.argv[1])
from gym_pybullet_drones.envs.CtrlAviary import CtrlAviary
from gym_pybullet_drones.control.DSLPIDControl import DSLPIDControl
from gym_pybullet_drones.utils.enums import DroneModel, Physics
seconds = float(sys.argv[2])
env = CtrlAviary(drone_model=DroneModel.CF2X, num_drones=1,
                 initial_xyzs=np.array([[0.0, 0.0, 0.1]]), initial_rpys=np.zeros((1, 3)),
                 physics=Physics.PYB, pyb_freq=240, ctrl_freq=48, gui=False, record=False,
                 obstacles=False, user_debug_gui=False)
ctrl = DSLPIDControl(drone_model=DroneModel.CF2X)
n_wp = 48 * 6  # a 0.3 m circle in 6 s, as examples/pid.py flies
wp = np.array([[0.3 * np.cos(2 * np.pi * i / n_wp), 0.3 * np.sin(2 * np.pi * i / n_wp), 0.5]
               for i in range(n_wp)])
action = np.zeros((1, 4))
steps = int(seconds * env.CTRL_FREQ)
t0 = time.perf_counter()
for i in range(steps):
    obs, _, _, _, _ = env.step(action)
    action[0, :], _, _ = ctrl.computeControlFromState(
        control_timestep=env.CTRL_TIMESTEP, state=obs[0], target_pos=wp[i % n_wp],
        target_rpy=np.zeros(3))
wall = time.perf_counter() - t0
env.close()
print(json.dumps({"rtf": steps / env.CTRL_FREQ / wall}))
"""


def peer_rtf(gym_path: Path, seconds: float) -> float:
    out = subprocess.run(
        [sys.executable, "-c", PEER_CODE, str(gym_path), str(seconds)],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1])["rtf"])


def ours_rtf() -> float:
    out = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "loop.py"), "--repeat", "1"],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1])["closed_loop_rtf"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gym-path", type=Path, required=True, help="a gym-pybullet-drones checkout")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0, help="peer's simulated seconds")
    args = ap.parse_args(argv)
    if not (args.gym_path / "gym_pybullet_drones" / "envs" / "CtrlAviary.py").is_file():
        print(f"{args.gym_path}: not a gym-pybullet-drones checkout", file=sys.stderr)
        return 2
    peer, ours = [], []
    print(f"{'run':>4} {'gym-pybullet-drones rtf':>24} {'tetherkite closed loop rtf':>27}")
    for k in range(args.repeat):
        t0 = time.monotonic()
        peer.append(peer_rtf(args.gym_path, args.seconds))
        ours.append(ours_rtf())
        print(f"{k + 1:>4} {peer[-1]:>24.1f} {ours[-1]:>27.1f}   ({time.monotonic() - t0:.0f} s)")
    ratio = statistics.median(o / p for o, p in zip(ours, peer, strict=True))
    print(f"median ratio ours / peer: {ratio:.2f}")
    print(json.dumps({"peer_rtf": peer, "closed_loop_rtf": ours, "ratio_median": ratio}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
