"""A real-time client whose simulator dies gives the vehicles up after `silence_timeout` (5 s)
and exits 1 with the reason, instead of waiting forever on a clock that has stopped."""

import signal
import subprocess
import time

import pytest

from tests.helpers.sim_and_mission import sim_and_mission
from tests.helpers.wait import wait_until

pytestmark = pytest.mark.slow


def test_client_exits_when_the_vehicles_fall_silent(tmp_path):
    sim, mission = sim_and_mission(
        "smoke", ["--log-dir", str(tmp_path)], mission_stdout=subprocess.PIPE
    )
    try:
        # flying: rows are being written
        log = tmp_path / "log.csv"
        wait_until(
            lambda: log.exists() and len(log.read_text().splitlines()) > 100,
            60.0,
            "the mission flying (100 rows in log.csv)",
            every=0.2,
        )
        sim.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        _, err = mission.communicate(timeout=30)
        waited = time.monotonic() - killed
    finally:
        for p in (sim, mission):
            if p.poll() is None:
                p.kill()
    assert mission.returncode == 1, err
    assert "no telemetry for 5 s" in err and "vehicle lost" in err
    assert 4.5 <= waited <= 8.0, waited  # silence_timeout = 5 s, plus process exit
    rows = log.read_text().splitlines()
    assert rows[0].startswith("t,drone_mode") and len(rows) > 100  # nothing lost on the way out
