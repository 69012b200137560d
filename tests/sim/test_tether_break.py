"""The tether's rated load (tether.breaking_load, tetherkite.sim.winch): above it the tether
parts at the rover end, the load cell reads only its own noise, the state says when and
where, and the chain falls with the drone without a NaN."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from tests.helpers.sim import move_drone
from tetherkite.sim.params import DRONE_ATTACH_DEPTH, ROVER_ATTACH_HEIGHT
from tetherkite.sim.state import BREAK_ROVER_END
from tetherkite.sim.world import World

RATED = 12.0  # N
NOISE = 0.02  # N, the load cell's per-axis noise


def _world(segments: int, winch: bool) -> World:
    """Drone level above the braked rover on a taut 5 m tether pulled with 4 N."""
    z = ROVER_ATTACH_HEIGHT + 5.0 + 4.0 / 20.0 + DRONE_ATTACH_DEPTH
    params = {
        "drone_start": [0.0, 0.0, z],
        "tether": {"segments": segments, "breaking_load": RATED},
        "loadcell": {"noise_std": NOISE},
    }
    if winch:
        params["winch"] = {"initial_length": 5.0, "min_length": 3.0, "torque_limit": 5.0}
    w = World(params)
    w.set_rover_brake(True)
    return w


def _pull(w, force: float) -> None:
    pos = p.getBasePositionAndOrientation(w.drone_id, physicsClientId=w.cid)[0]
    vel = p.getBaseVelocity(w.drone_id, physicsClientId=w.cid)[0]
    move_drone(w, pos, vel)
    up = w.drone_mass * w.params.gravity + force
    p.applyExternalForce(w.drone_id, -1, [0, 0, up], pos, p.WORLD_FRAME, physicsClientId=w.cid)


@pytest.mark.parametrize("segments, winch", [(5, True), (20, True), (10, False)])
def test_tether_parts_above_its_rated_load_and_the_chain_falls(segments, winch):
    w = _world(segments, winch)
    attach = np.array([0.0, 0.0, -DRONE_ATTACH_DEPTH])
    n = round(4.0 / w.dt)  # the pull ramps 4 -> 20 N over 4 s
    states, cell_before, cell_after = [], [], []
    for k in range(n):
        _pull(w, 4.0 + 16.0 * k / n)
        w.step()
        s = w.state()
        states.append(s)
        if s.loadcell is not None:
            (cell_after if s.winch.broken else cell_before).append(s.loadcell)
        if s.winch.broken and len(cell_after) > 40:
            break
    broken = [s for s in states if s.winch.broken]
    intact = [s for s in states if not s.winch.broken]
    assert broken and intact, "the tether never parted"
    first, last_whole = broken[0], intact[-1]
    tension = [np.linalg.norm(s.tension_rover) for s in intact]
    # it held up to its rating, and parted on the step that would have carried more
    assert max(tension) <= RATED and tension[-1] > RATED - 0.3
    assert first.winch.break_t == last_whole.t  # the state at that step's start pulled past it
    assert first.winch.break_end == BREAK_ROVER_END
    assert all(s.winch.break_t == first.winch.break_t for s in broken)
    assert math.isnan(last_whole.winch.break_t) and last_whole.winch.break_end == 0
    assert all(s.tension_rover == (0.0, 0.0, 0.0) for s in broken)
    # the load cell: the pull before, only its noise after (the first sample may straddle)
    assert np.linalg.norm(cell_before[-1].force) > RATED - 1.0
    after = np.array([c.force for c in cell_after[1:]])
    assert np.all(np.abs(after.mean(axis=0)) < 0.015)
    assert after.std() == pytest.approx(NOISE, rel=0.3)

    # let go of the drone (rotors off): it and the chain pinned to it fall to the ground
    for _ in range(round(3.0 / w.dt)):
        w.step()
    s = w.state()
    pts = w.tether.points()
    gap = np.linalg.norm(pts[-1] - s.drone_pos - attach)
    w.close()
    assert np.all(np.isfinite(pts)) and np.all(np.isfinite(s.drone_pos))
    assert gap < 0.01, f"the pin at the drone opened by {gap:.3f} m"
    # from 10 m up to the ground (the drone may land on its side, the chain partly on it)
    assert s.drone_pos[2] < 0.3 and pts[:, 2].min() > -0.02 and pts[:, 2].max() < 0.6
    assert s.tension_rover == (0.0, 0.0, 0.0)
    assert np.allclose(s.tether_points[0], pts[0])  # no line drawn to the rover any more


def test_below_the_rating_it_holds_and_a_rated_world_reports_its_state():
    """A rating alone (no [winch]) gives a WinchState of the fixed length, never broken while
    the pull stays under it."""
    w = _world(5, winch=False)
    n = round(3.0 / w.dt)
    for k in range(n):
        _pull(w, 4.0 + 6.0 * min(k / (n // 2), 1.0))  # slowly to 10 N, then held
        w.step()
    s = w.state()
    w.close()
    assert s.winch.length == 5.0 and s.winch.speed == 0.0 and not s.winch.relaxed
    assert not s.winch.broken and math.isnan(s.winch.break_t) and s.winch.break_end == 0
    assert np.linalg.norm(s.tension_rover) == pytest.approx(10.0, abs=1.0)
