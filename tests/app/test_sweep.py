"""`tetherkite sweep` (issue 14): the sweep file's points, and real sweeps on a Dask LocalCluster
of 2 worker processes, each point a real lockstep run (sim + client over UDP)."""

from __future__ import annotations

import functools
import json
import os
import signal
import sys
import threading
from pathlib import Path

import cloudpickle
import pytest

from tests.helpers.wait import wait_until
from tetherkite.app.sweep import results as sweep_results
from tetherkite.app.sweep.command import main
from tetherkite.app.sweep.execute import run_point
from tetherkite.app.sweep.spec import derived_seed, load_sweep, points

# the job function below is defined here, so its worker must get it by value, not by import
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _kill_worker_once(job: dict, flag: str, victim: str) -> dict:
    """Job function: the first time it runs ``victim`` it SIGKILLs its own worker process 1.5 s
    into the run (the sim and client then running), flagged by a file so the retry runs."""
    if job["id"] == victim and not os.path.exists(flag):
        Path(flag).write_text(str(os.getpid()))
        threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGKILL)).start()
    return run_point(job)


def _snapshot(out: Path) -> dict[str, int]:
    """Each point folder's summary.json inode+mtime: a re-run point gets a new one."""
    return {
        p.name: (p / "summary.json").stat().st_mtime_ns for p in sorted((out / "points").iterdir())
    }


