"""Compare the controllers on three kinds of wind, from real closed-loop runs (issue 5).

For each controller (fuzzy alone, the paper's proportional-adaptive one, the combined one) and
each wind (the paper's constant wind, a 1-cosine gust train, moderate Dryden turbulence) it runs
`tetherkite run` in lockstep and reads the simulator's ground truth and the mission's log:

- rover goal error and drone follow error at the end (m),
- tension RMS error against T_eq over the flight after the wind starts (N), worst tension (N),
- wind-estimate RMS error over the same span (N, x and y; "-" for the fuzzy controller alone).

    python bench/wind_table.py [--jobs N] [--out DIR]

Prints a table, then one JSON object of the figures as its last line.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tetherkite.app.scenario import load_scenario, scenario_path  # noqa: E402

CONTROLLERS = ("fuzzy", "adaptive", "fuzzy-adaptive")
WINDS = {"constant": "paper-wind", "gust-train": "gust-1cos", "dryden": "dryden-moderate"}


def _variant(base: str, controller: str, folder: Path) -> Path:
    text = scenario_path(base).read_text()
    # the [controller] table's kind line is the only `kind = "fuzzy..."/"adaptive"` at line start
    text, n = re.subn(
        r'^kind = "(fuzzy|adaptive|fuzzy-adaptive)"$', f'kind = "{controller}"', text, flags=re.M
    )
    if n != 1:
        raise SystemExit(f"{base}: expected one controller kind line, found {n}")
    # criteria are judged by this script, not by the scenario's [expect]
    text = text.split("\n[expect]")[0] + "\n"
    path = folder / f"{base}--{controller}.toml"
    path.write_text(text)
    return path


def _read_log(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    cols = {}
    for key in rows[0]:
        if key == "drone_mode":
            continue
        cols[key] = np.array([float(r[key]) if r[key] != "" else math.nan for r in rows])
    return cols


def _figures(run: Path, scenario_file: Path) -> dict[str, float]:
    scen = load_scenario(scenario_file)
    mcfg = scen.mission
    truth = np.load(run / "truth.npz")
    log = _read_log(run / "log.csv")
    t = truth["t"]
    winds = scen.world.wind
    onset = min((getattr(w, "t_start", 0.0) for w in winds), default=0.0)
    span = t >= max(onset, 2.0)
    tension = np.linalg.norm(truth["tension_drone"], axis=1)
    goal = np.asarray(mcfg.path.goal)
    rover_err = float(np.hypot(*(truth["rover_pos"][-1, :2] - goal)))
    rel = truth["drone_pos"][-1] - truth["rover_pos"][-1]
    l_eq = scen.world.tether.length + mcfg.controller.T_eq / (scen.world.tether.stiffness)
    a = mcfg.controller.alpha_eq
    follow_err = float(
        math.hypot(math.hypot(rel[0], rel[1]) - l_eq * math.cos(a), rel[2] - l_eq * math.sin(a))
    )
    out = {
        "rover_goal_error_m": rover_err,
        "drone_follow_error_m": follow_err,
        "tension_rms_error_n": float(np.sqrt(np.mean((tension[span] - mcfg.controller.T_eq) ** 2))),
        "worst_tension_n": float(tension.max()),
        "wind_estimate_rms_error_n": math.nan,
    }
    if "wind_est_x" in log and np.isfinite(log["wind_est_x"]).any():
        # mission ticks and truth samples share the control-tick clock: match by time
        idx = np.searchsorted(t, log["t"]).clip(0, len(t) - 1)
        true_w = truth["wind_force"][idx, :2]
        est = np.stack([log["wind_est_x"], log["wind_est_y"]], axis=1)
        keep = (log["t"] >= max(onset, 2.0)) & np.isfinite(est).all(axis=1)
        if keep.any():
            err = np.linalg.norm(est[keep] - true_w[keep], axis=1)
            out["wind_estimate_rms_error_n"] = float(np.sqrt(np.mean(err**2)))
    return out


def _one(base: str, controller: str, folder: Path) -> tuple[str, str, dict[str, float] | str]:
    scen = _variant(base, controller, folder)
    run = folder / f"run-{base}-{controller}"
    proc = subprocess.run(
        [sys.executable, "-m", "tetherkite", "run", str(scen), "--out", str(run), "--no-video"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if not (run / "truth.npz").exists():
        return base, controller, f"run failed ({proc.returncode}): {proc.stderr[-300:]}"
    return base, controller, _figures(run, scen)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, help="keep the run folders here")
    args = ap.parse_args()
    folder = args.out or Path(tempfile.mkdtemp(prefix="tk-wind-"))
    folder.mkdir(parents=True, exist_ok=True)
    jobs = [(w, c) for w in WINDS for c in CONTROLLERS]
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(lambda j: _one(WINDS[j[0]], j[1], folder), jobs))
    table: dict[str, dict[str, object]] = {}
    head = f"{'wind':<11}{'controller':<16}{'rover err':>10}{'follow err':>11}"
    head += f"{'T rms err':>10}{'T worst':>9}{'wind rms':>10}"
    print(head)
    print("-" * len(head))
    for (wind, ctl), (_, _, fig) in zip(jobs, results, strict=True):
        table.setdefault(wind, {})[ctl] = fig
        if isinstance(fig, str):
            print(f"{wind:<11}{ctl:<16}{fig}")
            continue
        w = fig["wind_estimate_rms_error_n"]
        print(
            f"{wind:<11}{ctl:<16}{fig['rover_goal_error_m']:>10.3f}{fig['drone_follow_error_m']:>11.3f}"
            f"{fig['tension_rms_error_n']:>10.3f}{fig['worst_tension_n']:>9.2f}"
            f"{('-' if math.isnan(w) else f'{w:.3f}'):>10}"
        )
    clean = json.loads(json.dumps(table, default=str).replace("NaN", "null"))
    print(json.dumps(clean))
    return 0


if __name__ == "__main__":
    sys.exit(main())
