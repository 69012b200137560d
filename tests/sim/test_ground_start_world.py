"""The `ground-start` world (issue 11): the drone landed on its skids beside the braked rover on a
slack tether stays put with its rotors stopped, and a scripted climb to MIS_TAKEOFF_ALT (2.5 m)
pays the folded tether out without NaN, with finite constraint forces and links that keep
their length."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from tetherkite.app.scenario import load_scenario
from tetherkite.sim.world import World

REST_S = 30.0  # s of sim time at rest
DRIFT_MAX = 0.01  # m
SLACK_READING_MAX = 0.2  # N, the load cell on a slack tether
TAKEOFF_ALT = 2.5  # m, PX4's MIS_TAKEOFF_ALT


def _world() -> World:
    w = World(load_scenario("ground-start").world)
    w.set_rover_brake(True)  # a disarmed rover holds its wheels
    return w


def _finite(state) -> bool:
    arrays = (state.drone_pos, state.drone_quat, state.drone_vel, state.tether_points)
    return all(np.isfinite(a).all() for a in (*arrays, state.tension_drone, state.tension_rover))


def _rest(w: World, seconds: float, push=None) -> dict:
    """Step ``seconds`` with the rotors stopped; ``push`` (a world force [N] on the drone for
    the first 0.5 s) is the positive control of the drift measure."""
    s = w.state()
    start, rover = np.array(s.drone_pos), np.array(s.rover_pos)
    readings, finite, contact, speed = [], True, True, 0.0
    for i in range(round(seconds / w.dt)):
        if push is not None and i * w.dt < 0.5:
            p.applyExternalForce(
                w.drone_id, -1, push, list(s.drone_pos), p.WORLD_FRAME, physicsClientId=w.cid
            )
        w.step()
        s = w.state()
        finite &= _finite(s)
        contact &= s.drone_contact_ground
        if i * w.dt > 1.0:
            speed = max(speed, float(np.linalg.norm(s.drone_vel)))
        if s.loadcell is not None:
            readings.append(float(np.linalg.norm(s.loadcell.force)))
    return {
        "drift": float(np.linalg.norm(s.drone_pos - start)),
        "rover_drift": float(np.linalg.norm(s.rover_pos - rover)),
        "reading_max": max(readings),
        "finite": finite,
        "contact": contact,
        "speed_max": speed,
        "rotors": np.array(s.rotor_speeds),
        "tilt": _tilt(s),
    }


def _tilt(state) -> float:
    """Angle [rad] of the body's +z from the world's."""
    x, y, _, _ = state.drone_quat
    return math.acos(min(1.0, 1.0 - 2.0 * (x * x + y * y)))


def test_the_scenario_starts_the_drone_landed_on_a_slack_tether():
    s = load_scenario("ground-start")
    assert s.autopilot.start_airborne is False  # the firmware boots disarmed
    w = _world()
    try:
        w.run(0.1)  # contacts exist once pybullet has stepped
        st = w.state()
        assert st.drone_contact_ground  # resting on its collision box
        assert st.drone_pos[2] == pytest.approx(0.03, abs=1e-3)  # no drop, no sinking
        span = float(np.linalg.norm(np.subtract(st.tether_points[-1], st.tether_points[0])))
        assert 1.0 < span < 0.5 * s.world.tether.length  # folded: the tether is slack
        assert np.allclose(st.rotor_speeds, 0.0)
    finally:
        w.close()


def test_the_landed_drone_stays_put_for_30_s_with_its_rotors_stopped():
    w = _world()
    try:
        r = _rest(w, REST_S)
    finally:
        w.close()
    assert r["finite"]
    assert r["contact"]  # on the ground all the time (no bounce, no hop)
    assert np.allclose(r["rotors"], 0.0)
    assert r["drift"] < DRIFT_MAX, r  # measured 0.0 mm (friction anchor), 2.4 mm without
    assert r["speed_max"] < 1e-3, r  # no jitter once the tether has settled on the ground
    assert r["tilt"] < math.radians(0.5)
    assert r["reading_max"] < SLACK_READING_MAX, r  # measured 0.017 N: the chain's weight


def test_positive_control_a_push_moves_the_landed_drone_past_the_drift_limit():
    """The drift measure can fail: 10 N sideways for 0.5 s (friction holds ~4.9 N) slides it."""
    w = _world()
    try:
        r = _rest(w, 3.0, push=(0.0, 10.0, 0.0))
    finally:
        w.close()
    assert r["finite"]
    assert r["drift"] > DRIFT_MAX, r


def _climb(w: World, target: float, seconds: float) -> dict:
    """Scripted thrust, equal on the four rotors (the tether pulls at the centre of mass, so no
    moment needs trimming): a vertical PD on a height ramp of 0.5 m/s from t = 1 s. Records
    the pin constraint's force (pybullet's getConstraintState), the links' lengths, the gap
    between the chain's end and the drone's attachment, the tension and the load cell."""
    m, g, k_f = w.drone_mass, w.params.gravity, w.k_f
    seg = w.tether.seg
    out = {"pin_force_max": 0.0, "link_error_max": 0.0, "pin_gap_max": 0.0, "finite": True}
    out["airborne"], out["tilt_max"], readings = False, 0.0, []
    s = w.state()
    for _ in range(round(seconds / w.dt)):
        ref = min(target, 0.03 + 0.5 * max(0.0, s.t - 1.0))
        vref = 0.5 if ref < target else 0.0
        thrust = m * g + m * (4.0 * (ref - s.drone_pos[2]) + 3.0 * (vref - s.drone_vel[2]))
        w.set_rotor_speeds([math.sqrt(max(thrust, 0.0) / (4.0 * k_f))] * 4)
        w.step()
        s = w.state()
        if not _finite(s):
            out["finite"] = False
            break
        force = p.getConstraintState(w.tether.pin, physicsClientId=w.cid)
        out["pin_force_max"] = max(out["pin_force_max"], float(np.linalg.norm(force)))
        links = np.linalg.norm(np.diff(s.tether_points[1:], axis=0), axis=1)  # rigid links
        out["link_error_max"] = max(out["link_error_max"], float(np.abs(links - seg).max()))
        gap = np.linalg.norm(s.tether_points[-1] - (s.drone_pos + w.drone_attach_local))
        out["pin_gap_max"] = max(out["pin_gap_max"], float(gap))
        out["airborne"] |= not s.drone_contact_ground
        out["tilt_max"] = max(out["tilt_max"], _tilt(s))
        if s.loadcell is not None:
            readings.append(float(np.linalg.norm(s.loadcell.force)))
    out["z"] = float(s.drone_pos[2])
    out["tension"] = float(np.linalg.norm(s.tension_drone))
    out["reading"] = readings[-1]
    out["contact_at_end"] = s.drone_contact_ground
    return out


def test_a_scripted_climb_to_2_5_m_pays_the_slack_tether_out():
    w = _world()
    try:
        w.run(2.0)  # rest first, as after boot
        r = _climb(w, TAKEOFF_ALT, 12.0)
    finally:
        w.close()
    assert r["finite"], r
    assert r["airborne"] and not r["contact_at_end"]
    assert r["z"] == pytest.approx(TAKEOFF_ALT, abs=0.05)
    assert r["tilt_max"] < math.radians(1.0)
    # slack all the way (2.9 m from the anchor at 2.5 m): the pin carries the links' weight only
    assert r["pin_force_max"] < 0.5, r  # measured 0.028 N
    assert r["tension"] < SLACK_READING_MAX and r["reading"] < SLACK_READING_MAX, r
    assert r["link_error_max"] < 1e-4, r  # measured 4e-7 m: the multibody's links are rigid
    assert r["pin_gap_max"] < 5e-3, r  # measured 0.7 mm


def test_positive_control_climbing_past_the_tether_length_loads_it():
    """The same rig above the tether's reach: the pin's force and the load cell rise to the
    tension (the measures above can see a taut tether), still finite, the links still rigid."""
    w = _world()
    try:
        r = _climb(w, 6.0, 16.0)
    finally:
        w.close()
    assert r["finite"], r
    assert r["tension"] > 1.0 and r["reading"] > 1.0, r  # measured ~3 N, held at ~5.2 m
    assert r["pin_force_max"] < 20.0, r  # measured 4.1 N
    assert r["link_error_max"] < 1e-4, r
