"""Lockstep runs are reproducible: the same scenario and seed, run twice as two sim + mission
process pairs at the same time (so their timing differs), give identical ground truth and an
identical mission log."""

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def _run(out):
    return subprocess.run(
        [sys.executable, "-m", "tetherkite", "run", "smoke", "--out", str(out), "--no-video"],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_same_scenario_twice_gives_identical_truth_and_log(tmp_path):
    runs = [tmp_path / "a", tmp_path / "b"]
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(_run, runs))
    for r in results:
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    a, b = (np.load(r / "truth.npz") for r in runs)
    assert a.files == b.files and len(a["t"]) > 200
    for key in a.files:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    logs = [(r / "log.csv").read_bytes() for r in runs]
    assert logs[0] == logs[1] and len(logs[0].splitlines()) > 200
    assert (runs[0] / "explain.jsonl").read_bytes() == (runs[1] / "explain.jsonl").read_bytes()
    # positive control: the two really are separate runs, and comparing bytes does see a
    # difference where there is one (the telemetry log stamps each frame with the wall clock)
    tlogs = [(r / "telemetry.tlog").read_bytes() for r in runs]
    assert tlogs[0] and tlogs[0] != tlogs[1]
