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


def _cell(value) -> str | int | float:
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
        self._writer = csv.DictWriter(self._file, fieldnames=CSV_COLUMNS, extrasaction="raise")
        self._writer.writeheader()
        self.rows = 0

    def write(self, row: Mapping[str, object]) -> None:
        self._writer.writerow({k: _cell(v) for k, v in row.items()})
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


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


class JsonlLog:
    """One JSON object per line (the fuzzy decisions of each tick)."""

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "w")  # noqa: SIM115 - closed in close()
        self.lines = 0

    def write(self, record: Mapping[str, object]) -> None:
        try:
            # fast path: numpy scalars and arrays converted only where they occur
            line = json.dumps(
                record, separators=(",", ":"), default=_numpy_default, allow_nan=False
            )
        except ValueError:  # a NaN or inf somewhere: written as null
            line = json.dumps(_jsonable(dict(record)), separators=(",", ":"))
        self._file.write(line + "\n")
        self._file.flush()
        self.lines += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
