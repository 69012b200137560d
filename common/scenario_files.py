"""Finding and reading scenario files: a packaged name (``paper-wind``) or a path to TOML.

Both the application (which composes a whole scenario) and the ground client (which reads only
its own tables of it) start here, so a name or a broken file is reported the same way by
``tetherkite run``, ``tetherkite sim`` and ``tetherkite mission``. The packaged scenarios ship
inside the ``tetherkite`` package (``tetherkite/scenarios/*.toml``), so a default run works from
any folder.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from tetherkite.common.config_errors import ScenarioError

#: The tables and keys at the top of a scenario file (tetherkite.app.scenario's schema checks
#: each one's content; a reader of only some of them still refuses a name that is none of these).
TOP_LEVEL_KEYS = frozenset(
    {
        "name",
        "description",
        "duration",
        "seed",
        "world",
        "rover",
        "drone",
        "tether",
        "winch",
        "loadcell",
        "wind",
        "autopilot",
        "rates",
        "path",
        "controller",
        "faults",
        "expect",
    }
)

PACKAGED_DIR = "scenarios"
DEFAULT_SCENARIO = "paper-fuzzy"


def packaged_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package, sorted."""
    folder = resources.files("tetherkite") / PACKAGED_DIR
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def scenario_path(name_or_path: str | Path | None) -> Path:
    """A packaged scenario's name or a path to a TOML file -> its path.

    ``None`` means the default scenario (the paper's §6.1 fuzzy case). A name that is neither
    raises ``ScenarioError``.
    """
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.exists():
        if not candidate.is_file():
            raise ScenarioError(candidate, "file", "must be an existing TOML file", str(candidate))
        return candidate
    packaged = Path(str(resources.files("tetherkite") / PACKAGED_DIR / f"{name_or_path}.toml"))
    if packaged.is_file():
        return packaged
    names = ", ".join(packaged_scenarios())
    raise ScenarioError(
        str(name_or_path), "scenario", f"must be a TOML file or one of: {names}", str(name_or_path)
    )


def read_toml(file: Path) -> dict[str, Any]:
    """The file's tables, or ``ScenarioError`` if it is not UTF-8 TOML."""
    try:
        return tomllib.loads(file.read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise ScenarioError(file, "file", "must be UTF-8 text", f"byte {err.start}") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(file, "file", "must be valid TOML", str(err)) from None