@pytest.mark.slow
def test_smoke_sweep_end_to_end_with_a_killed_worker_and_resume(tmp_path, capsys):
    out = tmp_path / "sw"
    flag = tmp_path / "killed.flag"
    reads, read_errors, stop = [0], [], threading.Event()

    def reader():  # the table must be readable whenever it exists (atomic replace)
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        while not stop.is_set():
            if (out / "results.parquet").exists():
                try:
                    pq.read_table(str(out / "results.parquet"))
                    pacsv.read_csv(str(out / "results.csv"))
                    reads[0] += 1
                except Exception as err:  # noqa: BLE001 - any failure to read is the finding
                    read_errors.append(repr(err))
            stop.wait(0.05)

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    job = functools.partial(_kill_worker_once, flag=str(flag), victim="p0001")
    argv = ["smoke-sweep", "--out", str(out), "--workers", "2", "--no-progress"]
    try:
        rc = main(argv, job_fn=job)
    finally:
        stop.set()
        t.join()
    assert rc == 0, capsys.readouterr()
    # the kill happened (positive control) and that worker process is gone
    killed_pid = int(flag.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(killed_pid, 0)

    rows = sweep_results.read(out)
    assert [r["id"] for r in rows] == ["p0000", "p0001", "p0002", "p0003"]  # each exactly once
    assert sorted(p.name for p in (out / "points").iterdir()) == [r["id"] for r in rows]
    assert not list(out.glob(".results*")), "a temporary table was left behind"
    assert reads[0] >= 1 and read_errors == []
    csv_text = (out / "results.csv").read_text().splitlines()
    assert len(csv_text) == 1 + 4
    grid = {(r["tether.stiffness"], r["loadcell.noise_std"]) for r in rows}
    assert grid == {(18.0, 0.0), (18.0, 0.05), (22.0, 0.0), (22.0, 0.05)}
    for r in rows:  # every value is the run folder's own
        folder = out / r["folder"]
        summary = json.loads((folder / "summary.json").read_text())
        assert r["passed"] is summary["passed"] is True
        assert r["seed"] == 3 and r["wall_s"] == pytest.approx(summary["wall_s"])
        for c in summary["criteria"]:
            assert r[c["name"]] == pytest.approx(c["value"])
            assert r[f"{c['name']}_passed"] is c["passed"]
        assert (folder / "truth.npz").is_file() and (folder / "plots").is_dir()
        assert f"stiffness = {r['tether.stiffness']}" in (folder / "scenario.toml").read_text()
    assert (out / "plots" / "heatmap.png").is_file()
    assert (out / "plots" / "criterion_tension_max.png").is_file()

    # --resume with every row present runs nothing
    before = _snapshot(out)
    assert main([*argv, "--resume"]) == 0
    assert "0 to run" in capsys.readouterr().out
    assert _snapshot(out) == before

    # a lost row: --resume runs that point only
    sweep_results.write(
        out, [r for r in rows if r["id"] != "p0002"], load_sweep("smoke-sweep").axis_names
    )
    assert main([*argv, "--resume"]) == 0
    after = _snapshot(out)
    assert [k for k in after if after[k] != before[k]] == ["p0002"]
    assert [r["id"] for r in sweep_results.read(out)] == ["p0000", "p0001", "p0002", "p0003"]


def _write_sweep(tmp_path: Path, axes: str, extra: str = "") -> Path:
    f = tmp_path / "s.toml"
    f.write_text(f'name = "t"\nbase = "smoke"\n{extra}\n[axes]\n{axes}\n')
    return f


@pytest.mark.parametrize(
    ("axes", "point", "field"),
    [
        ('"tether.stiffness" = [20.0, -1.0]', "p0001", "tether.stiffness"),
        ('"tether.stifness" = [20.0]', "p0000", "tether.stifness"),
        ('"wind.3.force.0" = [1.0]', "p0000", "wind.3"),
        ('"controller.kind" = ["fuzzy", "fuzy"]', "p0001", "controller.kind"),
    ],
)
def test_bad_point_refuses_the_whole_sweep_and_writes_nothing(tmp_path, capsys, axes, point, field):
    out = tmp_path / "out"
    rc = main([str(_write_sweep(tmp_path, axes)), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"point {point}" in err and field in err, err
    assert not out.exists()


def test_good_sweep_file_validates(tmp_path):  # positive control for the refusals above
    pts = points(load_sweep(_write_sweep(tmp_path, '"tether.stiffness" = [20.0, 25.0]')))
    assert [p.id for p in pts] == ["p0000", "p0001"]
    assert "stiffness = 25.0" in pts[1].scenario_text


def test_latin_hypercube_points_are_seeded_and_reproducible(tmp_path):
    axes = (
        '"tether.stiffness" = {low = 10.0, high = 30.0}\n"tether.damping" = {low = 0.5, high = 2.0}'
    )
    f = _write_sweep(tmp_path, axes, "seed = 7\nsamples = 8")
    a, b = points(load_sweep(f)), points(load_sweep(f))
    assert [p.values for p in a] == [p.values for p in b] and len(a) == 8
    for name, (lo, hi) in {"tether.stiffness": (10.0, 30.0), "tether.damping": (0.5, 2.0)}.items():
        vals = [p.values[name] for p in a]
        # Latin hypercube: exactly one sample in each of the 8 equal strata of every axis
        assert sorted(int((v - lo) / (hi - lo) * 8) for v in vals) == list(range(8))
    f.write_text(f.read_text().replace("seed = 7", "seed = 8"))
    assert [p.values for p in points(load_sweep(f))] != [p.values for p in a]


def test_repeats_get_derived_seeds(tmp_path):
    f = _write_sweep(tmp_path, '"tether.stiffness" = [18.0, 22.0]', "seed = 4\nrepeats = 3")
    pts = points(load_sweep(f))
    seeds = [p.seed for p in pts]
    assert len(pts) == 6 and len(set(seeds)) == 6
    assert seeds == [p.seed for p in points(load_sweep(f))]
    assert seeds[4] == derived_seed(4, 1, 1) and all(0 <= s < 2**32 for s in seeds)
    assert f"seed = {seeds[4]}" in pts[4].scenario_text


def _free_tcp_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_sigint_then_resume_on_a_separate_dask_scheduler_and_two_workers(tmp_path):
    """Ctrl-C mid-sweep keeps the finished rows; --resume, given --scheduler of a cluster started
    as a user would (`dask scheduler`, two `dask worker tcp://...`), runs only what is missing
    (here the interrupted point and a point whose row was deleted)."""
    import subprocess

    f = tmp_path / "two.toml"
    f.write_text(
        # 12 s of sim time a point: the second is still flying when the Ctrl-C comes (at 3 s a
        # fast machine finished it between the first row and the signal)
        'name = "two"\nbase = "smoke"\n[set]\nduration = 12.0\n'
        '[axes]\n"tether.stiffness" = [18.0, 22.0]\n'
    )
    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "tetherkite", "sweep", str(f), "--out", str(out), "--no-progress"]
    client = subprocess.Popen(
        [*cmd, "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own group, as a terminal's foreground job is
    )
    try:
        wait_until(lambda: sweep_results.read(out) or client.poll() is not None, 90,
                   "the first point's row")  # fmt: skip
        assert client.poll() is None, client.communicate()
        os.killpg(client.pid, signal.SIGINT)  # Ctrl-C reaches the terminal's whole group
        _, err = client.communicate(timeout=60)
    finally:
        if client.poll() is None:
            os.killpg(client.pid, signal.SIGKILL)
            client.wait()
    assert client.returncode == 130, err
    assert "--resume" in err
    rows = sweep_results.read(out)
    assert [r["id"] for r in rows] == ["p0000"]  # the second was interrupted
    # (its folder may exist: the worker's run stops on the SIGINT and is judged; the row is
    # what counts, and the resumed run replaces that folder)
    sweep_results.write(out, [], ["tether.stiffness"])  # lose p0000's row too

    port = _free_tcp_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask", "scheduler"]  # `dask scheduler`, this interpreter's
    procs = [
        subprocess.Popen(
            [*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip
    ]
    try:
        worker = [sys.executable, "-m", "dask", "worker", addr, "--nthreads", "1"]
        for k in range(2):
            procs.append(
                subprocess.Popen(
                    [*worker, "--name", f"w{k}", "--no-dashboard"],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from dask.distributed import Client

        with Client(addr, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
            done = subprocess.run([*cmd, "--resume", "--scheduler", addr], capture_output=True,
                                  text=True, timeout=120)  # fmt: skip
            assert done.returncode == 0, done.stderr
            assert "2 to run" in done.stdout
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    rows = sweep_results.read(out)
    assert [r["id"] for r in rows] == ["p0000", "p0001"] and all(r["passed"] for r in rows)
    # both ran on the separate cluster's workers, one on each (they ran in parallel)
    assert {r["worker"] for r in rows} == {"w0", "w1"}
    assert sorted(p.name for p in (out / "points").iterdir()) == ["p0000", "p0001"]
