"""The vehicles' URDF files read as XML: their ``<properties>`` constants and link masses.

The constants live with the vehicle model (as in gym-pybullet-drones): a URDF in the simulator's
``sim/assets`` is the one place that says what a vehicle is. The simulator reads it
(``sim/vehicles.py``), and so does the ground client for a simulated drone's mass (Eq. 6-8),
which must not load simulator modules: :func:`sim_asset_dir` finds the folder through the
import system without importing ``tetherkite.sim``, and nothing here needs pybullet.
"""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path

DRONE_URDF = {"paper": "quadrotor.urdf", "crazyflie": "crazyflie.urdf"}
ROVER_URDF = "rover.urdf"


def sim_asset_dir() -> Path:
    """``sim/assets`` of the installed ``tetherkite.sim`` package, found without importing it
    (``find_spec`` of a subpackage imports only its parent, ``tetherkite``)."""
    spec = importlib.util.find_spec("tetherkite.sim")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("tetherkite.sim is not installed: no simulator assets")
    return Path(spec.submodule_search_locations[0]) / "assets"


@cache
def urdf_properties(file: Path) -> dict[str, float]:
    """The numeric attributes of a URDF's ``<properties>`` element."""
    props = ET.parse(file).getroot().find("properties")
    if props is None:
        raise ValueError(f"{file}: no <properties> element")
    return {key: float(value) for key, value in props.attrib.items()}


@cache
def urdf_mass(file: Path) -> float:
    """Total mass [kg] of all links of a URDF."""
    return sum(float(m.attrib["value"]) for m in ET.parse(file).getroot().iter("mass"))


def drone_urdf_mass(variant: str) -> float | None:
    """The mass [kg] of a simulated drone variant's URDF; None for a variant the simulator does
    not model (a real vehicle: its mass comes from the scenario)."""
    name = DRONE_URDF.get(variant)
    return None if name is None else urdf_mass(sim_asset_dir() / name)
