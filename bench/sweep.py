"""Benchmark: a smoke-sized sweep (8 points of `smoke`, 3 s of sim time each) on 1 and on 2
local Dask workers (issue 14). Last line:

    {"points": ..., "points_per_min_1": ..., "points_per_min_2": ..., "scaling": ...,
     "dask_overhead_s_per_point": ...}

``dask_overhead_s_per_point``: the 1-worker sweep's wall time minus the sum of its points' job
times (each run, its judging and plots, timed on the worker) minus the one-off start and stop of
a 1-worker LocalCluster (``cluster_start_stop_s``, measured on its own and printed too), per
point. Targets: scaling >= 1.7 on 2 cores, overhead <= 0.2 s per point.

    python bench/sweep.py [--points 8]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from tetherkite.app.sweep import results as sweep_results
from tetherkite.app.sweep.command import main as sweep_main


def one(tmp: Path, points: int, workers: int) -> tuple[float, float]:
    f = tmp / "bench.toml"
    values = ", ".join(f"{18.0 + 0.5 * k}" for k in range(points))
    f.write_text(
        f'name = "bench"\nbase = "smoke"\n[set]\nduration = 3.0\n'
        f'[axes]\n"tether.stiffness" = [{values}]\n'
    )
    out = tmp / f"w{workers}"
    started = time.perf_counter()
    rc = sweep_main([str(f), "--out", str(out), "--workers", str(workers), "--no-progress"])
    wall = time.perf_counter() - started
    rows = sweep_results.read(out)
    if rc != 0 or len(rows) != points:
        raise SystemExit(f"sweep on {workers} workers: rc {rc}, {len(rows)} rows")
    return wall, sum(r["job_s"] for r in rows)


def cluster_start_stop() -> float:
    from tetherkite.app.sweep.execute import dask_client

    started = time.perf_counter()
    with dask_client(1, None) as client:
        client.wait_for_workers(1)
    return time.perf_counter() - started


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=8)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        wall1, jobs1 = one(Path(tmp), args.points, 1)
        wall2, _ = one(Path(tmp), args.points, 2)
    fixed = cluster_start_stop()
    n = args.points
    print(f"1 worker: {wall1:.1f} s, 2 workers: {wall2:.1f} s, sum of job times {jobs1:.1f} s, "
          f"cluster start+stop {fixed:.1f} s")  # fmt: skip
    print(json.dumps({
        "points": n,
        "points_per_min_1": round(60.0 * n / wall1, 2),
        "points_per_min_2": round(60.0 * n / wall2, 2),
        "scaling": round(wall1 / wall2, 2),
        "dask_overhead_s_per_point": round((wall1 - jobs1 - fixed) / n, 3),
        "cluster_start_stop_s": round(fixed, 2),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
