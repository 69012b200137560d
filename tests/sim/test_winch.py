"""The rover's winch (tetherkite.sim.winch): K(l) = EA / l, rate and acceleration limits, the
drum's torque limit, free spool, a reel-in at max speed at every N, and the [winch] table."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from tests.helpers.scenarios import scenario_variant
from tests.helpers.sim import move_drone, tether_span
from tetherkite.app.scenario import ScenarioError, load_scenario
from tetherkite.sim.params import (
    DRONE_ATTACH_DEPTH,
    ROVER_ATTACH_HEIGHT,
    ParamsError,
    WinchParams,
)
from tetherkite.sim.world import World

EA = 20.0 * 5.0  # N: the paper's K = 20 N/m at l_ref = 5 m (tether.stiffness at tether.length)
L_MIN = 2.0


def _rig(length: float, pull: float, segments: int = 5, **winch):
    """Rover braked at the origin, drone level right above the anchor where a pull of `pull`
    [N] holds it on a tether of `length` out (span l + pull / K(l))."""
    attach_z = -DRONE_ATTACH_DEPTH
    z = ROVER_ATTACH_HEIGHT + length + pull * length / EA - attach_z
    table = {"initial_length": length, "min_length": L_MIN, "max_length": 9.0, **winch}
    w = World({"drone_start": [0.0, 0.0, z], "tether": {"segments": segments}, "winch": table})
    w.set_rover_brake(True)
    return w, attach_z


def _pull(w, force: float) -> None:
    """The drone free along Z, level, with `force` [N] up on top of its weight."""
    pos = p.getBasePositionAndOrientation(w.drone_id, physicsClientId=w.cid)[0]
    vel = p.getBaseVelocity(w.drone_id, physicsClientId=w.cid)[0]
    move_drone(w, pos, vel)
    up = w.drone_mass * w.params.gravity + force
    p.applyExternalForce(w.drone_id, -1, [0, 0, up], pos, p.WORLD_FRAME, physicsClientId=w.cid)


@pytest.mark.parametrize("length", [3.0, 5.0, 8.0])
def test_pull_test_stiffness_is_EA_over_l_within_5_percent(length):
    """The pull of test_sim_tether (0.5 -> 8 N, slow 1 - cos ramp over 10 s) at three lengths
    out: the slope of pull against stretch is K(l) = EA / l (33.3, 20, 12.5 N/m)."""
    w, attach_z = _rig(length, 0.5)
    n = round(10.0 / w.dt)
    pulls, stretches = [], []
    for k in range(n):
        f = 0.5 + 7.5 * 0.5 * (1 - math.cos(math.pi * k / n))
        _pull(w, f)
        w.step()
        if k % 24 == 0 and k > n // 10:
            s = w.state()
            pulls.append(f)
            stretches.append(np.linalg.norm(tether_span(s, attach_z)) - length)
    assert w.state().winch.length == length  # the motor held still
    w.close()
    k_est = np.polyfit(stretches, pulls, 1)[0]
    assert k_est == pytest.approx(EA / length, rel=0.05), f"K({length}) measured {k_est:.2f} N/m"


@pytest.mark.parametrize("segments", [5, 10, 20, pytest.param(40, marks=pytest.mark.slow)])
def test_reel_in_at_max_speed_stays_finite_at_every_N(segments):
    """8 m -> 2 m at 1 m/s (ramped at 2 m/s^2) against a steady 6 N pull on the free drone:
    every point stays finite, the pin at the drone holds within 5 mm, the chain keeps its
    2 m, the tension stays within what the pull, the drone's deceleration and C(l) l_dot
    explain (< 12 N), and the winch ends at min_length."""
    w, attach_z = _rig(8.0, 6.0, segments, max_speed=1.0, max_acceleration=2.0, torque_limit=5.0)
    w.set_winch_rate(-1.0)
    tens, gaps, finite = [], [], True
    for _ in range(round(7.0 / w.dt)):
        _pull(w, 6.0)
        w.step()
        s = w.state()
        pts = w.tether.points()
        finite &= bool(np.all(np.isfinite(pts)) and np.all(np.isfinite(s.tension_drone)))
        tens.append(np.linalg.norm(s.tension_rover))
        gaps.append(np.linalg.norm(pts[-1] - s.drone_pos - [0, 0, attach_z]))
    chain = np.sum(np.linalg.norm(np.diff(w.tether.points(), axis=0), axis=1))
    for _ in range(round(3.0 / w.dt)):  # the bounce at the stop dies out
        _pull(w, 6.0)
        w.step()
    s = w.state()
    w.close()
    assert finite
    assert max(gaps) < 0.005, f"pin gap {max(gaps):.4f} m"
    assert chain == pytest.approx(L_MIN, rel=1e-3)
    assert max(tens) < 12.0 and min(tens[240:]) > 2.0, f"tension {min(tens):.2f}..{max(tens):.2f}"
    assert s.winch.length == L_MIN and s.winch.speed == 0.0
    # and at rest again the element is K(2 m) = 50 N/m: stretch 6 N / 50 N/m
    span = np.linalg.norm(tether_span(s, attach_z))
    assert span - L_MIN == pytest.approx(6.0 / 50.0, rel=0.05)


@pytest.mark.parametrize("segments", [5, 40])
def test_reel_in_against_a_held_drone_is_capped_by_the_drum(segments):
    """The drone held fixed at 8 m while the motor reels in at 2 m/s: the tension climbs to
    T_hold = torque_limit / drum_radius = 20 N and no further (the drum slips), finite."""
    w, _ = _rig(8.0, 4.0, segments, max_speed=2.0, max_acceleration=10.0, torque_limit=1.0)
    pos = np.array(w.state().drone_pos)
    w.set_winch_rate(-2.0)
    tens = []
    for _ in range(round(4.0 / w.dt)):
        move_drone(w, pos)
        w.step()
        tens.append(np.linalg.norm(w.state().tension_rover))
    pts = w.tether.points()
    s = w.state()
    w.close()
    assert np.all(np.isfinite(pts))
    assert max(tens) <= 20.0 + 1e-9 and tens[-1] == pytest.approx(20.0)
    assert s.winch.length > L_MIN + 1.0  # held out by the pull, short of where the motor went


def test_rate_and_acceleration_limits_and_the_end_stops():
    """A 5 m/s command pays out at max_speed 0.5 m/s, every change of speed within
    max_acceleration 1 m/s^2, stopping exactly at max_length; then back to min_length."""
    w, _ = _rig(5.0, 4.0, max_length=6.5, max_speed=0.5, max_acceleration=1.0)
    speeds, lengths = [], []
    for rate, seconds in ((5.0, 4.5), (-5.0, 10.0)):
        w.set_winch_rate(rate)
        for _ in range(round(seconds / w.dt)):
            _pull(w, 4.0)
            w.step()
            speeds.append(w.state().winch.speed)
            lengths.append(w.state().winch.length)
    w.close()
    speeds, lengths = np.array(speeds), np.array(lengths)
    acc = np.abs(np.diff(speeds)) / w.dt
    assert np.max(np.abs(speeds)) == pytest.approx(0.5, abs=1e-9)
    assert np.max(acc) <= 1.0 * (1 + 1e-6) + 1e-6, f"acceleration {np.max(acc):.3f} m/s^2"
    assert lengths.min() >= L_MIN - 1e-12 and lengths.max() <= 6.5 + 1e-12
    stop = round(4.5 / w.dt) - 1
    assert lengths[stop] == 6.5 and speeds[stop] == 0.0
    assert lengths[-1] == L_MIN and speeds[-1] == 0.0
    # the line's own rate: the length's change per step is the speed reported
    assert np.allclose(np.diff(lengths) / w.dt, speeds[1:], atol=1e-9)


def test_torque_limit_back_drives_the_drum():
    """torque_limit 0.5 N m on a 0.05 m drum holds 10 N: the drone carried up at 0.3 m/s with
    the motor commanded still, the tension rises to 10 N and stays there while the line
    pays out at 0.3 / (1 + T / EA) = 0.273 m/s (the stretch grows with l)."""
    w, _ = _rig(5.0, 4.0, torque_limit=0.5, drum_radius=0.05)
    pos0 = np.array(w.state().drone_pos)
    v = 0.3
    tens, speeds = [], []
    for k in range(round(5.0 / w.dt)):
        move_drone(w, pos0 + [0, 0, v * k * w.dt], (0, 0, v))
        w.step()
        tens.append(np.linalg.norm(w.state().tension_rover))
        speeds.append(w.state().winch.speed)
    length = w.state().winch.length
    w.close()
    assert max(tens) <= 10.0 + 1e-9 and min(tens[-240:]) == pytest.approx(10.0, abs=1e-6)
    assert np.mean(speeds[-240:]) == pytest.approx(v / (1 + 10.0 / EA), rel=0.02)
    assert length > 5.8


def test_relaxed_drum_free_spools():
    """Relaxed (free spool), the drone carried away at 0.3 m/s: no tension at all, the line
    runs out at the drone's speed; engaged again, the motor holds the length and the pull
    comes back."""
    w, _ = _rig(5.0, 4.0)
    pos0 = np.array(w.state().drone_pos)
    v = 0.3
    w.set_winch_relaxed(True)
    tens = []
    for k in range(round(3.0 / w.dt)):
        move_drone(w, pos0 + [0, 0, v * k * w.dt], (0, 0, v))
        w.step()
        tens.append(np.linalg.norm(w.state().tension_rover))
    s = w.state().winch
    assert s.relaxed and max(tens[5:]) == 0.0
    # the line ran out to the span: its stretch of 4 N (0.2 m) at once, then 0.9 m in 3 s
    assert s.speed == pytest.approx(v, rel=0.02)
    assert s.length == pytest.approx(5.0 + 4.0 * 5.0 / EA + 0.9, abs=0.02)
    w.set_winch_relaxed(False)
    top = pos0 + [0, 0, v * round(3.0 / w.dt) * w.dt]
    for k in range(120):
        move_drone(w, top + [0, 0, 0.5 * k * w.dt], (0, 0, 0.5))
        w.step()
    held = w.state()
    w.close()
    assert not held.winch.relaxed and held.winch.speed == 0.0
    assert np.linalg.norm(held.tension_rover) > 3.0


def test_setters_validate_and_are_no_ops_without_a_winch():
    w = World()
    for bad in (math.nan, math.inf, "fast", None):
        with pytest.raises(ValueError, match="winch rate"):
            w.set_winch_rate(bad)
    for bad in (0.5, "yes", None, 2):
        with pytest.raises(ValueError, match="winch relaxed"):
            w.set_winch_relaxed(bad)
    w.set_winch_rate(0.3)
    w.set_winch_relaxed(True)
    w.step()
    assert w.state().winch is None  # the paper's world: no winch field at all
    w.close()


def test_winch_params_validate_lengths_and_schedule():
    WinchParams(schedule=[{"t": 0.0, "length": 4.0}, {"t": 5.0, "length": 7.0}])
    bad = [
        ({"min_length": 3.0, "initial_length": 2.0}, "initial_length"),
        ({"min_length": 6.0, "max_length": 5.0, "initial_length": 5.5}, "max_length"),
        ({"schedule": [{"t": 1.0, "length": 4.0}, {"t": 1.0, "length": 5.0}]}, r"schedule\[1\].t"),
        ({"schedule": [{"t": 1.0, "length": 40.0}]}, r"schedule\[0\].length"),
    ]
    for kwargs, field in bad:
        with pytest.raises(ValueError, match=field):
            WinchParams(**kwargs)
        with pytest.raises(ParamsError, match=rf"winch\.{field}: must be"):
            World({"winch": kwargs})


WINCH_TABLE = """[tether]
length = 5.0
stiffness = 20.0
damping = 1.0
breaking_load = 30.0

