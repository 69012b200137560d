"""The mission's own records: the tidy per-tick CSV and the fuzzy explanation log (JSONL).

Columns are fixed (docs/interfaces.md) so plots and users' scripts can rely on them. Each tick's
values are kept and formatted after the tick, in bulk, at least every ``FLUSH_EVERY_S`` (0.25)
wall seconds, every ``MAX_PENDING`` rows and at ``close``: a client that raises, is stopped
(SIGINT/SIGTERM) or stops at ``faults.mission_stop_at`` closes its logs with every row on disk; a
killed client (SIGKILL) loses at most the rows of the last 0.25 s of wall time. The
explanations are built then too, from the numbers the controller kept
(``tetherkite.mission.explain.TickExplanation``), in the same bytes as ``json`` writes the dicts.

Where it may (``tetherkite.common.writer_process.can_fork``: a one-thread POSIX process, as
``tetherkite run`` and ``mission`` are) the formatting is not done in the client at
all: each batch of kept values, at most ``BATCH_ROWS`` rows, is handed to a forked log writer
process that formats and writes it on the other core (the same bytes; the same guarantees, see
that module), while the client flies on.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Mapping

import numpy as np

from tetherkite.common.frames import swap_enu_ned
from tetherkite.common.writer_process import can_fork, started
from tetherkite.mission.explain import TickExplanation
from tetherkite.mission.log_writer import LogWriterProcess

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


#: wall seconds a written row may wait in memory before it is on disk (at most; users tail the
#: files during real-time runs, and a killed client loses no more than this)
FLUSH_EVERY_S = 0.25
#: rows held at most between flushes (a lockstep run at 20x real time writes ~250 per flush)
MAX_PENDING = 2048
#: rows per batch handed to a log writer process: small batches keep it busy beside the flight
#: (~50 kB of pickle each, within a pipe's buffer), so little is left for it at the end
BATCH_ROWS = 50
#: RunLog's ``writer`` choices
WRITERS = ("auto", "process", "inline")


class _BufferedLog:
    """A log file whose rows are kept as values at each tick and formatted in bulk after it:
    at least every ``flush_every`` wall seconds (checked at each write), every ``MAX_PENDING``
    rows and at ``close``. A client that raises, is stopped (SIGINT/SIGTERM) or reaches
    ``faults.mission_stop_at`` closes its logs and so has every row on disk; a killed one
    (SIGKILL) loses the rows of at most the last ``flush_every`` wall seconds."""

    #: the name a log writer process knows this log by (``tetherkite.mission.log_writer``)
    kind = ""

    def __init__(self, path: str | os.PathLike[str], flush_every: float = FLUSH_EVERY_S):
        self._file = open(path, "w", newline="")  # noqa: SIM115 - closed in close()
        self._pending: list = []
        self.flush_every = flush_every
        self._due = time.monotonic() + flush_every
        self._max_pending = MAX_PENDING
        self._handoff = None  # a LogWriterProcess that formats and writes the batches, if any

    def _add(self, item) -> None:
        pending = self._pending
        pending.append(item)
        if len(pending) >= self._max_pending or time.monotonic() >= self._due:
            self.flush()

    def hand_to(self, writer, batch_rows: int = MAX_PENDING) -> None:
        """From now on hand each batch of at most ``batch_rows`` rows to ``writer`` (a
        ``LogWriterProcess``, which writes and flushes the file) instead of formatting it; None:
        format them here again."""
        self._handoff, self._max_pending = writer, batch_rows

    def flush(self) -> None:
        """Format the pending rows, write them and flush the file (or hand them to the log
        writer process, which does)."""
        writer = self._handoff
        if self._pending:
            if writer is None:
                self._format(self._pending)
            else:
                writer.send(self.kind, self._pending)
            self._pending = []
        if writer is None or writer.failed is not None:
            self._file.flush()
        self._due = time.monotonic() + self.flush_every

    def _text(self, items: list) -> str:
        """The file's text of a batch of rows."""
        raise NotImplementedError

    def _format(self, items: list) -> None:
        self._file.write(self._text(items))

    def close(self) -> None:
        if not self._file.closed:
            try:
                self.flush()
            finally:
                self._file.close()


# what may be left of a row's numeric cells once their reprs are joined and None and nan removed
# (deleted from the ASCII bytes: bytes.translate is a table in C, str.translate a dict per char)
_NUMERIC_TEXT = b"0123456789.-+einf,"
# a cell holding one of ",", '"', "\r", "\n" is quoted by csv (_csv_line checks for them)


