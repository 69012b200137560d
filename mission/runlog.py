"""The mission's own records: the tidy per-tick CSV (``log.csv``) and the fuzzy explanations
(``explain.jsonl``).

Columns and keys are fixed (docs/interfaces.md) so plots and users' scripts can rely on them:
``log.csv`` through ``csv.writer``, one list of cells per tick in the order of ``CSV_COLUMNS``, a
missing value (None, NaN) an empty cell, a flag 0 or 1, a number as Python writes it;
``explain.jsonl`` one compact ``json.dumps`` line per tick, a non-finite number written as null.
Both are ordinary buffered files, written by the client as each tick ends: a client that raises,
is stopped or reaches ``faults.mission_stop_at`` closes them (``RunLog.close``, in the client's
``finally``) with every row on disk; a killed one loses at most what the buffer held.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence

import numpy as np

from tetherkite.common.frames import ned_to_enu

CSV_COLUMNS: tuple[str, ...] = (
    "t",
    "drone_mode",
    "armed",
    "rover_x",
    "rover_y",
    "rover_z",
    "rover_vx",
    "rover_vy",
    "rover_vz",
    "rover_yaw",
    "drone_x",
    "drone_y",
    "drone_z",
    "drone_vx",
    "drone_vy",
    "drone_vz",
    "drone_roll",
    "drone_pitch",
    "drone_yaw",
    "loadcell_x",
    "loadcell_y",
    "loadcell_z",
    "fm_x",
    "fm_y",
    "fm_z",
    "fm_rate_x",
    "fm_rate_y",
    "fm_rate_z",
    "tension",
    "tether_angle",
    "in1_pitch",
    "in2_pitch",
    "in1_yaw",
    "in2_yaw",
    "theta_f",
    "psi_f",
    "yaw_rate_d",
    "roll_d",
    "pitch_d",
    "yaw_d",
    "thrust",
    "wind_est_x",
    "wind_est_y",
    "wind_est_z",
    "rover_goal_x",
    "rover_goal_y",
    "rover_cmd_vx",
    "rover_cmd_vy",
)


class CsvLog:
    """``log.csv``: the header, then one row per control tick, its cells in column order."""

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "w", newline="")  # noqa: SIM115 - closed in close()
        self._writer = csv.writer(self._file)
        self._writer.writerow(CSV_COLUMNS)
        self.rows = 0

    def write(self, row: Sequence[object]) -> None:
        """One row: a value per column of ``CSV_COLUMNS``, Python's str, int, float or None (a
        numpy scalar would be written as its repr, ``np.float64(...)``)."""
        if len(row) != len(CSV_COLUMNS):
            raise ValueError(f"log.csv: expected {len(CSV_COLUMNS)} cells, got {len(row)}")
        # a NaN (the one value unequal to itself) is missing: an empty cell, as None is
        self._writer.writerow([None if v != v else v for v in row])
        self.rows += 1

    def close(self) -> None:
        self._file.close()


def _jsonable(obj):
    """``obj`` with numpy values as Python ones and NaN, inf as None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer | np.bool_):
        return obj.item()
    return obj


def json_line(record: Mapping[str, object]) -> str:
    """``record`` as one compact JSON line (no newline); a NaN or inf is written as null."""
    try:
        return json.dumps(record, separators=(",", ":"), allow_nan=False, default=_jsonable)
    except ValueError:  # a non-finite number: JSON has none
        return json.dumps(_jsonable(record), separators=(",", ":"))


class JsonlLog:
    """``explain.jsonl``: one JSON object per line."""

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "w")  # noqa: SIM115 - closed in close()
        self.lines = 0

    def write(self, record: Mapping[str, object]) -> None:
        self._file.write(json_line(record) + "\n")
        self.lines += 1

    def close(self) -> None:
        self._file.close()


def _xyz(v) -> list:
    """The three cells of a 3-vector (None: three empty ones)."""
    return [None, None, None] if v is None else np.asarray(v, dtype=float).tolist()


def _num(x) -> float | None:
    """A cell of a number that may be missing (None)."""
    return None if x is None else float(x)


class RunLog:
    """The client's records of a flight in ``log_dir``: ``log.csv`` (one row per tick, the
    columns of ``CSV_COLUMNS``) and ``explain.jsonl`` (the fuzzy decision of each tick)."""

    def __init__(self, log_dir: str | os.PathLike[str]):
        self.csv = CsvLog(os.path.join(log_dir, "log.csv"))
        try:
            self.explain = JsonlLog(os.path.join(log_dir, "explain.jsonl"))
        except BaseException:
            self.csv.close()
            raise

    def write(self, t: float, drone, rover, out) -> None:
        """One tick: ``drone``/``rover`` are the vehicles' states (tetherkite.mission.telemetry),
        ``out`` what the control step decided (tetherkite.mission.control_step.StepOutput)."""
        inputs, cmd, att = out.inputs, out.cmd, out.attitude
        lc = rover.last_sample
        f = inputs.force.tolist()
        tension = math.hypot(*f)
        angle = math.atan2(-f[2], math.hypot(f[0], f[1])) if tension > 0 else None
        att_now = inputs.drone_attitude
        roll_pitch = [None, None] if att_now is None else np.asarray(att_now[:2], float).tolist()
        if cmd is None:
            decision, wind = [None] * 6, None
        else:
            decision = [cmd.in1_pitch, cmd.in2_pitch, cmd.in1_yaw, cmd.in2_yaw]
            decision = [float(v) for v in (*decision, cmd.theta_f, cmd.psi_f)]
            wind = cmd.wind_estimate
        goal = [None, None] if out.point is None else out.point.pos[:2]
        row = [  # the order of CSV_COLUMNS
            t,
            drone.mode,
            int(drone.armed),
            *_xyz(inputs.rover_pos),
            *_xyz(inputs.rover_vel),
            _num(out.rover_yaw),
            *_xyz(inputs.drone_pos),
            *_xyz(inputs.drone_vel),
            *roll_pitch,
            _num(inputs.drone_yaw),
            *_xyz(ned_to_enu(lc.force_xyz) if lc is not None else None),
            *f,
            *_xyz(inputs.force_rate),
            tension,
            angle,
            *decision,
            _num(out.yaw_rate),
            *(float(a) for a in att),
            float(out.thrust),
            *_xyz(wind),
            *(_num(g) for g in goal),
            *np.asarray(out.ref_vel, dtype=float).tolist(),
        ]
        self.csv.write(row)
        expl = cmd.explanation if cmd is not None and cmd.explanation else {}
        self.explain.write({"t": t, "pitch": expl.get("pitch"), "yaw": expl.get("yaw")})

    def close(self) -> None:
        """Flush and close both files (each closed even if the other fails)."""
        try:
            self.csv.close()
        finally:
            self.explain.close()
