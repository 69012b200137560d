"""World.view(): the firmware's per-step read, and its full snapshot taken late.

The simulator reads ``World.view()`` at every step and builds the full WorldState only where a
control tick or a stream asks for it. A view's ``full()`` asked for steps later must be the
state of its own step: the momentum walk of the tether (f_drone, the segment tensions) is
deferred to that moment and must not see later steps' values.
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


def _same(a, b) -> None:
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if field.name == "loadcell":
            assert x.t == y.t and np.array_equal(x.force, y.force), field.name
        elif field.name == "winch":
            assert x == y, field.name
        else:
            assert np.array_equal(x, y), field.name


def _flown(steps: int, *, late: int):
    """A world flown ``steps`` steps climbing on its tether; the view of the last step and,
    ``late`` steps after it, that view's full state (None when late is 0: taken at once)."""
    w = World(PARAMS)
    w.set_rotor_speeds([w.hover_speed() * 1.15] * 4)
    w.set_wheel_speeds(1.0, 1.0)
    for _ in range(steps):
        w.step()
    view = w.view()
    now = w.state() if late == 0 else None
    for _ in range(late):
        w.step()
    full = view.full()
    w.close()
    return view, full, now


def test_late_full_snapshot_is_the_step_own_state():
    view, at_once, now = _flown(600, late=0)
    assert now is at_once  # state() at a step is that step's view's snapshot
    _, late, _ = _flown(600, late=7)
    _same(at_once, late)
    # the tether was working and moving: a walk reading later steps would differ
    assert np.linalg.norm(at_once.tension_drone) > 0.5
    _, later, _ = _flown(607, late=0)
    assert not np.array_equal(later.tension_drone, at_once.tension_drone)
    assert not np.array_equal(later.tether_segment_tension, at_once.tether_segment_tension)


def test_view_fields_are_named_and_match_the_full_state():
    view, full, _ = _flown(300, late=0)
    for name in ("rover", "drone"):
        body = getattr(view, name)
        for part in ("pos", "quat", "vel", "omega"):
            assert np.array_equal(getattr(full, f"{name}_{part}"), getattr(body, part))
        assert getattr(full, name) == body  # the WorldState offers the same named read
    assert view.drone.pos[2] > 1.0 and view.drone.vel[2] > 0.0  # climbing on its tether
    assert view.t == full.t and view.loadcell is full.loadcell
    assert np.array_equal(view.tether_points, full.tether_points)  # the rest from full()
