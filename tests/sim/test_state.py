"""World.state(): the world after a step, one snapshot for the firmware and the truth.

The firmware reads the vehicles by name (``WorldState.rover`` / ``.drone``: position, quaternion,
velocity, angular velocity); the truth records every field. A state is its own step's: later
steps leave it as it was, and the tether's momentum walk (f_drone, the segment tensions) is of
that step.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tetherkite.sim.world import World

PARAMS = {
    "seed": 5,
    "loadcell": {"noise_std": 0.02},
    "wind": [{"kind": "dryden", "intensity": "light", "mean_air_velocity": [1.0, 0.5, 0.0]}],
}


def _climbing(steps: int) -> World:
    """A world flown ``steps`` steps climbing on its tether, the rover driving."""
    w = World(PARAMS)
    w.set_rotor_speeds([w.hover_speed() * 1.15] * 4)
    w.set_wheel_speeds(1.0, 1.0)
    for _ in range(steps):
        w.step()
    return w


def _copy(state):
    return {f.name: np.copy(getattr(state, f.name)) for f in dataclasses.fields(state)
            if f.name not in ("loadcell", "winch")}  # fmt: skip


def test_a_state_is_its_own_steps_after_later_steps():
    w = _climbing(600)
    state = w.state()
    assert w.state() is state  # built once per step
    before = _copy(state)
    for _ in range(7):
        w.step()
    later = w.state()
    assert later is not state and later.t > state.t
    for name, value in before.items():
        assert np.array_equal(getattr(state, name), value), name
    # the tether was working and moving: a later step's walk differs
    assert np.linalg.norm(state.tension_drone) > 0.5
    assert not np.array_equal(later.tension_drone, state.tension_drone)
    assert not np.array_equal(later.tether_segment_tension, state.tether_segment_tension)
    w.close()


def test_the_vehicles_are_named_fields_of_the_state():
    w = _climbing(300)
    state = w.state()
    for name in ("rover", "drone"):
        body = getattr(state, name)
        for part in ("pos", "quat", "vel", "omega"):
            assert np.array_equal(getattr(state, f"{name}_{part}"), getattr(body, part))
            assert isinstance(getattr(body, part), tuple)
    assert state.drone.pos[2] > 1.0 and state.drone.vel[2] > 0.0  # climbing on its tether
    assert state.rover.vel[0] ** 2 + state.rover.vel[1] ** 2 > 0.0  # the rover drives
    # the tether runs from the rover's anchor to the drone's attachment
    anchor = np.array(w.rover_anchor()[0])
    assert np.allclose(state.tether_points[0], anchor)
    attach = state.drone_pos + w.drone_attach_local  # level enough at 300 steps
    assert np.linalg.norm(state.tether_points[-1] - attach) < 0.02
    w.close()
