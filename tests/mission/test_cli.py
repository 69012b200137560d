"""`tetherkite mission` refuses bad input before it does anything: exit 2, a message naming the
option, no log file written."""

import subprocess
import sys

import pytest

from tetherkite.app.scenario import scenario_path


@pytest.fixture(scope="module")
def good_start(tmp_path_factory):
    """Positive control for "writes nothing": with good options the same command does create
    its log folder, at start, before any vehicle has been heard."""
    logs = tmp_path_factory.mktemp("good") / "logs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "mission", "smoke", "--log-dir", str(logs)]
        + ["--drone", "udpin:127.0.0.1:0", "--rover", "udpin:127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        started = proc.stdout.readline()  # printed once the links are open
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=30)
    assert started.startswith("tetherkite mission: drone"), err
    assert logs.is_dir()


@pytest.mark.parametrize(
    "args, says",
    [
        (["--drone", "tcp:127.0.0.1:14540"], "expected udpin:HOST:PORT or udpout:HOST:PORT"),
        (["--rover", "udpin:127.0.0.1:99999"], "--rover: expected udpin:HOST:PORT or udpout"),
        (["--signing-key", "abc"], "--signing-key: expected 64 hex digits"),
    ],
)
def test_bad_options_exit_2_and_write_nothing(good_start, tmp_path, args, says):
    logs = tmp_path / "logs"
    proc = subprocess.run(
        [sys.executable, "-m", "tetherkite", "mission", "smoke", "--log-dir", str(logs), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert says in proc.stderr
    assert not logs.exists()


@pytest.mark.parametrize(
    "old, new, says",
    [
        ("goal = [-1.0, 1.0]", "goal = [-1.0]", "path.goal: must have more items"),
        ("T_eq = 4.0", "T_eq = -3", "controller.T_eq: must be > 0, got -3"),
        ("mass = 1.0", "mass = -3", "drone.mass: must be > 0, got -3"),
        ("[tether]", "[tethr]", "tethr: unknown key (not part of the schema)"),
    ],
)
def test_a_bad_scenario_names_file_and_field(good_start, tmp_path, old, new, says):
    """The client validates every table it reads (and the names of all tables, so a misspelt
    one is not silently ignored); the simulator's own tables are validated by `tetherkite sim`
    and `tetherkite run`, which load the simulator's models."""
    bad = tmp_path / "bad.toml"
    text = scenario_path("smoke").read_text()
    assert old in text
    bad.write_text(text.replace(old, new, 1))
    proc = subprocess.run(
        [sys.executable, "-m", "tetherkite", "mission", str(bad), "--log-dir", str(tmp_path / "l")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert f"{bad}: {says}" in proc.stderr
    assert not (tmp_path / "l").exists()
