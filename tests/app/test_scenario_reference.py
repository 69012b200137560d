"""The generated scenario reference (docs/hooks/scenario_reference.py) against the loader.

The page is written at build time from the models ``load_scenario`` validates with; these tests
hold it to what the loader accepts: every field listed, each with a description (and a unit when
it is a number), every listed key and default accepted by ``load_scenario``, and a key the page
does not list refused.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
import tomllib
import typing
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from tetherkite.app import scenario as app_scenario
from tetherkite.app.scenario import ScenarioError, load_scenario
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common.scenario_files import TOP_LEVEL_KEYS
from tetherkite.mission.config import PathConfig
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.sim import params as sim_params

ROOT = Path(__file__).resolve().parents[2]
HOOK = ROOT / "docs" / "hooks" / "scenario_reference.py"


def _load_hook():
    spec = importlib.util.spec_from_file_location("scenario_reference_hook", HOOK)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


hook = _load_hook()
PAGE = hook.reference_markdown()


def _page_rows(page: str) -> dict[str, dict[str, str]]:
    """The page's rows as {dotted key: {column: cell}}, read back from its Markdown."""
    rows: dict[str, dict[str, str]] = {}
    table = None
    for line in page.splitlines():
        if line.startswith("### "):
            heading = line[4:]
            m = re.match(r"`\[\[?([^\]]+)\]\]?`", heading)
            table = "" if heading == "Top level" else m.group(1)
            continue
        m = re.match(r"\| `([^`]+)` \| (.*) \|$", line)
        if m and table is not None:
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", m.group(2))]
            key = f"{table}.{m.group(1)}" if table else m.group(1)
            names = ("type", "unit", "default", "bounds", "description")
            columns = dict(zip(names, cells, strict=True))
            rows.setdefault(key, columns)
    return rows


ROWS = _page_rows(PAGE)


def _fields(model: type[BaseModel], prefix: str, skip: frozenset[str] = frozenset()) -> set[str]:
    """Every leaf a file can set through ``model``, as dotted keys (nested tables walked)."""
    out: set[str] = set()
    for name, info in model.model_fields.items():
        if name in skip:
            continue
        key = f"{prefix}.{name}" if prefix else name
        inner = [a for a in typing.get_args(info.annotation) if a is not type(None)]
        sub = info.annotation if not inner else (inner[0] if len(inner) == 1 else None)
        if isinstance(sub, type) and issubclass(sub, BaseModel):
            out |= _fields(sub, key)
        else:
            out.add(key)
    return out


def _accepted() -> set[str]:
    """What load_scenario reads, walked from its own models (not from the hook's table list)."""
    keys = {"name", "description", "duration", "seed"}
    keys |= _fields(app_scenario.WorldSection, "world")
    keys |= _fields(sim_params.RoverParams, "rover") | {"rover.start"}
    keys |= _fields(sim_params.DroneParams, "drone") | {"drone.start"}
    keys |= _fields(sim_params.TetherParams, "tether")
    keys |= _fields(sim_params.WinchParams, "winch", frozenset({"schedule"}))
    keys |= _fields(sim_params.WinchWaypoint, "winch.schedule")
    keys |= _fields(sim_params.LoadCellParams, "loadcell")
    for kind in typing.get_args(typing.get_args(sim_params.WindEvent)[0]):
        keys |= _fields(kind, "wind")
    # [rates] client_latency_ticks is the one the file sets (load_scenario refuses it here)
    keys |= _fields(AutopilotParams, "autopilot", frozenset({"client_latency_ticks"}))
    keys |= _fields(app_scenario.Rates, "rates")
    keys |= _fields(PathConfig, "path")
    keys |= _fields(ControllerConfig, "controller")
    keys |= _fields(app_scenario.Faults, "faults")
    keys |= _fields(app_scenario.Expect, "expect")
    return keys


def test_the_page_lists_every_field_the_loader_accepts_and_no_other():
    assert set(ROWS) == _accepted()
    assert {k.split(".")[0] for k in ROWS} == set(TOP_LEVEL_KEYS)


def _undocumented(rows: dict[str, dict[str, str]]) -> tuple[list[str], list[str]]:
    """(fields without a description, numbers without a unit)."""
    undescribed = sorted(k for k, r in rows.items() if not r["description"])
    numbers = [k for k, r in rows.items() if "float" in r["type"] or "integer" in r["type"]]
    return undescribed, sorted(k for k in numbers if not rows[k]["unit"])


def test_every_field_has_a_description_and_every_number_a_unit():
    undescribed, no_unit = _undocumented(ROWS)
    assert undescribed == [], f"fields without a description: {undescribed}"
    assert no_unit == [], f"numbers without a [unit] in their description: {no_unit}"


