"""Criteria and plots on a synthetic run folder whose numbers are known by construction."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tetherkite.app.report import plots
from tetherkite.app.run import criteria
from tetherkite.app.scenario import load_scenario
from tetherkite.mission.runlog import CSV_COLUMNS

R = 50.0  # control rate of the synthetic run


def synthetic_run(run_dir: Path, scenario: str = "paper-fuzzy", duration: float | None = None):
    """A run folder (scenario.toml, truth.npz, log.csv, explain.jsonl) at the equilibrium of
    Eq. 4-6: the rover drives to the goal with an exponential approach (rate 0.4 1/s, Eq. 20)
    and stops; the drone holds T = T_eq at alpha = alpha_eq, the tether straight."""
    s = load_scenario(scenario)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "scenario.toml").write_text(s.text)
    duration = s.duration if duration is None else duration
    t = np.arange(0.0, duration + 1e-9, 1 / R)
    n = len(t)
    cfg = s.mission
    goal = np.asarray(cfg.path.goal)
    approach = 1 - np.exp(-0.4 * t)
    approach[t > 0.75 * duration] = 1.0  # the rover arrives and stops
    rover = np.zeros((n, 3))
    rover[:, :2] = goal * approach[:, None]
    rover[:, 2] = 0.033
    rover_vel = np.gradient(rover, t, axis=0)
    d_eq, h_eq = criteria.equilibrium_offset(s)
    drone = rover + np.array([d_eq, 0.0, h_eq - 0.033])
    T, a = cfg.controller.T_eq, cfg.controller.alpha_eq
    f_drone = np.tile([-T * math.cos(a), 0.0, -T * math.sin(a)], (n, 1))
    segs = s.world.tether.segments
    anchor = rover + [0, 0, 0.16]
    attach = drone - [0, 0, 0.03]
    w = np.linspace(0, 1, segs + 1)[None, :, None]
    points = anchor[:, None, :] * (1 - w) + attach[:, None, :] * w
    wind = np.zeros((n, 3))
    for ev in s.world.wind:
        if ev.force is not None:
            wind[t >= ev.t_start] = ev.force
    mode = np.full(n, 6)
    stop = s.faults.mission_stop_at
    contact = np.zeros(n, dtype=bool)
    drone_vel = np.gradient(drone, t, axis=0)
    if stop is not None:
        mode[t > stop + 1.0] = 4  # failsafe one second after the stop (COM_OF_LOSS_T)
        sink = t > stop + 1.0
        drone[sink, 2] = np.maximum(0.05, drone[sink, 2] - 0.5 * (t[sink] - stop - 1.0))
        drone_vel[sink, 2] = np.where(drone[sink, 2] > 0.05, -0.5, 0.0)
        contact = drone[:, 2] <= 0.05
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    np.savez(
        run_dir / "truth.npz",
        t=t, rover_pos=rover, rover_quat=quat, rover_vel=rover_vel, drone_pos=drone,
        drone_quat=quat, drone_vel=drone_vel, tension_drone=f_drone, tension_rover=-f_drone,
        tether_points=points, tether_segment_tension=np.full((n, segs), T), wind_force=wind,
        rotor_speeds=np.full((n, 4), 124.5), drone_contact_ground=contact, drone_mode=mode,
        armed=np.ones(n, dtype=bool),
    )  # fmt: skip
    log_end = stop if stop is not None else duration
    with open(run_dir / "log.csv", "w", newline="") as f:
        out = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        out.writeheader()
        for i in np.nonzero(t <= log_end + 1e-9)[0]:
            row = {c: "" for c in CSV_COLUMNS}
            row.update(t=t[i], drone_x=drone[i, 0], drone_y=drone[i, 1], drone_z=drone[i, 2])
            row.update(tension=T, tether_angle=a, in1_pitch=0.01 * math.sin(t[i]), in2_pitch=0.0)
            row.update(in1_yaw=0.0, in2_yaw=0.0, theta_f=0.0, psi_f=0.0, roll_d=0.0)
            row.update(pitch_d=0.1, yaw_d=0.0, rover_goal_x=goal[0], rover_goal_y=goal[1])
            if cfg.controller.kind != "fuzzy":
                row.update(wind_est_x=wind[i, 0] + 0.2, wind_est_y=wind[i, 1] - 0.1, wind_est_z=0)
            out.writerow(row)
    act = np.zeros((5, 5))
    act[2, 2] = 1.0
    with open(run_dir / "explain.jsonl", "w") as f:
        for ti in t[:: int(R // 10)]:
            expl = {"activation": act.tolist(), "sentence": "tension is about right: hold pitch"}
            f.write(json.dumps({"t": float(ti), "pitch": expl, "yaw": expl}) + "\n")
    return s


def _by_name(crits):
    return {c.name: c for c in crits}


def test_equilibrium_run_passes_every_paper_fuzzy_criterion(tmp_path):
    s = synthetic_run(tmp_path)
    summary = criteria.summarize(s, tmp_path)
    assert summary["passed"], summary
    got = {c["name"]: c for c in summary["criteria"]}
    assert got["rover_goal_error"]["value"] < 1e-3
    assert got["tension_band"]["value"] == pytest.approx([4.0, 4.0])
    assert got["tether_angle_band_deg"]["value"] == pytest.approx([70.0, 70.0], abs=0.01)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["passed"] is True
    assert {"name", "value", "limit", "passed"} <= set(on_disk["criteria"][0])


def test_a_tension_spike_after_settling_fails_the_band_with_the_measured_value(tmp_path):
    s = synthetic_run(tmp_path)
    truth = criteria.load_truth(tmp_path / "truth.npz")
    i = len(truth["t"]) - 10  # settled: the rover stopped long before
    truth["tension_drone"][i] *= 6.0 / 4.0
    got = _by_name(criteria.evaluate(s, truth))
    assert not got["tension_band"].passed
    assert got["tension_band"].value[1] == pytest.approx(6.0)
    assert got["tension_max"].value == pytest.approx(6.0)


def test_settle_window_starts_after_the_rover_stops(tmp_path):
    s = synthetic_run(tmp_path)
    truth = criteria.load_truth(tmp_path / "truth.npz")
    start, _ = criteria.settle_start(s, truth)
    # speed 0.4 |goal| exp(-0.4 t) drops below 0.05 m/s at t = ln(0.4 |goal| / 0.05) / 0.4
    speed0 = 0.4 * math.hypot(*s.mission.path.goal)
    stop = math.log(speed0 / criteria.ROVER_MOVING_SPEED) / 0.4 - 2 / R
    assert stop <= start <= stop + s.expect.settle_margin + 2 / R


def test_rover_short_of_goal_fails(tmp_path):
    s = synthetic_run(tmp_path)
    truth = criteria.load_truth(tmp_path / "truth.npz")
    truth["rover_pos"][-1, 0] += 0.3
    got = _by_name(criteria.evaluate(s, truth))
    assert got["rover_goal_error"].value == pytest.approx(0.3, abs=1e-3)
    assert not got["rover_goal_error"].passed


def test_wind_estimate_error_is_measured_against_truth(tmp_path):
    s = synthetic_run(tmp_path, "paper-wind")
    got = _by_name(criteria.evaluate(s, *_files(tmp_path)))
    assert got["wind_estimate_error"].value == pytest.approx(math.hypot(0.2, 0.1), rel=1e-3)
    assert got["wind_estimate_error"].passed


def test_failsafe_delay_and_touchdown(tmp_path):
    s = synthetic_run(tmp_path, "offboard-loss")
    got = _by_name(criteria.evaluate(s, *_files(tmp_path)))
    assert got["failsafe_delay"].value == pytest.approx(1.0, abs=2 / R)
    assert got["failsafe_delay"].passed
    assert got["touchdown_speed"].value == pytest.approx(0.5)
    assert got["drone_min_height"].passed  # judged only until the client stopped


def test_a_run_that_ended_early_fails_completed(tmp_path):
    s = synthetic_run(tmp_path, duration=10.0)
    got = _by_name(criteria.evaluate(s, *_files(tmp_path)))
    assert not got["completed"].passed


def _files(run_dir):
    return criteria.load_truth(run_dir / "truth.npz"), criteria.load_log(run_dir / "log.csv")


def test_plots_are_written_as_pngs(tmp_path):
    s = synthetic_run(tmp_path, "paper-wind", duration=8.0)
    made = plots.make_all(s, tmp_path)
    names = {p.name for p in made}
    assert {
        "fig5_tension_angle.png",
        "fig6_controller.png",
        "fig7_positions_attitudes.png",
    } <= names
    assert "fig9_wind_estimate.png" in names  # the adaptive controller logs its estimate
    for p in made:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
