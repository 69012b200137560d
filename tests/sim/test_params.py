"""Bad world parameters: a clear error naming the field, before anything is simulated."""

from __future__ import annotations

import subprocess
import sys

import pybullet as p
import pytest

from tetherkite.sim.params import ParamsError, WorldParams, parse_world_params
from tetherkite.sim.world import World

BAD = [
    ({"rover": {"mass": -1.0}}, "rover.mass"),
    ({"drone": {"mass": -0.5}}, "drone.mass"),
    ({"tether": {"length": 0.0}}, "tether.length"),
    ({"tether": {"segments": 0}}, "tether.segments"),
    (
        {"tether": {"segments": 41}},
        "tether.segments",
    ),  # one multibody holds 40 (tetherkite.sim.tether)
    ({"tether": {"stiffness": float("nan")}}, "tether.stiffness"),
    ({"loadcell": {"bias": [0.0, float("nan"), 0.0]}}, "loadcell.bias.1"),
    ({"wind": [{"kind": "hurricane", "force": [1, 0, 0]}]}, "wind.0"),
    ({"wind": [{"kind": "step", "t_start": 1.0}]}, "wind.0"),  # neither force nor air_velocity
    ({"wind": [{"kind": "dryden", "w20": -3.0}]}, "wind.0.w20"),
    ({"rover": {"mas": 3.0}}, "rover.mas"),  # unknown key
]


@pytest.mark.parametrize("data, field", BAD, ids=[f for _, f in BAD])
def test_bad_parameter_names_its_field(data, field):
    with pytest.raises(ParamsError) as info:
        parse_world_params(data)
    assert any(line.startswith(f"{field}: ") and ", got " in line for line in info.value.lines), (
        info.value.lines
    )


def _connected() -> list[int]:
    return [i for i in range(64) if p.isConnected(i)]


def test_world_rejects_bad_parameters_before_connecting():
    before = _connected()
    with pytest.raises(ParamsError, match=r"tether\.segments: .*, got 0"):
        World({"tether": {"segments": 0}})
    assert _connected() == before  # nothing was simulated
    # positive control: a good World does connect, and the check sees it
    w = World({"tether": {"segments": 1}})
    try:
        assert _connected() == sorted([*before, w.cid])
    finally:
        w.close()


def test_unknown_wind_kind_lists_the_kinds():
    with pytest.raises(ParamsError) as info:
        parse_world_params({"wind": [{"kind": "tornado", "force": [1, 0, 0]}]})
    assert "one_minus_cosine" in str(info.value) and "dryden" in str(info.value)


def test_defaults_are_the_papers():
    w = WorldParams()
    assert (w.tether.length, w.tether.stiffness, w.tether.damping) == (5.0, 20.0, 1.0)
    assert w.rover.mass == 3.0 and w.loadcell.rate_hz == 80.0 and w.physics_hz == 240.0
    d = w.drone.resolved()
    assert (d["mass"], d["k_f"], d["arm_length"]) == (1.0, 2.2e-4, 0.12)
    cf = WorldParams(drone={"variant": "crazyflie"}).drone.resolved()
    assert cf["mass"] == pytest.approx(0.027)


def _loads_pybullet(module: str) -> bool:
    code = f"import sys, {module}; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip() == "True"


def test_params_module_loads_without_pybullet():
    assert not _loads_pybullet("tetherkite.sim.params")
    assert _loads_pybullet("tetherkite.sim.world")  # positive control: the check sees it
