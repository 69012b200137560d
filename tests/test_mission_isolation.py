"""The ground client reaches the vehicles through MAVLink only (DESIGN.md): nothing it loads may
be the simulator, the vehicle firmware or pybullet. This is what lets it fly PX4 unchanged."""

import pkgutil
import subprocess
import sys
from pathlib import Path

import tetherkite.mission

FORBIDDEN = ("sim", "autopilot", "pybullet")


def _mission_modules() -> list[str]:
    return sorted(
        f"mission.{m.name}" for m in pkgutil.iter_modules([str(Path(mission.__file__).parent)])
    )


def test_every_mission_module_loads_without_physics_or_firmware():
    mods = _mission_modules()
    assert "tetherkite.mission.offboard" in mods and "tetherkite.mission.controllers" in mods
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}:\n"
        "    importlib.import_module(m)\n"
        f"bad = sorted(n for n in sys.modules if n.split('.')[0] in {FORBIDDEN!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"mission pulled in: {out.stdout.strip()}"


def test_mission_process_loading_a_scenario_never_loads_pybullet():
    code = (
        "import sys\n"
        "from tetherkite.app.scenario import load_scenario, default_scenario_path\n"
        "import mission.offboard\n"
        "cfg = load_scenario(default_scenario_path()).mission_config()\n"
        "print('pybullet' in sys.modules, cfg.control_hz)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[0] == "False"