def test_a_field_without_a_description_fails_the_check(monkeypatch):
    monkeypatch.setattr(sim_params.TetherParams.model_fields["stiffness"], "description", None)
    undescribed, no_unit = _undocumented(_page_rows(hook.reference_markdown()))
    assert undescribed == ["tether.stiffness"]
    assert no_unit == ["tether.stiffness"]


# ---------------------------------------------------------------------------------------------
# every listed key, set to its listed default, is accepted by the loader


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"


_WIND_BASE = {"dryden": {"intensity": "light"}}


def _probe(key: str, value: Any) -> dict[str, Any]:
    """A minimal scenario that sets ``key`` to ``value``."""
    raw: dict[str, Any] = {"duration": 1.0}
    parts = key.split(".")
    if parts[:2] == ["winch", "schedule"]:
        raw["winch"] = {"schedule": [{"t": 1.0, "length": 5.0, parts[2]: value}]}
        return raw
    if parts[:2] in (["controller", "pitch"], ["controller", "yaw"]):  # an axis is given whole
        axis = ControllerConfig().model_dump(mode="json", exclude_none=True)[parts[1]]
        raw["controller"] = {parts[1]: axis}
    node = raw
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return raw


def _wind_event(kind: str) -> dict[str, Any]:
    return {"kind": kind, **_WIND_BASE.get(kind, {"force": [1.0, 0.0, 0.0]})}


def _wind_rows() -> list[tuple[str, str, str]]:
    """(kind, field, default) of each [[wind]] row, read from the page's wind sections."""
    out, kind = [], None
    for line in PAGE.splitlines():
        if line.startswith("### "):
            m = re.match(r'### `\[\[wind\]\]` kind = "([a-z_]+)"', line)
            kind = m.group(1) if m else None
            continue
        m = re.match(r"\| `([^`]+)` \| (.*) \|$", line)
        if kind and m:
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", m.group(2))]
            if cells[2] not in _NO_DEFAULT:
                out.append((kind, m.group(1), cells[2].strip("`")))
    return out


_NO_DEFAULT = ("`unset`", "`required`", "unset", "required")


def _cases() -> list[tuple[str, str]]:
    rows = sorted(ROWS.items())
    return [
        (k, r["default"])
        for k, r in rows
        if not k.startswith("wind.") and r["default"] not in _NO_DEFAULT
    ]


@pytest.mark.parametrize(("key", "default"), _cases())
def test_each_listed_key_with_its_listed_default_loads(tmp_path, key, default):
    value = tomllib.loads(f"v = {default.strip('`')}")["v"]
    raw = _probe(key, value)
    file = tmp_path / "probe.toml"
    file.write_text("\n".join(f"{k} = {_toml(v)}" for k, v in raw.items()) + "\n")
    load_scenario(file)


@pytest.mark.parametrize(("kind", "name", "default"), _wind_rows())
def test_each_wind_field_with_its_listed_default_loads(tmp_path, kind, name, default):
    value = tomllib.loads(f"v = {default}")["v"]
    file = tmp_path / "probe.toml"
    event = {**_wind_event(kind), name: value}
    file.write_text(f"duration = 1.0\nwind = [{_toml(event)}]\n")
    load_scenario(file)


@pytest.mark.parametrize("table", sorted({k.rsplit(".", 1)[0] for k in ROWS if "." in k}))
def test_a_key_the_page_does_not_list_is_refused(tmp_path, table):
    file = tmp_path / "probe.toml"
    if table == "wind":
        file.write_text(f"duration = 1.0\nwind = [{_toml({**_wind_event('step'), 'gust': 1})}]\n")
    elif table == "winch.schedule":
        file.write_text("duration = 1.0\nwinch.schedule = [{t = 1.0, length = 5.0, gust = 1}]\n")
    else:
        raw = _probe(f"{table}.gust", 1)
        file.write_text("\n".join(f"{k} = {_toml(v)}" for k, v in raw.items()) + "\n")
    with pytest.raises(ScenarioError, match="gust"):
        load_scenario(file)


def test_the_site_builds_the_page_through_the_hook():
    config = (ROOT / "mkdocs.yml").read_text()
    assert "docs/hooks/scenario_reference.py" in config
    assert hook.MARKER in (ROOT / "docs" / "scenarios.md").read_text()


def test_the_code_paths_the_pages_name_exist():
    assert hook.missing_code_paths(
        "`tetherkite.mission.adaptive.control_input` and `tetherkite.mission.adaptive.nope`"
    ) == ["tetherkite.mission.adaptive.nope"]
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert hook.missing_code_paths(page.read_text()) == [], page.name
