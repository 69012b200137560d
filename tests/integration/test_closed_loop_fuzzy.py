"""Closed loop over UDP in lockstep: the paper's fuzzy scenario of §6.1 (issue 4's must-show).

Each run is a real `tetherkite run`: the simulator process and the mission process joined by
MAVLink on loopback. The numbers are read from the simulator's ground truth (truth.npz), not from
what the controller believes.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.scenarios import scenario_variant, tetherkite_run
from tetherkite.app.scenario import scenario_path

pytestmark = pytest.mark.slow

T_D, ALPHA_D, K, L = 4.0, math.radians(70.0), 20.0, 5.0


def _run(scenario: Path, out: Path) -> tuple[int, Path]:
    proc = tetherkite_run(scenario, out)
    assert (out / "truth.npz").exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.returncode, out


def _check_paper_fuzzy(run: Path) -> dict[str, float]:
    truth = np.load(run / "truth.npz")
    t = truth["t"]
    rover = truth["rover_pos"]
    drone = truth["drone_pos"]
    goal = np.array([-5.0, 5.0])
    figures: dict[str, float] = {}

    # The rover ends within 0.1 m of its goal.
    figures["rover_goal_error"] = float(np.hypot(*(rover[-1, :2] - goal)))
    assert figures["rover_goal_error"] <= 0.1

    # The rover has stopped from some time on (below 5 cm/s, as tetherkite.app.run.criteria reads
    # it); the tension and angle settle after that.
    speed = np.linalg.norm(truth["rover_vel"][:, :2], axis=1)
    moving = np.nonzero(speed > 0.05)[0]
    stop_t = float(t[moving[-1]]) if len(moving) else 0.0
    assert stop_t < t[-1] - 8.0, f"rover still moving at {stop_t:.1f} s of {t[-1]:.1f} s"
    settled = t >= stop_t + 5.0
    tension = np.linalg.norm(truth["tension_drone"], axis=1)
    figures["tension_min"] = float(tension[settled].min())
    figures["tension_max"] = float(tension[settled].max())
    assert 3.5 <= figures["tension_min"] and figures["tension_max"] <= 4.5

    rel = drone - rover
    horiz = np.hypot(rel[:, 0], rel[:, 1])
    angle = np.degrees(np.arctan2(rel[:, 2], horiz))
    figures["angle_min"] = float(angle[settled].min())
    figures["angle_max"] = float(angle[settled].max())
    assert 65.0 <= figures["angle_min"] and figures["angle_max"] <= 75.0

    # The drone ends steady beside the rover: l as stretched by the settled tension.
    l_stretched = L + T_D / K
    figures["horizontal_distance"] = float(horiz[-1])
    figures["height"] = float(rel[-1, 2])
    assert abs(horiz[-1] - l_stretched * math.cos(ALPHA_D)) <= 0.1 * l_stretched * math.cos(ALPHA_D)
    assert abs(rel[-1, 2] - l_stretched * math.sin(ALPHA_D)) <= 0.1 * l_stretched * math.sin(
        ALPHA_D
    )
    assert np.linalg.norm(truth["drone_vel"][-1]) < 0.1

    # It never touches the ground.
    assert not truth["drone_contact_ground"].any()
    figures["drone_min_height"] = float(drone[:, 2].min())
    return figures


def test_paper_fuzzy_scenario_closed_loop(tmp_path):
    code, run = _run(scenario_path("paper-fuzzy"), tmp_path / "run")
    figures = _check_paper_fuzzy(run)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["passed"] is True and code == 0, summary
    print(json.dumps(figures))


def test_paper_fuzzy_with_noisy_load_cell(tmp_path):
    scen = scenario_variant(
        tmp_path, "paper-fuzzy-noisy", {r"^rate_hz = 80$": "rate_hz = 80\nnoise_std = 0.3"}
    )
    _, run = _run(scen, tmp_path / "run")
    print(json.dumps(_check_paper_fuzzy(run)))


@pytest.mark.parametrize("case", ["experiment-line", "experiment-circle"])
def test_experiment_cases_follow_at_a_bounded_distance(tmp_path, case):
    """§6.2: a Crazyflie-sized drone on a TurtleBot-sized rover follows it along a line (Case 1)
    and around a circle (Case 2); the bound is the scenario's follow_distance_max (0.6 m, with
    l cos(alpha) = 0.36 m at equilibrium)."""
    code, run = _run(scenario_path(case), tmp_path / "run")
    truth = np.load(run / "truth.npz")
    t = truth["t"]
    rel = truth["drone_pos"] - truth["rover_pos"]
    horiz = np.hypot(rel[:, 0], rel[:, 1])[t >= 5.0]
    assert horiz.max() <= 0.6, f"drone {horiz.max():.3f} m from the rover"
    assert not truth["drone_contact_ground"].any()
    # the rover really went somewhere: the drone followed a moving rover, not a parked one
    assert np.hypot(*(truth["rover_pos"][-1, :2] - truth["rover_pos"][0, :2])) > 0.5 or (
        np.ptp(truth["rover_pos"][:, 1]) > 1.0
    )
    summary = json.loads((run / "summary.json").read_text())
    assert summary["passed"] is True and code == 0, summary
    print(json.dumps({"case": case, "max_horizontal_distance": float(horiz.max())}))
