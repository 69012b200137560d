"""`tetherkite sweep SWEEP.toml`: many runs of one scenario over axes of its fields, on Dask.

Every point (the base scenario with the sweep's overrides, tetherkite.app.sweep.spec) is
validated before anything runs; then each is a normal lockstep run without video in its own
folder ``points/<id>``, on a LocalCluster of ``--workers`` processes or on the cluster at
``--scheduler`` (tetherkite.app.sweep.execute). ``results.parquet`` and ``results.csv`` grow by one
row per finished point (tetherkite.app.sweep.results); ``--resume`` runs only the points that
have no row. At the end: the plots (tetherkite.app.sweep.plots) and the envelope table.
Exit code 0 if every point ran and passed, 1 if not, 2 if an option or the sweep is bad
(nothing written), 130 on Ctrl-C (the finished points' rows are kept).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

from tetherkite.app.sweep import results as sweep_results
from tetherkite.app.sweep.spec import (
    SweepError,
    describe,
    load_sweep,
    plan,
    points,
    validate_points,
)
from tetherkite.common import cli_options

PLAN = "sweep.json"
SCHEDULER = re.compile(r"(?:(?:tcp|tls|ucx|wss?)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(\d{1,5})")


def scheduler_address(text: str) -> str:
    """A Dask scheduler's address: ``[tcp|tls|ucx|ws|wss://]HOST:PORT``, port 1..65535."""
    m = SCHEDULER.fullmatch(text)
    if not m or not 0 < int(m.group(2)) <= 65535:
        raise argparse.ArgumentTypeError(
            f"expected a scheduler address such as tcp://HOST:8786 (port 1..65535), got {text!r}"
        )
    return text


def parser() -> argparse.ArgumentParser:
    ap = cli_options.parser("tetherkite sweep", __doc__.splitlines()[0])
    ap.add_argument("sweep", help="a packaged sweep's name (gust-envelope, smoke-sweep) or a file")
    ap.add_argument(
        "--out", type=cli_options.path, default=None, help="folder (default runs/sweep-...)"
    )
    ap.add_argument(
        "--workers", type=cli_options.workers, default=None,
        help=f"local worker processes, {cli_options.WORKERS[0]} to {cli_options.WORKERS[1]}",
    )  # fmt: skip
    ap.add_argument(
        "--scheduler", type=scheduler_address, default=None,
        help="an existing cluster: tcp://HOST:8786",
    )  # fmt: skip
    ap.add_argument("--resume", action="store_true", help="run only the points without a row")
    ap.add_argument("--video", action="store_true", help="also render each point's video")
    ap.add_argument("--no-progress", action="store_true")
    return ap


def main(argv: list[str] | None = None, *, job_fn: Callable | None = None) -> int:
    """The command; ``job_fn`` replaces the worker function (a test kills its worker with it)."""
    args = parser().parse_args(argv)
    try:
        sweep = load_sweep(args.sweep)
        pts = points(sweep)
        validate_points(pts)
    except SweepError as err:
        print(err, file=sys.stderr)
        return 2
    out = args.out or Path("runs") / f"sweep-{sweep.name}-{datetime.now():%Y%m%d-%H%M%S}"
    the_plan = plan(sweep, pts)
    if args.resume:
        old = out / PLAN
        if not old.is_file():
            print(f"{out}: --resume: expected a sweep folder with {PLAN}", file=sys.stderr)
            return 2
        if json.loads(old.read_text(encoding="utf-8")) != the_plan:
            print(f"{out}: --resume: the sweep's points changed since; use a new --out",
                  file=sys.stderr)  # fmt: skip
            return 2
    elif out.exists() and any(out.iterdir()):
        print(f"{out}: --out: expected a new or empty folder, got one with files", file=sys.stderr)
        return 2
    _write_plan(out, sweep, pts, the_plan)
    rows = {r["id"]: r for r in sweep_results.read(out)} if args.resume else {}
    todo = [p for p in pts if p.id not in rows]
    workers = max(1, args.workers or os.cpu_count() or 1)
    print(f"sweep {sweep.name}: {len(pts)} points, {len(todo)} to run -> {out}", flush=True)
    errors = _run(sweep, pts, todo, rows, out, args, workers, job_fn)
    if errors is None:
        return 130
    final_rows = list(rows.values())
    if final_rows:
        from tetherkite.app.sweep import plots as sweep_plots

        sweep_plots.make_all(sweep, final_rows, out)
        _print_envelope(sweep, final_rows, out)
    for e in errors:
        print(f"error: {e}", file=sys.stderr)
    ok = not errors and len(final_rows) == len(pts) and all(r["passed"] for r in final_rows)
    return 0 if ok else 1


