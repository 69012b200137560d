"""Running a sweep's points on Dask's distributed scheduler.

By default a ``LocalCluster`` of N worker processes with one thread each (every point is a
``tetherkite run``: a sim and a client process in lockstep, so one point per worker), or an
existing cluster given by its scheduler's address. Jobs go out with
``client.map(fn, jobs, pure=False, retries=2)`` and come back through ``as_completed``; a worker
that dies (its nanny restarts it) has its point rescheduled by the scheduler, and a point that
raises is retried twice. Each attempt runs in its own ``<id>.attempt-<uuid>`` folder, renamed
to ``<id>`` when it finished, so a killed attempt (whose orphaned sim may still be writing)
never mixes with the retry, and a point is counted once: by its id, when its future completes.
"""

from __future__ import annotations

import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

Job = dict[str, Any]


def run_point(job: Job) -> dict[str, Any]:
    """Worker: one point, a normal lockstep run (no progress bar) into its own folder.

    Returns ``{"id", "summary", "folder", "figures"}``; ``figures`` holds the run's PNGs
    (name -> bytes) so a client on another machine gets them too. A failed run is a result
    (passed false, its problem named), not an exception.
    """
    from tetherkite.app.run.command import RunFailed, execute
    from tetherkite.app.scenario import load_scenario

    out = Path(job["out"])
    final = out / "points" / job["id"]
    attempt = out / "points" / f"{job['id']}.attempt-{uuid.uuid4().hex[:8]}"
    scenario_file = out / "scenarios" / f"{job['id']}.toml"
    if not scenario_file.is_file():  # a worker on another machine without the shared folder
        scenario_file.parent.mkdir(parents=True, exist_ok=True)
        scenario_file.write_text(job["scenario_text"], encoding="utf-8")
    started = time.perf_counter()
    try:
        summary = execute(load_scenario(scenario_file), attempt, video=job["video"], progress=False)
    except (RunFailed, OSError) as err:
        attempt.mkdir(parents=True, exist_ok=True)
        summary = {"passed": False, "criteria": [], "problems": [f"{type(err).__name__}: {err}"]}
    summary.setdefault("wall_s", round(time.perf_counter() - started, 2))
    if final.exists():  # left by an earlier sweep whose row was lost: this run replaces it
        shutil.rmtree(final)
    os.replace(attempt, final)
    figures = {p.name: p.read_bytes() for p in sorted((final / "plots").glob("*.png"))}
    return {
        "id": job["id"],
        "summary": summary,
        "folder": str(final),
        "figures": figures,
        "worker": _worker_name(),
        "job_s": round(time.perf_counter() - started, 2),  # the whole job: run, judging, plots
    }


def _worker_name() -> str:
    """The Dask worker's name (``dask worker --name``; a LocalCluster numbers them)."""
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except ValueError:  # not on a worker (called directly)
        return ""


@contextmanager
def dask_client(workers: int, scheduler: str | None) -> Iterator[Any]:
    """A ``Client`` on an existing scheduler, or on a LocalCluster of ``workers`` processes."""
    import logging

    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,  # no fixed port 8787: parallel sweeps must not collide
        silence_logs=logging.ERROR,
    )
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def run_jobs(
    client: Any,
    jobs: list[Job],
    on_result: Callable[[dict[str, Any]], None],
    on_error: Callable[[Job, BaseException], None],
    fn: Callable[[Job], dict[str, Any]] = run_point,
) -> None:
    """Map ``fn`` over ``jobs`` and hand each outcome back as it completes (each job once)."""
    from dask.distributed import as_completed

    if not jobs:
        return
    futures = client.map(fn, jobs, pure=False, retries=2)
    by_key = {f.key: j for f, j in zip(futures, jobs, strict=True)}
    seen: set[str] = set()
    try:
        for fut in as_completed(futures):
            job = by_key[fut.key]
            if job["id"] in seen:  # as_completed yields each future once; belt and braces
                continue
            seen.add(job["id"])
            try:
                result = fut.result()
            except Exception as err:  # the point's retries are spent, or its worker kept dying
                on_error(job, err)
                continue
            on_result(result)
    finally:
        client.cancel(futures)
