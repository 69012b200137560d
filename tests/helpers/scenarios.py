"""Runs for tests: a packaged scenario with some lines changed, written to a file, and flown as
a user flies it (`tetherkite run` in a child process) or through the run functions."""

import re
import subprocess
import sys
from pathlib import Path

from tetherkite.app.scenario import scenario_path


def scenario_variant(
    out: Path, name: str, replace: dict[str, str], base: str = "paper-fuzzy"
) -> Path:
    """`base` with each regex (multi-line mode) replaced exactly once, saved as out/name.toml."""
    text = scenario_path(base).read_text()
    for pattern, new in replace.items():
        text, n = re.subn(pattern, new, text, flags=re.M)
        assert n == 1, pattern
    path = out / f"{name}.toml"
    path.write_text(text)
    return path


def tetherkite_run(
    scenario: str | Path, out: Path, *args: str, timeout: float = 600
) -> subprocess.CompletedProcess:
    """`tetherkite run SCENARIO --out OUT --no-video *args` in a child process, as a user types
    it (a packaged scenario's name or a file); its output captured as text."""
    cmd = [sys.executable, "-m", "tetherkite", "run", str(scenario), "--out", str(out)]
    return subprocess.run(
        [*cmd, "--no-video", *args], capture_output=True, text=True, timeout=timeout
    )


#: the run files the transports must give byte for byte alike
COMPARED = ("truth.npz", "log.csv", "explain.jsonl")


def fly(scenario_file: Path, run_dir: Path, transport: str) -> dict:
    """Run ``scenario_file`` into ``run_dir`` over ``transport`` ("udp": two processes,
    "memory": one), asserting both sides exited cleanly; returns the run's info."""
    from tetherkite.app.run.command import run_processes
    from tetherkite.app.run.inprocess import run_in_process
    from tetherkite.app.scenario import load_scenario

    scenario = load_scenario(scenario_file)
    run_dir.mkdir(parents=True)
    (run_dir / "scenario.toml").write_text(scenario.text, encoding="utf-8")
    if transport == "udp":
        info = run_processes(scenario, run_dir, progress=False, timeout=300)
    else:
        info = run_in_process(scenario, run_dir, timeout=300)
    assert info["sim_rc"] == 0 and info["mission_rc"] == 0, info
    return info
