"""Vehicle constants read from the URDF files' ``<properties>`` element (no pybullet needed).

The constants live with the vehicle model (as in gym-pybullet-drones): a URDF is the one place
that says what a vehicle is, and both the physics (``sim/world.py``) and the parameter defaults
(``sim/params.py``) read them from there, through the XML reader of ``common/urdf.py``.
"""

from __future__ import annotations

from pathlib import Path

from tetherkite.common.urdf import DRONE_URDF, ROVER_URDF, sim_asset_dir, urdf_mass, urdf_properties


def asset_path(name: str) -> Path:
    """Absolute path of a file in ``sim/assets`` (works from an installed package too)."""
    return sim_asset_dir() / name


def drone_properties(variant: str) -> dict[str, float]:
    """Constants of a drone variant, with its URDF mass as ``mass``."""
    file = asset_path(DRONE_URDF[variant])
    return {**urdf_properties(file), "mass": urdf_mass(file)}


def rover_properties() -> dict[str, float]:
    """Constants of the rover, with its URDF mass as ``mass``."""
    file = asset_path(ROVER_URDF)
    return {**urdf_properties(file), "mass": urdf_mass(file)}
