"""The tether is elastic (K, C of the paper, §6.1) and tension-only."""

from __future__ import annotations

import math
import os

import numpy as np
import pybullet as p
import pytest

from tests.helpers.sim import move_drone, tether_span
from tetherkite.sim.params import DRONE_ATTACH_DEPTH, ROVER_ATTACH_HEIGHT
from tetherkite.sim.tether import LINK_RADIUS, chain_layout
from tetherkite.sim.world import World

K, C, L = 20.0, 1.0, 5.0
#: the default N and the long chains that diverged before the multibody chain (TK_SEGMENTS=a,b)
SEGMENTS = [int(n) for n in os.environ.get("TK_SEGMENTS", "5,10,20").split(",")]
per_n = pytest.mark.parametrize("segments", SEGMENTS)


def _rig(pull: float, segments: int):
    """Rover braked at the origin, drone level right above its anchor where a pull of `pull`
    [N] holds it (span L + pull / K): the rig starts at rest, with no bounce to wait out (an
    undamped-looking start would swing the drone through the slack range for seconds, since
    zeta = C / (2 sqrt(K m)) is only 0.11)."""
    attach_z = -DRONE_ATTACH_DEPTH
    z = ROVER_ATTACH_HEIGHT + L + pull / K - attach_z
    w = World({"drone_start": [0.0, 0.0, z], "tether": {"segments": segments}})
    w.set_rover_brake(True)
    assert w.drone_attach_local[2] == attach_z
    return w, attach_z


@per_n
def test_pull_test_stretch_gives_K_within_5_percent(segments):
    w, attach_z = _rig(0.5, segments)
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


@per_n
def test_velocity_step_gives_C_within_10_percent(segments):
    w, attach_z = _rig(4.0, segments)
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
            # the element's force of a step is computed at the step's start (the rig's pose
            # and speed there), as the wind tests time theirs
            ts.append((k - 1) * w.dt)
            tens.append(np.linalg.norm(w.state().tension_rover))
    slope, intercept = np.polyfit(ts, tens, 1)
    c_est = (intercept - t0) / v
    w.close()
    assert abs(c_est - C) / C < 0.10, f"C measured {c_est:.3f} N s/m"
    assert abs(slope / v - K) / K < 0.05  # the same ramp shows K again


@per_n
def test_slack_tether_does_not_push(segments):
    """Ends 2.8 m apart on a 5 m tether: once the chain has come to rest on the ground, the
    load cell (noise off) reads < 0.05 N."""
    w = World({"drone_start": [0.5, 0.0, 3.0], "tether": {"segments": segments}})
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


@per_n
def test_tension_at_both_ends_agree_when_taut_and_at_rest(segments):
    w, attach_z = _rig(4.0, segments)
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
    assert np.all(np.asarray(s.tether_segment_tension) > 1.9)
    assert abs(np.linalg.norm(s.tension_rover) - K * 0.1) < 0.1


@pytest.mark.parametrize("segments", [5, 10, 20, 40])
def test_chain_stays_whole_under_40_N(segments):
    """A pull ramped to 40 N over 3 s (ten times T_eq): no divergence at any N (links of 0.125
    to 1 g against the 1 kg drone), the pin at the drone holds within 5 mm, the chain keeps its
    length, and the tension is still K times the stretch (5 %)."""
    w, attach_z = _rig(0.5, segments)
    weight = w.drone_mass * w.params.gravity
    n = round(3.0 / w.dt)
    gaps = []
    for k in range(n + 240):
        f = 0.5 + 39.5 * 0.5 * (1 - math.cos(math.pi * min(k / n, 1.0)))
        pos = p.getBasePositionAndOrientation(w.drone_id, physicsClientId=w.cid)[0]
        vel = p.getBaseVelocity(w.drone_id, physicsClientId=w.cid)[0]
        move_drone(w, pos, vel)
        p.applyExternalForce(
            w.drone_id, -1, [0, 0, weight + f], pos, p.WORLD_FRAME, physicsClientId=w.cid
        )
        w.step()
        s = w.state()
        gaps.append(np.linalg.norm(w.tether.points()[-1] - s.drone_pos - [0, 0, attach_z]))
    joints = w.tether.points()
    w.close()
    assert np.all(np.isfinite(gaps)) and max(gaps) < 0.005, f"pin gap {max(gaps):.4f} m"
    assert np.sum(np.linalg.norm(np.diff(joints, axis=0), axis=1)) == pytest.approx(L, rel=1e-3)
    stretch = np.linalg.norm(tether_span(s, attach_z)) - L
    assert np.linalg.norm(s.tension_rover) == pytest.approx(K * stretch, rel=0.05)
    assert np.linalg.norm(s.tension_rover) > 35.0


@pytest.mark.parametrize("n", [1, 2, 5, 10, 20, 40])
@pytest.mark.parametrize(
    "a, d",
    [((0, 0, 0.1), (1.8, 0, 4.8)), ((0, 0, 0.1), (0.5, 0, 3.0)), ((0, 0, 0.1), (2.8, 1, 0.4))],
)
def test_chain_layout_has_rigid_links_and_meets_the_drone(n, a, d):
    """The multibody's links are rigid: the start layout must give each exactly l / N, end at
    the drone, start at the anchor when folded (N >= 2) or short of it when stretched, and
    stay off the ground."""
    pts = chain_layout(np.array(a, float), np.array(d, float), L, n)
    assert pts.shape == (n + 1, 3)
    assert np.allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), L / n, rtol=1e-9)
    assert np.allclose(pts[-1], d)
    span = np.linalg.norm(np.subtract(d, a))
    if span >= L or n == 1:
        assert np.linalg.norm(pts[0] - a) == pytest.approx(abs(span - L), abs=1e-9)
    else:
        assert np.allclose(pts[0], a)
        assert pts[:, 2].min() >= LINK_RADIUS + 0.05 - 1e-9
