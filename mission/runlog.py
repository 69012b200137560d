"""The mission's own records: the tidy per-tick CSV and the fuzzy explanation log (JSONL).

Columns are fixed (docs/interfaces.md) so plots and users' scripts can rely on them. Rows are
flushed as they are written: a killed client leaves every completed tick on disk.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping

import numpy as np

from tetherkite.mission.control_step import world_vector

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


_COLUMN_SET = frozenset(CSV_COLUMNS)


def _cell(value) -> str | int | float:
    if type(value) is float:  # the common case first: most cells are plain floats
        return "" if value != value else repr(value)
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return int(value)
    if isinstance(value, float | np.floating):
        return "" if math.isnan(value) else repr(float(value))
    return value


class CsvLog:
    """One row per control tick; unknown column names are a programming error."""

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "w", newline="")  # noqa: SIM115 - closed in close()
        self._writer = csv.writer(self._file)
        self._writer.writerow(CSV_COLUMNS)
        self.rows = 0

    def write(self, row: Mapping[str, object]) -> None:
        """One row; its keys must be ``CSV_COLUMNS``, missing ones are left empty."""
        unknown = row.keys() - _COLUMN_SET
        if unknown:
            raise ValueError(f"log.csv: unknown columns {sorted(unknown)}")
        get = row.get
        self._writer.writerow([_cell(get(k)) for k in CSV_COLUMNS])
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def _floats(v):
    """A numpy vector as a list of Python floats (the same values); anything else as it is."""
    return v.tolist() if isinstance(v, np.ndarray) else v


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.floating | float):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _numpy_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


# json.dumps builds an encoder per call; one, built once, writes the same bytes
_ENCODER = json.JSONEncoder(separators=(",", ":"), default=_numpy_default, allow_nan=False)


class JsonlLog:
    """One JSON object per line (the fuzzy decisions of each tick)."""

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "w")  # noqa: SIM115 - closed in close()
        self.lines = 0

    def write(self, record: Mapping[str, object]) -> None:
        try:
            # fast path: numpy scalars and arrays converted only where they occur
            line = _ENCODER.encode(record)
        except ValueError:  # a NaN or inf somewhere: written as null
            line = json.dumps(_jsonable(dict(record)), separators=(",", ":"))
        self._file.write(line + "\n")
        self._file.flush()
        self.lines += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


class RunLog:
    """The client's records of a flight in ``log_dir``: ``log.csv`` (one row per tick, the
    columns of ``CSV_COLUMNS``) and ``explain.jsonl`` (the fuzzy decision of each tick)."""

    def __init__(self, log_dir: str | os.PathLike[str]):
        self.csv = CsvLog(os.path.join(log_dir, "log.csv"))
        self.explain = JsonlLog(os.path.join(log_dir, "explain.jsonl"))

    def write(self, t: float, drone, rover, out) -> None:
        """One tick: ``drone``/``rover`` are the vehicles' states (tetherkite.mission.telemetry),
        ``out`` what the control step decided (tetherkite.mission.control_step.StepOutput)."""
        inputs, cmd, att = out.inputs, out.cmd, out.attitude
        lc = rover.last_sample
        lc_w = world_vector(lc.force_ned) if lc is not None else np.full(3, np.nan)
        f, fr = inputs.force, inputs.force_rate
        tension = float(np.linalg.norm(f))
        # 3-vectors as plain floats: each cell then takes _cell's first branch (same repr)
        f, fr, lc_w = _floats(f), _floats(fr), _floats(lc_w)
        rover_pos, rover_vel = _floats(inputs.rover_pos), _floats(inputs.rover_vel)
        drone_pos, drone_vel = _floats(inputs.drone_pos), _floats(inputs.drone_vel)
        roll_pitch = inputs.drone_attitude if inputs.drone_attitude is not None else (None, None)
        angle = math.atan2(-f[2], math.hypot(f[0], f[1])) if tension > 0 else math.nan
        wind = cmd.wind_estimate if cmd is not None and cmd.wind_estimate is not None else None
        w = wind if wind is not None else (None, None, None)
        point, ref_vel = out.point, out.ref_vel
        row = {
            "t": t,
            "drone_mode": drone.mode,
            "armed": drone.armed,
            "rover_x": rover_pos[0],
            "rover_y": rover_pos[1],
            "rover_z": rover_pos[2],
            "rover_vx": rover_vel[0],
            "rover_vy": rover_vel[1],
            "rover_vz": rover_vel[2],
            "rover_yaw": out.rover_yaw,
            "drone_x": drone_pos[0],
            "drone_y": drone_pos[1],
            "drone_z": drone_pos[2],
            "drone_vx": drone_vel[0],
            "drone_vy": drone_vel[1],
            "drone_vz": drone_vel[2],
            "drone_roll": roll_pitch[0],
            "drone_pitch": roll_pitch[1],
            "drone_yaw": inputs.drone_yaw,
            "loadcell_x": lc_w[0],
            "loadcell_y": lc_w[1],
            "loadcell_z": lc_w[2],
            "fm_x": f[0],
            "fm_y": f[1],
            "fm_z": f[2],
            "fm_rate_x": fr[0],
            "fm_rate_y": fr[1],
            "fm_rate_z": fr[2],
            "tension": tension,
            "tether_angle": angle,
            "in1_pitch": cmd.in1_pitch if cmd else None,
            "in2_pitch": cmd.in2_pitch if cmd else None,
            "in1_yaw": cmd.in1_yaw if cmd else None,
            "in2_yaw": cmd.in2_yaw if cmd else None,
            "theta_f": cmd.theta_f if cmd else None,
            "psi_f": cmd.psi_f if cmd else None,
            "yaw_rate_d": out.yaw_rate,
            "roll_d": att[0],
            "pitch_d": att[1],
            "yaw_d": att[2],
            "thrust": out.thrust,
            "wind_est_x": w[0],
            "wind_est_y": w[1],
            "wind_est_z": w[2],
            "rover_goal_x": point.pos[0] if point is not None else None,
            "rover_goal_y": point.pos[1] if point is not None else None,
            "rover_cmd_vx": ref_vel[0],
            "rover_cmd_vy": ref_vel[1],
        }
        self.csv.write(row)
        expl = cmd.explanation if cmd is not None and cmd.explanation else {}
        self.explain.write({"t": t, "pitch": expl.get("pitch"), "yaw": expl.get("yaw")})

    def close(self) -> None:
        self.csv.close()
        self.explain.close()
