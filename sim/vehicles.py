"""Vehicle constants read from the URDF files' ``<properties>`` element (no pybullet needed).

The constants live with the vehicle model (as in gym-pybullet-drones): a URDF is the one place
that says what a vehicle is, and both the physics (``sim.world``) and the parameter defaults
(``sim.params``) read them from there.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import cache
from importlib import resources
from pathlib import Path

DRONE_URDF = {"paper": "quadrotor.urdf", "crazyflie": "crazyflie.urdf"}
ROVER_URDF = "rover.urdf"


def asset_path(name: str) -> Path:
    """Absolute path of a file in ``sim/assets`` (works from an installed package too)."""
    return Path(str(resources.files("tetherkite.sim") / "assets" / name))


@cache
def urdf_properties(name: str) -> dict[str, float]:
    """The numeric attributes of the ``<properties>`` element of ``sim/assets/<name>``."""
    root = ET.parse(asset_path(name)).getroot()
    props = root.find("properties")
    if props is None:
        raise ValueError(f"{name}: no <properties> element")
    return {key: float(value) for key, value in props.attrib.items()}


@cache
def urdf_mass(name: str) -> float:
    """Total mass [kg] of all links of a URDF."""
    root = ET.parse(asset_path(name)).getroot()
    return sum(float(m.attrib["value"]) for m in root.iter("mass"))


def drone_properties(variant: str) -> dict[str, float]:
    """Constants of a drone variant, with its URDF mass as ``mass``."""
    name = DRONE_URDF[variant]
    return {**urdf_properties(name), "mass": urdf_mass(name)}


def rover_properties() -> dict[str, float]:
    """Constants of the rover, with its URDF mass as ``mass``."""
    return {**urdf_properties(ROVER_URDF), "mass": urdf_mass(ROVER_URDF)}
