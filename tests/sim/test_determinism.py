"""Two runs with the same parameters and seed give bit-identical states after 10 s."""

from __future__ import annotations

import dataclasses

import numpy as np

from tetherkite.sim.world import World

PARAMS = {
    "seed": 11,
    "loadcell": {"noise_std": 0.02},
    "wind": [
        {"kind": "dryden", "intensity": "light", "mean_air_velocity": [1.0, 0.5, 0.0]},
        {"kind": "one_minus_cosine", "t_start": 2.0, "duration": 2.0, "force": [1, 0, 0]},
    ],
}


def _run(params):
    w = World(params)
    w.set_rotor_speeds([w.hover_speed() * 1.1] * 4)
    w.set_wheel_speeds(2.0, 1.5)
    w.run(10.0)
    s = w.state()
    w.close()
    return s


def test_same_seed_bit_identical_after_10_s():
    a, b = _run(PARAMS), _run(PARAMS)
    assert a.t == b.t and a.t > 9.99
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if field.name == "loadcell":
            assert x.t == y.t and np.array_equal(x.force, y.force)
        else:
            assert np.array_equal(x, y), field.name


def test_another_seed_differs():
    a, b = _run(PARAMS), _run({**PARAMS, "seed": 12})
    assert not np.array_equal(a.drone_pos, b.drone_pos)
