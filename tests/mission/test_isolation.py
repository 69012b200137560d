"""The ground client reaches the vehicles through MAVLink only (README.md, "Layers"): the running
mission process holds no module of the simulator, the vehicle firmware, the application or
pybullet. This is what lets it fly PX4 unchanged. The process is asked, connected to real
vehicles, which modules it has loaded (``--list-modules``); import lines are not grepped."""

import subprocess
import sys

import pytest

from tests.helpers.sim_and_mission import sim_and_mission
from tests.helpers.wait import wait_until
from tetherkite.app.scenario import load_scenario, packaged_scenarios
from tetherkite.mission.scenario_reader import load_mission_config

FORBIDDEN_PREFIXES = ("tetherkite.sim", "tetherkite.autopilot", "tetherkite.app", "pybullet")
GENERIC_TOP_LEVEL = ("sim", "autopilot", "mission")
# `tetherkite mission` enters through the command-line dispatcher, which imports nothing itself
DISPATCHER = ("tetherkite.app", "tetherkite.app.cli")


def forbidden(modules: list[str]) -> list[str]:
    """The modules of ``modules`` that a ground client must not hold."""
    return [
        m
        for m in modules
        if m.split(".")[0] in GENERIC_TOP_LEVEL
        or (
            m not in DISPATCHER and any(m == p or m.startswith(p + ".") for p in FORBIDDEN_PREFIXES)
        )
    ]


def test_the_connected_mission_process_holds_no_simulator_module(tmp_path):
    listing = tmp_path / "modules.txt"
    sim, mission = sim_and_mission("smoke", ["--list-modules", str(listing)])
    try:
        wait_until(
            lambda: listing.exists() or any(p.poll() is not None for p in (sim, mission)),
            60.0,
            "the module listing",
            every=0.1,
        )
        exited = [
            f"{p.args[3]} exited with {p.returncode}"
            for p in (sim, mission)
            if p.poll() is not None
        ]
        assert listing.exists(), exited
    finally:
        for p in (sim, mission):
            p.kill()
            p.wait(timeout=10)
    modules = listing.read_text().split()
    # the listing is the real one: the client's own code and its MAVLink codec are in it
    assert "tetherkite.mission.offboard" in modules and "tetherkite.mission.vehicles" in modules
    assert "pymavlink.dialects.v20.common" in modules
    assert forbidden(modules) == []


def test_the_check_sees_a_simulator_module_when_one_is_loaded():
    """Positive control: the same check on a process that composes a whole scenario (the
    application's loader, which needs the sim's models) finds them."""
    code = (
        "import sys\n"
        "from tetherkite.app.scenario import load_scenario\n"
        "load_scenario('smoke')\n"
        "print('\\n'.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    found = forbidden(out.stdout.split())
    assert "tetherkite.sim.params" in found and "tetherkite.app.scenario" in found


def test_generic_names_are_not_importable_from_outside_the_checkout(tmp_path):
    for name in GENERIC_TOP_LEVEL:
        proc = subprocess.run(
            [sys.executable, "-c", f"import {name}"], cwd=tmp_path, capture_output=True, text=True
        )
        assert proc.returncode == 1 and "ModuleNotFoundError" in proc.stderr, name
    proc = subprocess.run(
        [sys.executable, "-c", "import tetherkite.sim, tetherkite.autopilot, tetherkite.mission"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("name", packaged_scenarios())
def test_the_client_reads_its_tables_as_the_application_composes_them(name):
    """``tetherkite mission`` reads its configuration without the simulator; ``tetherkite run``
    composes it beside the world's. Both must give the same MissionConfig."""
    assert load_mission_config(name) == load_scenario(name).mission
