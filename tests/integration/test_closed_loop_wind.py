"""Closed loop over UDP in lockstep: the paper's wind case of §6.1 (issue 5's must-show).

Two real `tetherkite run`s, started side by side: ``paper-wind`` (the proportional-adaptive
controller of §5.2 in the form that meets the paper's claims, see docs/wind.md) and
``paper-wind-literal`` (the paper's literal Eq. 22 and gains, the negative control). The
vehicles' figures are read from the simulator's ground truth (truth.npz); the wind estimate, which
only the mission holds, from its log.csv.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tetherkite.app.scenario import scenario_path
from tetherkite.common.frames import from_heading, paper_rotation
from tetherkite.mission.adaptive import lateral_damping_roll
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.controllers import ControlInputs, make_controller

pytestmark = pytest.mark.slow

GOAL = np.array([-5.0, 3.0])  # §6.1, the wind case's rover goal
WIND = np.array([6.0, 1.0])  # N along X_W, Y_W, from t = 4 s
ONSET = 4.0
T_EQ = 4.0


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("wind")
    procs = {}
    for name in ("paper-wind", "paper-wind-literal"):
        out = root / name
        cmd = [sys.executable, "-m", "tetherkite", "run", str(scenario_path(name))]
        procs[name] = (
            out,
            subprocess.Popen(
                [*cmd, "--out", str(out), "--no-video"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            ),
        )
    folders = {}
    for name, (out, proc) in procs.items():
        stdout, stderr = proc.communicate(timeout=300)
        assert (out / "truth.npz").exists(), stdout[-2000:] + stderr[-2000:]
        folders[name] = out
    return folders


def _log(run: Path) -> dict[str, np.ndarray]:
    with open(run / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return {
        k: np.array([float(r[k]) if r[k] not in ("", None) else math.nan for r in rows])
        for k in rows[0]
        if k != "drone_mode"
    }


def _estimate_after(run: Path, t_from: float) -> tuple[np.ndarray, np.ndarray]:
    log = _log(run)
    keep = log["t"] >= t_from
    return log["t"][keep], np.stack([log["wind_est_x"][keep], log["wind_est_y"][keep]], axis=1)


def test_paper_wind_rover_reaches_its_goal(runs):
    truth = np.load(runs["paper-wind"] / "truth.npz")
    err = float(np.hypot(*(truth["rover_pos"][-1, :2] - GOAL)))
    assert err <= 0.1, f"rover {err:.3f} m from (-5, 3)"


def test_paper_wind_estimate_within_15_s_of_onset_and_stays(runs):
    run = runs["paper-wind"]
    with open(run / "log.csv", newline="") as f:
        header = next(csv.reader(f))
    assert {"wind_est_x", "wind_est_y", "wind_est_z"} <= set(header)
    t, est = _estimate_after(run, ONSET + 15.0)
    assert t[-1] >= 39.9 and np.isfinite(est).all()
    err_x, err_y = np.abs(est[:, 0] - WIND[0]), np.abs(est[:, 1] - WIND[1])
    assert err_x.max() <= 0.1 * WIND[0], f"|est_x - 6| up to {err_x.max():.3f} N"
    assert err_y.max() <= 0.3, f"|est_y - 1| up to {err_y.max():.3f} N"
    # the simulator applied exactly the paper's wind over that span
    truth = np.load(run / "truth.npz")
    after = truth["t"] >= ONSET + 0.05
    assert np.allclose(truth["wind_force"][after, :2], WIND)
    assert np.allclose(truth["wind_force"][truth["t"] < ONSET - 0.05], 0.0)


def test_paper_wind_drone_stays_up_and_settles_on_the_tether(runs):
    truth = np.load(runs["paper-wind"] / "truth.npz")
    t, drone, rover = truth["t"], truth["drone_pos"], truth["rover_pos"]
    assert not np.asarray(truth["drone_contact_ground"]).any()
    assert drone[:, 2].min() > 0.5, f"lowest drone height {drone[:, 2].min():.2f} m"
    # the drone comes to rest on the taut tether: its offset from the rover stops moving and the
    # tether holds T_eq within 1 N (the wind is carried by the thrust, not the tether)
    last = t >= 30.0
    rel = drone[last] - rover[last]
    assert np.ptp(rel, axis=0).max() < 0.2, np.ptp(rel, axis=0)
    tension = np.linalg.norm(truth["tension_drone"][last], axis=1)
    assert np.all(np.abs(tension - T_EQ) < 1.0), (tension.min(), tension.max())


def test_paper_wind_summary_and_fig9(runs):
    run = runs["paper-wind"]
    summary = json.loads((run / "summary.json").read_text())
    failed = [c for c in summary["criteria"] if not c["passed"]]
    assert summary["passed"], failed
    assert (run / "plots" / "fig9_wind_estimate.png").stat().st_size > 10_000


def test_literal_eq22_stalls_and_the_tether_carries_the_wind(runs):
    """The negative control: Eq. 22 with the paper's gains integrates the velocity error, which
    vanishes once the drone stops, so its estimate stays far below 6 N; with k_t_theta = 0.01 the
    tether, not the thrust, then holds the wind."""
    run = runs["paper-wind-literal"]
    _, est = _estimate_after(run, ONSET + 15.0)
    assert np.abs(est[:, 0] - WIND[0]).min() > 3.0, est[:, 0].max()
    truth = np.load(run / "truth.npz")
    tension = np.linalg.norm(truth["tension_drone"][truth["t"] >= 25.0], axis=1)
    assert tension.min() > 5.0, tension.min()
    assert truth["drone_pos"][:, 2].min() < 0.5  # blown down towards the ground


def test_lateral_damping_roll_opposes_the_drift():
    """The roll law's sign at any heading: drifting sideways, the thrust's lateral part pushes
    back with K_o,y |s_y| (k_t_phi = 1 / F^eq), and nothing else changes."""
    assert lateral_damping_roll([0.0, 0.5, 0.0], 0.1) == pytest.approx(0.05)
    cfg = ControllerConfig(
        kind="adaptive",
        explain=False,
        adaptive={"observer": "momentum", "k_t_theta": 0.0733, "k_t_phi": 0.0733, "K_o": (1, 1, 0)},
    )
    for psi in (0.0, 1.0, -2.5):
        ctl = make_controller(cfg, 1.0, 9.81)
        left = np.array([-math.sin(psi), math.cos(psi), 0.0])  # y_H in W
        d = 5.2
        # the tether at T^eq, pulling back along -x_H and down (tetherkite.mission.controllers)
        f_eq = from_heading(T_EQ * np.array([-math.cos(1.2217), 0.0, -math.sin(1.2217)]), psi)
        z = np.zeros(3)
        inp = ControlInputs(0.0, f_eq, z, np.array([0, 0, d]), 0.3 * left, psi, z, z, z, z)
        cmd = ctl.step(inp, 0.02)
        thrust = cmd.thrust_force * paper_rotation(cmd.roll, cmd.pitch, psi)[:, 2]
        lateral = float(thrust @ left)
        assert lateral == pytest.approx(-1.0 * 0.3, rel=0.05), (psi, lateral)
