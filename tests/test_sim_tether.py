"""The tether is elastic (K, C of the paper, §6.1) and tension-only."""

from __future__ import annotations

import math
import os

import numpy as np
import pybullet as p

from sim.params import DRONE_ATTACH_DEPTH, ROVER_ATTACH_HEIGHT
from sim.world import World
from tests._sim_helpers import move_drone, tether_span

K, C, L = 20.0, 1.0, 5.0
SEGMENTS = int(os.environ.get("TK_SEGMENTS", "5"))


def _rig(pull: float):
    """Rover braked at the origin, drone level right above its anchor where a pull of `pull`
    [N] holds it (span L + pull / K): the rig starts at rest, with no bounce to wait out (an
    undamped-looking start would swing the drone through the slack range for seconds, since
    zeta = C / (2 sqrt(K m)) is only 0.11)."""
    attach_z = -DRONE_ATTACH_DEPTH
    z = ROVER_ATTACH_HEIGHT + L + pull / K - attach_z
    w = World({"drone_start": [0.0, 0.0, z], "tether": {"segments": SEGMENTS}})
    w.set_rover_brake(True)
    assert w.drone_attach_local[2] == attach_z
    return w, attach_z


def test_pull_test_stretch_gives_K_within_5_percent():
    w, attach_z = _rig(0.5)
    weight = w.drone_mass * w.params.gravity
    rise = 10.0  # s; a slow (1 - cos) ramp of the pull from 0.5 N to 8 N
    n = round(rise / w.dt)
    pulls, stretches = [], []

    for k in range(n):
        f = 0.5 + 7.5 * 0.5 * (1 - math.cos(math.pi * k / n))
        pos = p.getBasePositionAndOrientation(w.drone_id, physicsClientId=w.cid)[0]
        vel = p.getBaseVelocity(w.drone_id, physicsClientId=w.cid)[0]
        move_drone(w, pos, vel)  # level, no rotation
        p.applyExternalForce(
            w.drone_id, -1, [0, 0, weight + f], pos, p.WORLD_FRAME, physicsClientId=w.cid
        )
        w.step()
        if k % 24 == 0 and k > n // 10:
            s = w.state()
            pulls.append(f)
            stretches.append(np.linalg.norm(tether_span(s, attach_z)) - L)
    k_est = np.polyfit(stretches, pulls, 1)[0]
    w.close()
    assert abs(k_est - K) / K < 0.05, f"K measured {k_est:.2f} N/m"


def test_velocity_step_gives_C_within_10_percent():
    w, attach_z = _rig(4.0)
    d0 = L + 4.0 / K  # taut at 4 N
    top = w.state().tether_points[0][2]
    z0 = top + d0 - attach_z
    for _ in range(240):
        move_drone(w, (0.0, 0.0, z0))
        w.step()
    t0 = np.linalg.norm(w.state().tension_rover)
    v = 0.2  # m/s, upward from t = 0
    ts, tens = [], []
    for k in range(1, 121):
        move_drone(w, (0.0, 0.0, z0 + v * (k - 1) * w.dt), (0.0, 0.0, v))
        w.step()
        if k >= 12:  # after the first links have caught up (50 ms)
            ts.append(k * w.dt)
            tens.append(np.linalg.norm(w.state().tension_rover))
    slope, intercept = np.polyfit(ts, tens, 1)
    c_est = (intercept - t0) / v
    w.close()
    assert abs(c_est - C) / C < 0.10, f"C measured {c_est:.3f} N s/m"
    assert abs(slope / v - K) / K < 0.05  # the same ramp shows K again


def test_slack_tether_does_not_push():
    """Ends 2.8 m apart on a 5 m tether: once the chain has come to rest on the ground, the
    load cell (noise off) reads < 0.05 N."""
    w = World({"drone_start": [0.5, 0.0, 3.0]})
    w.set_rover_brake(True)
    pos = w.state().drone_pos
    peak, samples = [], []
    for k in range(240 * 8):
        move_drone(w, pos)
        w.step()
        if k >= 240 * 7:
            s = w.state()
            peak.append(np.linalg.norm(s.tension_rover))
            if s.loadcell is not None:
                samples.append(np.linalg.norm(s.loadcell.force))
    w.close()
    assert len(samples) == 80
    assert max(peak) < 0.05 and max(samples) < 0.05, f"slack tension {max(peak):.4f} N"


def test_tension_at_both_ends_agree_when_taut_and_at_rest():
    w, attach_z = _rig(4.0)
    top = w.state().tether_points[0][2]
    for _ in range(480):
        move_drone(w, (0.0, 0.0, top + L + 0.1 - attach_z))
        w.step()
    s = w.state()
    w.close()
    chain_weight = w.params.tether.mass_per_metre * L * w.params.gravity
    # the drone's end carries the chain's weight in addition to what the rover's end feels
    assert s.tension_rover[2] == np.float64(s.tension_rover[2])
    assert abs(-s.tension_drone[2] - s.tension_rover[2] - chain_weight) < 0.01
    assert np.all(s.tether_segment_tension > 1.9)
    assert abs(np.linalg.norm(s.tension_rover) - K * 0.1) < 0.1
