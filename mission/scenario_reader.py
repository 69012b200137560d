"""What the ground client reads of a scenario file: its own tables, and nothing of the simulator.

`tetherkite mission SCENARIO` flies PX4 SITL or a real vehicle as well as the simulator, so it
loads no simulator code to read its configuration (a test asks the running process for its
modules). From the file it takes:

| file                          | MissionConfig     |
|-------------------------------|-------------------|
| ``duration``                  | ``duration``      |
| ``[rates] control_hz``        | ``control_hz``    |
| ``[path]``, ``[controller]``  | ``path``, ``controller`` |
| ``[faults] mission_stop_at``  | ``mission_stop_at`` |
| ``[world] gravity``           | ``gravity`` (g of Eq. 6-8) |
| ``[drone] mass``              | ``drone_mass`` (m of Eq. 6-8) |
| ``[tether] length, stiffness`` | ``tether_length``, ``tether_stiffness`` (l_ref, K_ref) |
| ``[winch] initial_length``    | ``winch_initial_length`` (the length out at the start) |

A drone mass left out of the file is the airframe's own: for the simulated variants the mass in
the sim's URDF (read as XML from the installed assets folder, no simulator module loaded); for a
real vehicle write ``[drone] mass``. The other tables belong to the simulator and the
application, which validate them when they compose the whole scenario (``tetherkite run``,
``tetherkite sim``); the ground client validates what it reads, with the same error format.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tetherkite.common.config_errors import ScenarioError, validate
from tetherkite.common.scenario_files import TOP_LEVEL_KEYS, read_toml, scenario_path
from tetherkite.common.urdf import drone_urdf_mass
from tetherkite.mission.config import MissionConfig

# MissionConfig field -> where the file holds it
_LOCATIONS: dict[str, tuple[str, ...]] = {
    "control_hz": ("rates", "control_hz"),
    "duration": ("duration",),
    "drone_mass": ("drone", "mass"),
    "mission_stop_at": ("faults", "mission_stop_at"),
    "gravity": ("world", "gravity"),
    "path": ("path",),
    "controller": ("controller",),
    "tether_length": ("tether", "length"),
    "tether_stiffness": ("tether", "stiffness"),
    "winch_initial_length": ("winch", "initial_length"),
}


def _get(file: Path, raw: dict[str, Any], where: tuple[str, ...]) -> Any:
    """The value at ``where`` in the file, or None; a non-table on the way is an error."""
    node: Any = raw
    for i, key in enumerate(where):
        if not isinstance(node, dict):
            raise ScenarioError(file, ".".join(where[:i]), "must be a table", node)
        if key not in node:
            return None
        node = node[key]
    return node


def _relocate(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    head = loc[0] if loc else ""
    return (*_LOCATIONS[head], *loc[1:]) if head in _LOCATIONS else loc


def mission_config_from(
    file: Path, raw: dict[str, Any], drone_mass: float | None = None
) -> MissionConfig:
    """The ground client's configuration from a scenario's tables.

    ``drone_mass``: the airframe's mass when the caller knows it (the application passes the
    simulated drone's resolved mass, so both readings agree); otherwise ``[drone] mass`` or the
    variant's URDF mass."""
    for key in raw:
        if key not in TOP_LEVEL_KEYS:
            raise ScenarioError(file, key, "unknown key (not part of the schema)", raw[key])
    data: dict[str, Any] = {}
    for field, where in _LOCATIONS.items():
        value = _get(file, raw, where)
        if value is not None:
            data[field] = value
    if "drone_mass" not in data:
        if drone_mass is None:
            variant = _get(file, raw, ("drone", "variant")) or "paper"
            drone_mass = drone_urdf_mass(str(variant))
            if drone_mass is None:
                raise ScenarioError(
                    file,
                    "drone.mass",
                    f"is required for a drone the simulator does not model ({variant!r})",
                    None,
                )
        data["drone_mass"] = drone_mass
    return validate(file, MissionConfig, data, _relocate)


def load_mission_config(name_or_path: str | Path | None) -> MissionConfig:
    """``tetherkite mission``'s reading of a scenario (a packaged name or a TOML path)."""
    file = scenario_path(name_or_path)
    return mission_config_from(file, read_toml(file))
