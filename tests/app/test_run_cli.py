"""`tetherkite run` and `tetherkite check`: exit codes, nothing written on a bad scenario, and
the run folder of a real (short) sim + mission run over UDP."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tetherkite.app.run import check
from tetherkite.app.run import command as run
from tetherkite.app.video import command as video

BAD = Path(__file__).parents[1] / "data" / "bad_scenarios"


@pytest.mark.parametrize("name", ["tether-negative-stiffness", "unknown-top-key", "not-toml"])
@pytest.mark.slow
def test_run_exits_2_on_a_bad_file_and_writes_nothing(smoke_run, tmp_path, capsys, name):
    out = tmp_path / "run"
    assert run.main([str(BAD / f"{name}.toml"), "--out", str(out), "--no-progress"]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert f"{BAD / name}.toml: " in err
    # positive control: a good scenario's run, asked the same way, writes its --out
    assert (smoke_run[0] / "summary.json").is_file()


def test_run_refuses_a_folder_with_files(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    assert run.main(["smoke", "--out", str(tmp_path), "--no-progress"]) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_free_ports_are_distinct_and_bindable():
    import socket

    ports = run.free_udp_ports(4)
    assert len(set(ports)) == 4
    for port in ports:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", port))


def test_commands_follow_the_interface_contract(tmp_path):
    sim, mission = run.commands(tmp_path / "scenario.toml", tmp_path, [1, 2, 3, 4])
    assert sim[3:5] == ["sim", str(tmp_path / "scenario.toml")]
    assert "--lockstep" in sim and "--progress" in sim
    assert sim[sim.index("--drone-ports") + 1] == "1,2"
    assert sim[sim.index("--rover-ports") + 1] == "3,4"
    assert mission[mission.index("--drone") + 1] == "udpin:127.0.0.1:1"
    assert mission[mission.index("--rover") + 1] == "udpin:127.0.0.1:3"
    assert mission[mission.index("--log-dir") + 1] == str(tmp_path)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """One real `tetherkite run smoke` (video included) for the tests of its run folder."""
    out = tmp_path_factory.mktemp("e2e") / "smoke"
    cmd = [sys.executable, "-m", "tetherkite", "run", "smoke", "--out", str(out),
           "--video-size", "160x120", "--video-fps", "5", "--no-progress"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ))
    return out, proc


@pytest.mark.slow
def test_run_folder_holds_every_artifact(smoke_run):
    out, proc = smoke_run
    for name in ("scenario.toml", "telemetry.tlog", "log.csv", "explain.jsonl", "truth.npz",
                 "summary.json", "video.mp4", "poster.png"):  # fmt: skip
        assert (out / name).is_file(), f"{name} missing; stderr: {proc.stderr[-2000:]}"
    assert {"fig5_tension_angle.png", "fig6_controller.png", "fig7_positions_attitudes.png"} <= {
        p.name for p in (out / "plots").glob("*.png")
    }
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == (0 if summary["passed"] else 1), proc.stderr[-2000:]
    for c in summary["criteria"]:
        assert {"name", "value", "limit", "passed"} <= set(c)


@pytest.mark.slow
def test_log_csv_has_the_contract_columns_and_one_row_per_tick(smoke_run):
    from tetherkite.mission.runlog import CSV_COLUMNS

    out, _ = smoke_run
    with open(out / "log.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    # smoke: 6 s at 50 Hz -> ticks 0..300 (the last tick may end the run before it is logged)
    assert 299 <= len(rows) - 1 <= 301
    t = np.array([float(r[0]) for r in rows[1:]])
    assert np.allclose(np.diff(t), 1 / 50, atol=1e-6)


@pytest.mark.slow
def test_tlog_parses_and_holds_both_vehicles(smoke_run):
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    out, _ = smoke_run
    log = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    systems, types = set(), set()
    while (msg := log.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            continue
        systems.add(msg.get_srcSystem())
        types.add(msg.get_type())
    assert {1, 2} <= systems  # drone and rover
    assert {"HEARTBEAT", "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED"} <= types


@pytest.mark.slow
def test_videos_decode_with_the_expected_frame_count_and_size(smoke_run):
    out, _ = smoke_run
    with np.load(out / "truth.npz") as truth:
        t = truth["t"]
    expected = video.frame_count(float(t[-1] - t[0]), 5)
    assert not (out / "video.webm").exists()  # WebM only with --webm
    for name in ("video.mp4",):
        cap = cv2.VideoCapture(str(out / name))
        n, shape = 0, None
        while True:
            ok, img = cap.read()
            if not ok:
                break
            n, shape = n + 1, img.shape
        assert n == expected, name
        assert shape == (120, 160, 3), name


@pytest.mark.slow
def test_check_exits_2_on_a_bad_file_else_its_exit_code_follows_the_criteria(tmp_path, capsys):
    out = tmp_path / "check"
    bad = str(BAD / "control-rate-zero.toml")
    assert check.main(["smoke", bad, "--out", str(out)]) == 2
    assert not out.exists()
    assert "rates.control_hz: must be > 0, got 0" in capsys.readouterr().err
    # positive control, and the good case: without the bad file the same check runs and writes
    rc = check.main(["smoke", "--out", str(out)])
    (summary_file,) = out.glob("*/summary.json")
    summary = json.loads(summary_file.read_text())
    assert rc == (0 if summary["passed"] else 1)


def test_run_refuses_a_scenario_whose_drone_starts_on_the_ground(tmp_path):
    """`ground-start` is flown by external clients; tetherkite's own client only takes over a
    drone already in the air, so `tetherkite run` says so instead of flying an hour of nothing."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "tetherkite", "run", "ground-start", "--out", str(out)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "autopilot.start_airborne: must be true for tetherkite run" in proc.stderr
    assert not out.exists()


