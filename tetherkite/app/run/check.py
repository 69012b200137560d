"""`tetherkite check [SCENARIO...]`: run many scenarios in parallel and print a pass/fail table.

Each scenario is a full `tetherkite run` (without video: the check is about the criteria) in
its own worker process, with its own free UDP ports, so runs never collide. With no scenario
given it runs every packaged scenario except those in ``NOT_CHECKED`` (each with its reason).
Exit code 0 if all passed, 1 if any failed, 2 if a scenario file is bad (then nothing runs).
Each run folder gets its report.html; ``index.html`` in the check's folder links them all.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from datetime import datetime
from pathlib import Path
from typing import Any

from tetherkite.app.scenario import ScenarioError, load_scenario, packaged_scenarios
from tetherkite.common import cli_options

#: Packaged scenarios a bare ``tetherkite check`` leaves out, and why.
NOT_CHECKED = {
    "smoke": "exists for the tests",
    # nothing flies it unless an external client (MAVSDK, QGroundControl) does: tetherkite's
    # client flies attitude setpoints from the air and takes no drone off the ground
    "ground-start": "flown by external clients only (the drone starts landed and disarmed)",
}


def _one(scenario_ref: str, run_dir: str) -> dict[str, Any]:
    """Worker: one run, no progress bar, no video; never raises (a crash is a failure)."""
    from tetherkite.app.run.command import RunFailed, execute

    started = time.perf_counter()
    try:
        summary = execute(load_scenario(scenario_ref), Path(run_dir), video=False, progress=False)
    except (RunFailed, OSError, RuntimeError) as err:
        summary = {"passed": False, "criteria": [], "problems": [f"{type(err).__name__}: {err}"]}
    summary["wall_s"] = round(time.perf_counter() - started, 1)
    summary["run_dir"] = run_dir
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = cli_options.parser("tetherkite check", __doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="packaged names or TOML files (default: all)")
    ap.add_argument("--out", type=cli_options.path, default=None, help="folder for the runs")
    ap.add_argument(
        "--jobs", type=cli_options.workers, default=None, help="parallel runs (default: all cores)"
    )
    args = ap.parse_args(argv)
    refs = args.scenarios or [n for n in packaged_scenarios() if n not in NOT_CHECKED]
    try:
        loaded = [(ref, load_scenario(ref)) for ref in refs]
    except ScenarioError as err:
        print(err, file=sys.stderr)
        return 2
    root = args.out or Path("runs") / f"check-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    if root.exists() and any(root.iterdir()):
        print(f"{root}: --out: expected a new or empty folder, got one with files", file=sys.stderr)
        return 2
    root.mkdir(parents=True, exist_ok=True)
    jobs = max(1, args.jobs or os.cpu_count() or 1)
    results: dict[str, dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=min(jobs, len(loaded))) as pool:
        futures = {}
        for k, (_ref, s) in enumerate(loaded):
            run_dir = root / f"{k:02d}-{s.name}"
            futures[pool.submit(_one, str(s.file), str(run_dir))] = s.name
        for fut in as_completed(futures):
            name = futures[fut]
            results[name] = fut.result()
            r = results[name]
            print(f"{'pass' if r['passed'] else 'FAIL'}  {name}  ({r['wall_s']} s)", flush=True)
    _table(loaded, results, root)
    _index(loaded, results, root)
    return 0 if all(r["passed"] for r in results.values()) else 1


def _failed(r: dict[str, Any]) -> list[str]:
    return [c["name"] for c in r.get("criteria", []) if not c["passed"]] + r.get("problems", [])


def _index(loaded, results: dict[str, dict[str, Any]], root: Path) -> None:
    """``index.html`` in the check's folder: each run with pass/fail, linking its report.html."""
    from tetherkite.app.report.command import write_index

    runs = []
    for _, s in loaded:
        r = results[s.name]
        runs.append(
            {"name": s.name, "passed": r["passed"], "run_dir": r["run_dir"], "failed": _failed(r)}
        )
    print(f"index: {write_index(root, runs)}")


def _table(loaded, results: dict[str, dict[str, Any]], root: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"tetherkite check -> {root}")
    for col in ("scenario", "result", "failed criteria", "wall s"):
        table.add_column(col)
    for _, s in loaded:
        r = results[s.name]
        failed = [c["name"] for c in r.get("criteria", []) if not c["passed"]]
        failed += r.get("problems", [])
        mark = "[green]pass[/]" if r["passed"] else "[red]FAIL[/]"
        table.add_row(s.name, mark, ", ".join(failed) or "-", str(r.get("wall_s", "")))
    Console().print(table)