def _write_plan(out: Path, sweep, pts, the_plan: dict[str, Any]) -> None:
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    (out / "points").mkdir(exist_ok=True)
    for p in pts:
        f = out / "scenarios" / f"{p.id}.toml"
        if not f.is_file():
            f.write_text(p.scenario_text, encoding="utf-8")
    (out / PLAN).write_text(json.dumps(the_plan, indent=1) + "\n", encoding="utf-8")
    shutil.copyfile(sweep.file, out / "sweep.toml")


def _run(sweep, pts, todo, rows, out: Path, args, workers: int, job_fn) -> list[str] | None:
    """Run ``todo``; rows are added to ``rows`` and the table rewritten as each finishes.
    Returns the errors, or None if interrupted."""
    from tetherkite.app.sweep import execute as sweep_exec

    by_id = {p.id: p for p in pts}
    errors: list[str] = []
    bar = _Bar(not args.no_progress, len(pts), done=len(rows),
               failed=sum(not r["passed"] for r in rows.values()))  # fmt: skip
    jobs = [
        {"id": p.id, "out": str(out.resolve()), "video": args.video,
         "scenario_text": p.scenario_text, "values": p.values, "repeat": p.repeat, "seed": p.seed}
        for p in todo
    ]  # fmt: skip

    def on_result(result: dict[str, Any]) -> None:
        p = by_id[result["id"]]
        folder = Path(result["folder"])
        local = out / "points" / p.id
        if not local.is_dir():  # the run was on another machine: keep its summary and figures
            (local / "plots").mkdir(parents=True)
            (local / "summary.json").write_text(json.dumps(result["summary"], indent=2))
            for name, data in result["figures"].items():
                (local / "plots" / name).write_bytes(data)
        job = {"id": p.id, "values": p.values, "repeat": p.repeat, "seed": p.seed}
        rel = os.path.relpath(local if local.is_dir() else folder, out)
        rows[p.id] = sweep_results.row_from_summary(
            job, result["summary"], rel, result.get("worker", ""), result.get("job_s")
        )
        sweep_results.write(out, list(rows.values()), sweep.axis_names)
        bar.advance(rows[p.id]["passed"])

    def on_error(job: dict[str, Any], err: BaseException) -> None:
        errors.append(f"{describe(by_id[job['id']])}: {type(err).__name__}: {err}")
        bar.advance(False)

    started = time.perf_counter()
    try:
        if jobs:  # a resumed sweep with nothing left starts no cluster
            with sweep_exec.dask_client(workers, args.scheduler) as client:
                fn = job_fn or sweep_exec.run_point
                sweep_exec.run_jobs(client, jobs, on_result, on_error, fn=fn)
    except KeyboardInterrupt:
        bar.close()
        print(f"interrupted: {len(rows)} of {len(pts)} points have a result; "
              f"`tetherkite sweep {args.sweep} --out {out} --resume` runs the rest",
              file=sys.stderr)  # fmt: skip
        return None
    finally:
        bar.close()
        for stale in (out / "points").glob("*.attempt-*"):  # killed attempts' leftovers
            shutil.rmtree(stale, ignore_errors=True)
    wall = time.perf_counter() - started
    if todo:
        print(f"{len(todo)} points in {wall:.1f} s on {args.scheduler or f'{workers} workers'} "
              f"({60.0 * len(todo) / wall:.1f} points/min)", flush=True)  # fmt: skip
    return errors


class _Bar:
    """A rich progress bar over points: done, failed, elapsed and the ETA."""

    def __init__(self, enabled: bool, total: int, done: int = 0, failed: int = 0):
        self.progress = None
        self.failed = failed
        if not enabled:
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.progress = Progress(
            TextColumn("points"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("failed {task.fields[failed]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
        )
        self.task = self.progress.add_task("sweep", total=total, completed=done, failed=failed)
        self.progress.start()

    def advance(self, passed: bool) -> None:
        self.failed += 0 if passed else 1
        if self.progress is not None:
            self.progress.update(self.task, advance=1, failed=self.failed)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None


def _print_envelope(sweep, rows: list[dict[str, Any]], out: Path) -> None:
    from tetherkite.app.sweep import plots as sweep_plots

    env = sweep_plots.envelope(sweep, rows)
    if env is None:
        return
    x, y, by, table = env
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"largest {x} up to which every point passed; columns: {y}")
    t.add_column(by or "-")
    ys = sorted({k[1] for k in table})
    for yv in ys:
        t.add_column(_fmt(yv))
    for b in sorted({k[0] for k in table}, key=str):
        t.add_row(str(b), *(_fmt(table.get((b, yv))) for yv in ys))
    Console().print(t)


def _fmt(v: Any) -> str:
    if v is None:
        return "none"
    return f"{v:g}" if isinstance(v, float | int) else str(v)