def _csv_line(row: list) -> str:
    """The line ``csv.writer`` writes for ``[_cell(v) for v in row]``, built faster.

    The numeric cells (from the fourth on) are joined from their reprs in one C call, None and
    NaN (repr "None", "nan") then emptied: exact for floats, ints and None, which is all a flight
    logs there; anything else (a numpy scalar's repr, a bool, a string) leaves characters other
    than a number's, and the row goes through ``csv.writer`` instead."""
    t, mode, armed = row[0], row[1], row[2]
    if type(t) is float and t == t and type(mode) is str and type(armed) is bool:
        first = f"{t!r},{mode},{1 if armed else 0}"  # what _cell and str make of the three
    else:
        head = [_cell(t), _cell(mode), _cell(armed)]
        head = [h if type(h) is str else str(h) for h in head]
        first = f"{head[0]},{head[1]},{head[2]}"
    rest = ",".join(map(repr, row[3:])).replace("None", "").replace("nan", "")
    # a comma in a head cell shows as a third comma; the other specials anywhere in the three
    if (
        not rest.isascii()
        or rest.encode("ascii").translate(None, _NUMERIC_TEXT)
        or first.count(",") != 2
        or '"' in first
        or "\r" in first
        or "\n" in first
    ):
        return _csv_writer_line(row)
    return f"{first},{rest}\r\n"


def _csv_writer_line(row: list) -> str:
    out = io.StringIO()
    csv.writer(out).writerow([_cell(v) for v in row])
    return out.getvalue()


class CsvLog(_BufferedLog):
    """One row per control tick; unknown column names are a programming error."""

    kind = "csv"

    def __init__(self, path: str | os.PathLike[str], flush_every: float = FLUSH_EVERY_S):
        super().__init__(path, flush_every)
        self._writer = csv.writer(self._file)
        self._writer.writerow(CSV_COLUMNS)
        self._file.flush()
        self.rows = 0

    def write(self, row: Mapping[str, object]) -> None:
        """One row; its keys must be ``CSV_COLUMNS``, missing ones are left empty."""
        unknown = row.keys() - _COLUMN_SET
        if unknown:
            raise ValueError(f"log.csv: unknown columns {sorted(unknown)}")
        get = row.get
        self.write_values([get(k) for k in CSV_COLUMNS])

    def write_values(self, values: list) -> None:
        """One row given as its cells in ``CSV_COLUMNS`` order (kept, formatted at the flush)."""
        if len(values) != len(CSV_COLUMNS):
            raise ValueError(f"log.csv: expected {len(CSV_COLUMNS)} cells, got {len(values)}")
        self.rows += 1
        self._add(values)

    def _text(self, items: list) -> str:
        return "".join([_csv_line(row) for row in items])


_NDARRAY = np.ndarray
_FLOAT64 = np.dtype(np.float64)


def _floats(v):
    """A numpy vector as a list of Python floats (the same values); anything else as it is."""
    return v.tolist() if isinstance(v, _NDARRAY) else v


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


def encode_record(record: Mapping[str, object]) -> str:
    """One JSONL line's JSON (no newline): compact, NaN and inf written as null."""
    try:
        # fast path: numpy scalars and arrays converted only where they occur
        return _ENCODER.encode(record)
    except ValueError:  # a NaN or inf somewhere: written as null
        return json.dumps(_jsonable(dict(record)), separators=(",", ":"))


_AXES = ("pitch", "yaw")


def _explanation_line(t, expl) -> str:
    """The explain.jsonl line of a tick: {"t": t, "pitch": EXPL or null, "yaw": ...}."""
    if type(t) is float and math.isfinite(t) and isinstance(expl, TickExplanation):
        texts = [expl.json_text(k) if k in expl else "null" for k in _AXES]
        if None not in texts:
            return f'{{"t":{t!r},"pitch":{texts[0]},"yaw":{texts[1]}}}'
    expl = expl or {}
    return encode_record({"t": t, "pitch": expl.get("pitch"), "yaw": expl.get("yaw")})


class JsonlLog(_BufferedLog):
    """One JSON object per line (the fuzzy decisions of each tick)."""

    kind = "jsonl"

    def __init__(self, path: str | os.PathLike[str], flush_every: float = FLUSH_EVERY_S):
        super().__init__(path, flush_every)
        self.lines = 0

    def write_explanation(self, t: float, explanation: Mapping | None) -> None:
        """One tick's line: its time and explanation (a controller's ``cmd.explanation``)."""
        self.lines += 1
        self._add((t, explanation))

    def _text(self, items: list) -> str:
        return "".join([_explanation_line(t, e) + "\n" for t, e in items])


