"""The run log's files as their readers meet them: log.csv parsed by the csv module with the
columns of docs/interfaces.md and empty cells for missing values, explain.jsonl one JSON object
per line with the documented keys, and every row on disk once the log is closed, also when the
client fails mid-flight."""

import csv
import json
import math

import numpy as np
import pytest

from tetherkite.mission import runlog
from tetherkite.mission.config import MissionConfig
from tetherkite.mission.control_step import ControlStep
from tetherkite.mission.telemetry import LoadCellSample, VehicleState

EXPL_KEYS = {
    "inputs",
    "memberships",
    "activation",
    "top_rules",
    "output_sets",
    "output_term",
    "output",
    "sentence",
}


def _vehicles(t: float) -> tuple[VehicleState, VehicleState]:
    """A drone on its tether above a rover, in OFFBOARD, as their telemetry reports them."""
    drone = VehicleState(sysid=1, base_mode=128, custom_mode=6 << 16)  # armed, OFFBOARD
    drone.roll, drone.pitch, drone.yaw = 0.0, -0.1, 1.5707963
    drone.pos_xyz, drone.vel_xyz = (0.0, 1.8, -5.0), (0.01, -0.02, 0.0)
    drone.params["MPC_THR_HOVER"] = 0.5
    rover = VehicleState(sysid=2, base_mode=128, custom_mode=6 << 16)
    rover.roll, rover.pitch, rover.yaw = 0.0, 0.0, 1.5707963
    rover.pos_xyz, rover.vel_xyz = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    sample = LoadCellSample(t, (0.0, 1.37, -3.76))  # the tether pulls the rover up and east
    rover.pending_samples.append(sample)
    rover.last_sample = sample
    return drone, rover


def _fly(log: runlog.RunLog, ticks: int) -> None:
    """``ticks`` control ticks of a ControlStep logged as the client logs them: the first
    before the vehicles are asked for control (no command yet), the rest with the force loop."""
    step = ControlStep(MissionConfig())
    for k in range(ticks):
        t = k / 50
        drone, rover = _vehicles(t)
        step.absorb(rover.take_samples())
        out = step.step(t, drone, rover, started=k > 0, path_t=t, fresh=True)
        log.write(t, drone, rover, out)


def _rows(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == runlog.CSV_COLUMNS
        return list(reader)


def test_log_csv_has_the_documented_columns_and_empty_cells_for_missing_values(tmp_path):
    log = runlog.RunLog(tmp_path)
    _fly(log, 5)
    log.close()
    rows = _rows(tmp_path / "log.csv")
    assert len(rows) == 5
    first, later = rows[0], rows[1:]
    # before the force loop runs there is no decision: its cells are empty, not "None" or "nan"
    for name in ("in1_pitch", "in2_pitch", "in1_yaw", "in2_yaw", "theta_f", "psi_f"):
        assert first[name] == "", name
    for row in rows:
        assert row["drone_mode"] == "OFFBOARD" and row["armed"] == "1"
        # the fuzzy controller has no wind estimator: its columns stay empty
        assert row["wind_est_x"] == row["wind_est_y"] == row["wind_est_z"] == ""
        for name in ("t", "drone_x", "loadcell_y", "fm_x", "tension", "thrust"):
            assert math.isfinite(float(row[name])), name
    for row in later:
        assert math.isfinite(float(row["theta_f"])) and math.isfinite(float(row["in1_yaw"]))
    # the load cell's NED sample in W (east, north, up) and F^m = -(load cell), as documented
    assert [float(first[f"loadcell_{a}"]) for a in "xyz"] == [1.37, 0.0, 3.76]
    fm = np.array([float(rows[-1][f"fm_{a}"]) for a in "xyz"])
    assert np.allclose(fm, [-1.37, 0.0, -3.76], atol=1e-6)
    assert float(rows[-1]["tension"]) == pytest.approx(np.linalg.norm(fm))


def test_cells_round_trip_and_odd_values(tmp_path):
    log = runlog.CsvLog(tmp_path / "log.csv")
    values = [0.1, "A,B", 1, 1 / 3, math.nan, None, -0.0, 1e-300, math.inf, 0.5, 7]
    log.write(values + [None] * (len(runlog.CSV_COLUMNS) - len(values)))
    log.close()
    (row,) = _rows(tmp_path / "log.csv")
    assert row["drone_mode"] == "A,B" and row["armed"] == "1"
    assert float(row["rover_x"]) == 1 / 3  # the shortest repr: the same double back
    assert row["rover_y"] == row["rover_z"] == "" and row["drone_y"] == ""
    assert row["rover_vx"] == "-0.0" and float(row["rover_vy"]) == 1e-300
    assert row["rover_vz"] == "inf" and row["rover_yaw"] == "0.5" and row["drone_x"] == "7"


def test_a_row_of_the_wrong_length_is_refused(tmp_path):
    log = runlog.CsvLog(tmp_path / "log.csv")
    with pytest.raises(ValueError, match="cells"):
        log.write([1.0, 2.0])
    log.close()


def test_explain_jsonl_lines_parse_with_the_documented_keys(tmp_path):
    log = runlog.RunLog(tmp_path)
    _fly(log, 4)
    log.close()
    lines = (tmp_path / "explain.jsonl").read_text().splitlines()
    assert len(lines) == 4
    records = [json.loads(line) for line in lines]
    assert records[0] == {"t": 0.0, "pitch": None, "yaw": None}  # no decision yet
    for k, rec in enumerate(records[1:], start=1):
        assert set(rec) == {"t", "pitch", "yaw"} and rec["t"] == k / 50
        for axis in ("pitch", "yaw"):
            e = rec[axis]
            assert set(e) == EXPL_KEYS
            assert np.array(e["activation"]).shape == (5, 5)
            assert list(e["memberships"]["input1"]) == ["NL", "NM", "Z", "PM", "PL"]
            assert len(e["top_rules"]) == 3 and e["output_term"] in e["output_sets"]
    # compact, as the report and the video read it
    assert lines[0] == '{"t":0.0,"pitch":null,"yaw":null}'


def test_non_finite_numbers_are_written_as_null(tmp_path):
    log = runlog.JsonlLog(tmp_path / "explain.jsonl")
    log.write({"t": 1.0, "pitch": {"x": math.inf, "v": np.array([math.nan, 2.0])}, "yaw": None})
    log.close()
    line = (tmp_path / "explain.jsonl").read_text()
    assert line == '{"t":1.0,"pitch":{"x":null,"v":[null,2.0]},"yaw":null}\n'
    assert json.loads(line)["pitch"]["v"] == [None, 2.0]


def test_every_row_on_disk_when_the_client_fails_mid_flight(tmp_path):
    """The client closes its run log in a finally (OffboardMission.close): the rows of the
    ticks before the failure are all there."""
    log = runlog.RunLog(tmp_path)
    with pytest.raises(RuntimeError):
        try:
            _fly(log, 30)
            raise RuntimeError("a tick failed")
        finally:
            log.close()
    assert len(_rows(tmp_path / "log.csv")) == 30
    assert len((tmp_path / "explain.jsonl").read_text().splitlines()) == 30
