"""The two processes a user starts, `tetherkite sim` and `tetherkite mission`, joined by UDP on
free loopback ports, for tests that watch the real processes."""

from __future__ import annotations

import subprocess
import sys

from tetherkite.app.run.command import free_udp_ports

PY = [sys.executable, "-m", "tetherkite"]


def sim_and_mission(
    scenario: str, mission_args: list[str], mission_stdout=subprocess.DEVNULL
) -> tuple[subprocess.Popen, subprocess.Popen]:
    """`tetherkite sim SCENARIO --duration 60` (real time, no ground-station links) and
    `tetherkite mission SCENARIO *mission_args` on its ports; the caller stops both."""
    drone, rover = free_udp_ports(2)
    sim = subprocess.Popen(
        PY + ["sim", scenario, "--duration", "60"]
        + ["--drone-ports", f"{drone},0", "--rover-ports", f"{rover},0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    mission = subprocess.Popen(
        PY + ["mission", scenario, *mission_args]
        + ["--drone", f"udpin:127.0.0.1:{drone}", "--rover", f"udpin:127.0.0.1:{rover}"],
        stdout=mission_stdout,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    return sim, mission
