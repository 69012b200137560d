"""The sweep's results table: one row per finished point, as Parquet and CSV, each written
atomically (a temporary file in the same folder, then ``os.replace``) so a reader never sees a
half-written table and a killed sweep leaves the last complete one."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

PARQUET, CSV = "results.parquet", "results.csv"
#: columns every row has, before the axes and criteria
FIXED = ["id", "repeat", "seed", "passed", "wall_s", "job_s", "folder", "worker", "problems"]


def row_from_summary(
    point: dict[str, Any],
    summary: dict[str, Any],
    folder: str,
    worker: str = "",
    job_s: float | None = None,
) -> dict:
    """A results row: the point's axes values, seed, passed, every criterion's value (and
    whether it passed, as ``<name>_passed``), the run's wall time (``wall_s``: sim and client;
    ``job_s``: the worker's whole job), its folder and the Dask worker that ran it."""
    row: dict[str, Any] = {
        "id": point["id"],
        "repeat": point["repeat"],
        "seed": point["seed"],
        "passed": bool(summary.get("passed", False)),
        "wall_s": float(summary.get("wall_s") or 0.0),
        "job_s": job_s,
        "folder": folder,
        "worker": worker,
        "problems": "; ".join(summary.get("problems", [])),
    }
    row.update(point["values"])
    for c in summary.get("criteria", []):
        row[c["name"]] = _cell(c.get("value"))
        row[f"{c['name']}_passed"] = bool(c.get("passed"))
    return row


def _cell(v: Any) -> Any:
    """Criterion values as one column type: numbers as float, lists/others as JSON text."""
    if v is None:
        return None
    if isinstance(v, bool | int | float):
        return float(v)
    return json.dumps(v)


def columns(rows: list[dict[str, Any]], axes: list[str]) -> list[str]:
    cols = FIXED[:2] + axes + FIXED[2:]
    for r in rows:
        cols += [k for k in r if k not in cols]
    return cols


def write(out: Path, rows: list[dict[str, Any]], axes: list[str]) -> None:
    """Both files, atomically, rows sorted by point id."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["id"])
    cols = columns(rows, axes)
    table = pa.Table.from_pydict({c: [r.get(c) for r in rows] for c in cols})
    for name, writer in ((PARQUET, pq.write_table), (CSV, pacsv.write_csv)):
        tmp = out / f".{name}.tmp-{os.getpid()}"
        writer(table, str(tmp))
        os.replace(tmp, out / name)


def read(out: Path) -> list[dict[str, Any]]:
    """The rows already written (none if there is no table yet)."""
    f = out / PARQUET
    if not f.is_file():
        return []
    import pyarrow.parquet as pq

    return pq.read_table(str(f)).to_pylist()
