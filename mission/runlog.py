"""The mission's own records: the tidy per-tick CSV (``log.csv``) and the fuzzy explanations
(``explain.jsonl``).

Columns and keys are fixed (docs/interfaces.md) so plots and users' scripts can rely on them:
``log.csv`` through ``csv.DictWriter``, a missing value (None, NaN) an empty cell, a flag 0 or 1;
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
from collections.abc import Mapping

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


def _cell(value):
    """A CSV cell: None and NaN empty, a flag 0 or 1, a number as Python writes it."""
    if isinstance(value, np.generic):
        value = value.item()  # numpy's scalars as Python's (np.float64's str is far slower)
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


class CsvLog:
    """``log.csv``: the header, then one row per control tick; unknown columns are an error."""

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "w", newline="")  # noqa: SIM115 - closed in close()
        self._writer = csv.DictWriter(self._file, fieldnames=CSV_COLUMNS, extrasaction="raise")
        self._writer.writeheader()
        self.rows = 0

    def write(self, row: Mapping[str, object]) -> None:
        """One row; its keys must be ``CSV_COLUMNS``, missing ones are left empty."""
        try:
            self._writer.writerow({k: _cell(v) for k, v in row.items()})
        except ValueError as err:  # DictWriter's "dict contains fields not in fieldnames"
            raise ValueError(f"log.csv: unknown columns: {err}") from None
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


def _xyz(prefix: str, v) -> dict[str, object]:
    """Columns ``prefix``x, y, z of a 3-vector (None: empty)."""
    x, y, z = (None, None, None) if v is None else v
    return {f"{prefix}x": x, f"{prefix}y": y, f"{prefix}z": z}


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
        f = np.asarray(inputs.force, dtype=float)
        tension = float(np.linalg.norm(f))
        angle = math.atan2(-f[2], math.hypot(f[0], f[1])) if tension > 0 else None
        roll_pitch = inputs.drone_attitude if inputs.drone_attitude is not None else (None, None)
        has_cmd = cmd is not None
        point = out.point
        row = {
            "t": t,
            "drone_mode": drone.mode,
            "armed": drone.armed,
            **_xyz("rover_", inputs.rover_pos),
            **_xyz("rover_v", inputs.rover_vel),
            "rover_yaw": out.rover_yaw,
            **_xyz("drone_", inputs.drone_pos),
            **_xyz("drone_v", inputs.drone_vel),
            "drone_roll": roll_pitch[0],
            "drone_pitch": roll_pitch[1],
            "drone_yaw": inputs.drone_yaw,
            **_xyz("loadcell_", ned_to_enu(lc.force_xyz) if lc is not None else None),
            **_xyz("fm_", f),
            **_xyz("fm_rate_", inputs.force_rate),
            "tension": tension,
            "tether_angle": angle,
            "in1_pitch": cmd.in1_pitch if has_cmd else None,
            "in2_pitch": cmd.in2_pitch if has_cmd else None,
            "in1_yaw": cmd.in1_yaw if has_cmd else None,
            "in2_yaw": cmd.in2_yaw if has_cmd else None,
            "theta_f": cmd.theta_f if has_cmd else None,
            "psi_f": cmd.psi_f if has_cmd else None,
            "yaw_rate_d": out.yaw_rate,
            "roll_d": att[0],
            "pitch_d": att[1],
            "yaw_d": att[2],
            "thrust": out.thrust,
            **_xyz("wind_est_", cmd.wind_estimate if has_cmd else None),
            "rover_goal_x": point.pos[0] if point is not None else None,
            "rover_goal_y": point.pos[1] if point is not None else None,
            "rover_cmd_vx": out.ref_vel[0],
            "rover_cmd_vy": out.ref_vel[1],
        }
        self.csv.write(row)
        expl = cmd.explanation if has_cmd and cmd.explanation else {}
        self.explain.write({"t": t, "pitch": expl.get("pitch"), "yaw": expl.get("yaw")})

    def close(self) -> None:
        """Flush and close both files (each closed even if the other fails)."""
        try:
            self.csv.close()
        finally:
            self.explain.close()