class RunLog:
    """The client's records of a flight in ``log_dir``: ``log.csv`` (one row per tick, the
    columns of ``CSV_COLUMNS``) and ``explain.jsonl`` (the fuzzy decision of each tick).

    Each tick keeps its values; they are formatted after it, in bulk (``_BufferedLog``: on disk
    within ``FLUSH_EVERY_S`` wall seconds, and all of them once ``close`` returns), by a log
    writer process where one may be forked."""

    def __init__(
        self,
        log_dir: str | os.PathLike[str],
        flush_every: float = FLUSH_EVERY_S,
        writer: str = "auto",
    ):
        """``writer``: "process" formats and writes the rows in a helper process
        (``tetherkite.mission.log_writer``), "inline" in this one, "auto" the first where it
        may be forked (``writer_process.can_fork``). The files are the same bytes either way."""
        if writer not in WRITERS:
            raise ValueError(f"writer: expected one of {', '.join(WRITERS)}, got {writer!r}")
        if writer == "process" and not hasattr(os, "fork"):
            raise ValueError("writer: 'process' needs os.fork (POSIX); use 'auto' or 'inline'")
        self.csv = CsvLog(os.path.join(log_dir, "log.csv"), flush_every)
        self.explain = JsonlLog(os.path.join(log_dir, "explain.jsonl"), flush_every)
        self.writer: LogWriterProcess | None = None
        logs = {"csv": self.csv, "jsonl": self.explain}
        try:
            if writer == "process":  # asked for by name: no fallback
                self.writer = LogWriterProcess(logs)
            elif writer == "auto" and can_fork():
                self.writer = started(
                    lambda: LogWriterProcess(logs),
                    "mission: no log writer process ({}): logs written inline",
                )
        except BaseException:
            self.close()
            raise
        if self.writer is not None:
            for log in logs.values():
                log.hand_to(self.writer, BATCH_ROWS)

    def write(self, t: float, drone, rover, out) -> None:
        """One tick: ``drone``/``rover`` are the vehicles' states (tetherkite.mission.telemetry),
        ``out`` what the control step decided (tetherkite.mission.control_step.StepOutput)."""
        inputs, cmd, att = out.inputs, out.cmd, out.attitude
        lc = rover.last_sample
        # a sample's floats are finite (telemetry drops the rest): the plain NED -> W swap
        lc_w = swap_enu_ned(*lc.force_xyz) if lc is not None else _NAN3
        f, fr = inputs.force, inputs.force_rate
        if type(f) is _NDARRAY and f.ndim == 1 and f.dtype == _FLOAT64:
            tension = math.sqrt(f.dot(f))  # what np.linalg.norm computes, without its checks
            f = f.tolist()
        else:
            tension = float(np.linalg.norm(f))
            f = _floats(f)
        # 3-vectors as plain floats: each cell then takes the formatter's float path (same repr)
        fr = _floats(fr)
        rover_pos, rover_vel = _floats(inputs.rover_pos), _floats(inputs.rover_vel)
        drone_pos, drone_vel = _floats(inputs.drone_pos), _floats(inputs.drone_vel)
        att_m = inputs.drone_attitude
        roll_pitch = _floats(att_m) if att_m is not None else (None, None)
        angle = math.atan2(-f[2], math.hypot(f[0], f[1])) if tension > 0 else math.nan
        wind = cmd.wind_estimate if cmd is not None and cmd.wind_estimate is not None else None
        w = wind if wind is not None else (None, None, None)
        point, ref_vel = out.point, _floats(out.ref_vel)
        if cmd is not None:
            decision = (cmd.in1_pitch, cmd.in2_pitch, cmd.in1_yaw, cmd.in2_yaw)
            decision += (cmd.theta_f, cmd.psi_f)
        else:
            decision = (None,) * 6
        goal = _floats(point.pos) if point is not None else (None, None)
        # the cells in CSV_COLUMNS order
        row = [
            t,
            drone.mode,
            drone.armed,
            *rover_pos,
            *rover_vel,
            out.rover_yaw,
            *drone_pos,
            *drone_vel,
            roll_pitch[0],
            roll_pitch[1],
            inputs.drone_yaw,
            *lc_w,
            *f,
            *fr,
            tension,
            angle,
            *decision,
            out.yaw_rate,
            att[0],
            att[1],
            att[2],
            out.thrust,
            w[0],
            w[1],
            w[2],
            goal[0],
            goal[1],
            ref_vel[0],
            ref_vel[1],
        ]
        self.csv.write_values(row)
        expl = cmd.explanation if cmd is not None and cmd.explanation else None
        self.explain.write_explanation(t, expl)

    def close(self) -> None:
        try:
            try:
                try:
                    self.csv.flush()
                finally:
                    self.explain.flush()
            finally:
                # the writer process writes what it was handed (and what it could not, the
                # client writes) before the files close
                if self.writer is not None:
                    self.writer.close()
        finally:
            try:
                self.csv.close()
            finally:
                self.explain.close()


_NAN3 = [math.nan, math.nan, math.nan]