[winch]
initial_length = 4.0
min_length = 3.0
max_length = 7.0
max_speed = 0.3
max_acceleration = 0.5
torque_limit = 2.0
drum_radius = 0.04
[[winch.schedule]]
t = 5.0
length = 7.0
[[winch.schedule]]
t = 15.0
length = 5.0
"""


def _winch_file(tmp_path, table: str = WINCH_TABLE, name: str = "winch"):
    pattern = r"^\[tether\]\nlength = 5.0\nstiffness = 20.0\ndamping = 1.0\n"
    return scenario_variant(tmp_path, name, {pattern: table})


def test_scenario_winch_table_composes_and_starts_at_the_initial_length(tmp_path):
    sc = load_scenario(_winch_file(tmp_path))
    wp = sc.world.winch
    assert (wp.initial_length, wp.min_length, wp.max_length) == (4.0, 3.0, 7.0)
    assert (wp.max_speed, wp.max_acceleration, wp.torque_limit, wp.drum_radius) == (
        0.3, 0.5, 2.0, 0.04,
    )  # fmt: skip
    assert [(s.t, s.length) for s in wp.schedule] == [(5.0, 7.0), (15.0, 5.0)]
    assert sc.world.tether.breaking_load == 30.0
    # the equilibrium start on the 4 m line: reach l + T_eq / K(l), K(4) = 25 N/m
    rover_top = ROVER_ATTACH_HEIGHT
    x, _, z = sc.world.drone_start
    reach = math.hypot(x, z - DRONE_ATTACH_DEPTH - rover_top)
    assert reach == pytest.approx(4.0 + 4.0 / 25.0, rel=1e-9)
    with World(sc.world) as w:
        w.step()
        s = w.state()
        assert s.winch.length == 4.0
        assert np.linalg.norm(s.tension_rover) == pytest.approx(4.0, rel=0.02)


@pytest.mark.parametrize(
    "old, new, field",
    [
        ("max_speed = 0.3", "max_sped = 0.3", "winch.max_sped"),
        ("initial_length = 4.0", "initial_length = 8.0", "winch.initial_length"),
        ("initial_length = 4.0", "initial_length = -1.0", "winch.initial_length"),
        ("torque_limit = 2.0", "torque_limit = 0.0", "winch.torque_limit"),
        ("t = 15.0", "t = 2.0", r"winch.schedule\[1\].t"),
        ("t = 15.0\nlength = 5.0", "t = 15.0\nlength = 9.0", r"winch.schedule\[1\].length"),
        ("t = 15.0\nlength = 5.0", "t = 15.0\nlenght = 5.0", r"winch.schedule\[1\].len\w+"),
        ("breaking_load = 30.0", "breaking_load = -3.0", "tether.breaking_load"),
    ],
)
def test_bad_winch_table_names_file_and_field(tmp_path, old, new, field):
    assert old in WINCH_TABLE
    path = _winch_file(tmp_path, WINCH_TABLE.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=rf"winch\.toml: {field}: ") as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_winch_state_is_the_frozen_dataclass_of_the_drum():
    """World.view's per-step WinchState (built without the dataclass's __init__) equals the one
    the constructor gives from the drum's values, field for field, and stays frozen."""
    import dataclasses

    from tetherkite.sim.state import WinchState

    w, _ = _rig(5.0, 2.0)
    w.set_winch_rate(0.3)
    for _ in range(48):
        w.step()
    s = w.state().winch
    drum = w.winch
    expected = WinchState(
        length=drum.length, speed=drum.speed, relaxed=drum.relaxed, broken=drum.broken,
        break_t=drum.break_t, break_end=drum.break_end,
    )  # fmt: skip
    assert type(s) is WinchState
    assert dataclasses.astuple(s)[:4] == dataclasses.astuple(expected)[:4]
    assert s.speed > 0.0 and s.length > 5.0  # paying out: a state that moved
    assert math.isnan(s.break_t) and s.break_end == expected.break_end == 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.length = 1.0  # type: ignore[misc]
    w.close()
