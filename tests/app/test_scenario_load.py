"""Scenario files: the packaged ones load, malformed ones are rejected naming file and field."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from tetherkite.app import scenario as sc

BAD = Path(__file__).parents[1] / "data" / "bad_scenarios"
BAD_FILES = sorted(BAD.glob("*.toml"))
REQUIRED = {
    "ground-start",
    "paper-fuzzy",
    "paper-wind",
    "experiment-line",
    "experiment-circle",
    "gust-1cos",
    "dryden-moderate",
    "offboard-loss",
    "smoke",
}


def _header(path: Path, key: str) -> str:
    match = re.search(rf"^# {key}: (.+)$", path.read_text(), re.MULTILINE)
    assert match, f"{path.name} lacks its '# {key}:' header"
    return match.group(1).strip()


def test_at_least_ten_malformed_files_ship():
    assert len(BAD_FILES) >= 10


@pytest.mark.parametrize("path", BAD_FILES, ids=[p.stem for p in BAD_FILES])
def test_malformed_file_is_rejected_naming_file_and_field(path: Path):
    field, expected = _header(path, "expect-field"), _header(path, "expect-text")
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(path)
    err = info.value
    assert err.field == field
    message = str(err)
    # "<file>: <dotted.field>: <what was expected>, got <value>"
    assert message.startswith(f"{path}: {field}: ")
    assert expected in err.expected
    assert ", got " in message


def test_message_format_matches_the_issue_example():
    path = BAD / "tether-negative-stiffness.toml"
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(path)
    assert str(info.value) == f"{path}: tether.stiffness: must be > 0, got -3"


def test_all_required_scenarios_are_packaged_and_load():
    names = set(sc.packaged_scenarios())
    assert REQUIRED <= names
    for name in sorted(names):
        s = sc.load_scenario(name)
        assert s.name == name
        assert s.duration > 0
        w = s.world
        m = s.mission
        assert m.duration == s.duration
        assert m.control_hz == s.rates.control_hz
        assert w.seed == s.seed
        assert s.expect.given(), f"{name} has no pass criteria"


def test_default_is_the_packaged_paper_fuzzy_scenario(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # works from any folder
    path = sc.scenario_path(None)
    assert path.is_file() and path.name == "paper-fuzzy.toml"
    s = sc.load_scenario(None)
    assert s.name == "paper-fuzzy"


def test_paper_fuzzy_holds_the_papers_numbers():
    s = sc.load_scenario("paper-fuzzy")
    w = s.world
    m = s.mission
    assert w.rover.mass == 3.0 and w.drone.mass == 1.0
    assert (w.tether.stiffness, w.tether.damping, w.tether.length) == (20.0, 1.0, 5.0)
    assert tuple(m.path.goal) == (-5.0, 5.0)
    assert tuple(m.path.k_g_p) == (0.4, 0.4) and tuple(m.path.k_g_d) == (1.0, 1.0)
    assert m.controller.kind == "fuzzy"
    assert m.drone_mass == 1.0
    assert s.expect.rover_goal_error_max == pytest.approx(0.1)
    assert s.expect.tension_band == (3.5, 4.5)
    assert s.expect.tether_angle_band_deg == (65.0, 75.0)


def test_paper_wind_holds_the_papers_wind_and_gains():
    s = sc.load_scenario("paper-wind")
    m = s.mission
    assert tuple(m.path.goal) == (-5.0, 3.0)
    assert tuple(m.path.k_g_p) == (1.0, 0.1)
    assert m.controller.kind == "adaptive"
    (event,) = s.world.wind
    assert event.kind == "constant"
    assert tuple(event.force)[:2] == (6.0, 1.0)


@pytest.mark.parametrize("name", ["paper-fuzzy", "paper-wind", "smoke", "experiment-line"])
def test_drone_starts_at_its_equilibrium_on_a_slightly_taut_tether(name):
    """Eq. 4-6: at equilibrium the tether, stretched to carry T_eq, leans at alpha_eq."""
    s = sc.load_scenario(name)
    w = s.world
    c = s.mission.controller
    rover = w.rover_start
    drone = w.drone_start
    top, below = sc.attachment_heights(w.drone.variant)
    dx, dy, dz = drone[0] - rover[0], drone[1] - rover[1], drone[2] - below - top
    reach = math.sqrt(dx * dx + dy * dy + dz * dz)
    stretch = reach - w.tether.length
    assert stretch * w.tether.stiffness == pytest.approx(c.T_eq, rel=0.02)  # taut, carrying T_eq
    assert math.atan2(dz, math.hypot(dx, dy)) == pytest.approx(c.alpha_eq, abs=math.radians(0.5))


def test_unknown_name_lists_the_packaged_ones():
    with pytest.raises(sc.ScenarioError) as info:
        sc.scenario_path("no-such-scenario")
    assert "paper-fuzzy" in str(info.value)


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(sc.ScenarioError) as info:
        sc.load_scenario(tmp_path / "absent.toml")
    assert info.value.field == "file"


def test_the_top_level_keys_readers_share_are_the_schemas():
    """The ground client refuses an unknown table by the shared list of top-level keys: it must
    be exactly the application's schema."""
    from tetherkite.common.scenario_files import TOP_LEVEL_KEYS

    assert set(sc._File.model_fields) == TOP_LEVEL_KEYS