@pytest.mark.timeout(120)
@pytest.mark.slow
def test_a_video_that_fails_ends_the_run_with_exit_3_and_the_flights_files_kept(
    tmp_path, monkeypatch, capsys
):
    from tests.app.test_plots_criteria import synthetic_run

    def fly(scenario, run_dir, on_progress=None):  # the flight, as its files (cheap)
        synthetic_run(run_dir, "smoke")
        return {"sim_rc": 0, "mission_rc": 0, "wall_s": 0.1}

    said = "video.mp4: encoding failed: the encoder thread ended"

    def render(*_a, **_k):
        raise video.EncodeError(said)

    monkeypatch.setattr(run, "run_in_process", fly)
    monkeypatch.setattr(video, "render_video", render)
    out = tmp_path / "run"
    assert run.main(["smoke", "--out", str(out), "--no-progress"]) == 3
    for name in ("scenario.toml", "truth.npz", "log.csv", "summary.json", "report.html"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert (
        summary["video_error"]
        == "EncodeError: video.mp4: encoding failed: the encoder thread ended"
    )
    assert summary["criteria"]  # judged as any run
    assert "video failed" in capsys.readouterr().out


def test_a_note_shared_by_several_criteria_is_printed_once_at_80_columns(monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "80")
    shared = "from 15.72 s (2 s after the rover stopped)"
    criteria = [
        {"name": f"criterion_{k}", "value": 0.01, "limit": 0.1, "passed": True, "note": shared}
        for k in range(4)
    ] + [{"name": "touchdown_speed", "value": 0.5, "limit": 1, "passed": True, "note": "at 30 s"}]
    run.print_summary({"scenario": "x", "criteria": criteria, "passed": True}, Path("r"))
    out = capsys.readouterr().out
    assert out.count(shared) == 1 and f"[1] {shared}" in out
    assert out.count("[1]") == 5  # each row points at it
    assert "at 30 s" in out  # a note of one criterion stays in its row
    assert max(len(line) for line in out.splitlines()) <= 80
