"""The controllers alone (no sockets, no simulator): the sign convention, proved step by step.

The last tests close the loop around a point-mass drone on a spring-damper tether to a fixed
rover (Eq. 9 with the attitude tracked exactly): with Table 1 as printed and the heading-frame
inputs of `tetherkite.mission.controllers`, the tension returns to T^eq and the nose turns away
from the rover. That is the negative feedback docs/control-laws.md promises; the full-physics
proof over MAVLink is tests/integration/test_closed_loop_fuzzy.py.
"""

import math

import numpy as np
import pytest

from tetherkite.common.frames import from_heading, paper_rotation
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.controllers import (
    AdaptiveController,
    ControlInputs,
    FuzzyController,
    equilibrium_pitch,
    equilibrium_thrust,
    make_controller,
)

T_EQ, ALPHA, M, G = 4.0, 1.22, 1.0, 9.81


def inputs(force_h=(0, 0, 0), rate_h=(0, 0, 0), psi=0.0, drone_vel=(0, 0, 0), ref_vel=(0, 0, 0)):
    """Inputs with the force given in the heading frame of yaw psi."""
    z = np.zeros(3)
    return ControlInputs(
        t=0.0,
        force=from_heading(np.asarray(force_h, float), psi),
        force_rate=from_heading(np.asarray(rate_h, float), psi),
        drone_pos=z,
        drone_vel=np.asarray(drone_vel, float),
        drone_yaw=psi,
        rover_pos=z,
        rover_vel=z,
        rover_ref_vel=np.asarray(ref_vel, float),
        rover_ref_acc=z,
    )


T_EQ_H = np.array([-T_EQ * math.cos(ALPHA), 0.0, -T_EQ * math.sin(ALPHA)])


def test_paper_equilibrium_numbers():
    assert equilibrium_pitch(T_EQ, ALPHA, M, G) == pytest.approx(0.1005, abs=5e-4)
    assert equilibrium_thrust(T_EQ, ALPHA, M, G) == pytest.approx(13.64, abs=0.01)
    c = FuzzyController(ControllerConfig(), M, G)
    cmd = c.step(inputs(T_EQ_H), 0.02)
    assert cmd.thrust_force == pytest.approx(13.64, abs=0.01)
    assert cmd.pitch == pytest.approx(0.1005, abs=1e-3) and abs(cmd.theta_f) < 1e-9
    assert cmd.roll == 0.0 and cmd.yaw is None and abs(cmd.yaw_rate) < 1e-9
    # at equilibrium the horizontal thrust balances the tether exactly (Eq. 4, 6, 7)
    assert cmd.thrust_force * math.sin(cmd.pitch) == pytest.approx(T_EQ * math.cos(ALPHA), abs=1e-3)


@pytest.mark.parametrize("psi", [0.0, 1.0, -2.5])
def test_pitch_signs(psi):
    c = FuzzyController(ControllerConfig(), M, G)
    harder = c.step(inputs(T_EQ_H + [-1.5, 0, 0], psi=psi), 0.02)
    assert harder.in1_pitch == pytest.approx(-1.5) and harder.theta_f < -0.02
    softer = c.step(inputs(T_EQ_H + [1.5, 0, 0], psi=psi), 0.02)
    assert softer.theta_f > 0.02
    # a fast-growing pull (NL) with input 1 Z gives NM: leaning back before the error builds;
    # Table 1's row NM gives Z there, so a moderate growth alone does not move the drone
    nl = -ControllerConfig().pitch.input2.limit  # centre of NL; NM sits at half of it
    growing = c.step(inputs(T_EQ_H, rate_h=[nl, 0, 0], psi=psi), 0.02)
    assert growing.in2_pitch == pytest.approx(nl) and growing.theta_f < -0.02
    moderate = c.step(inputs(T_EQ_H, rate_h=[nl / 2, 0, 0], psi=psi), 0.02)
    assert abs(moderate.theta_f) < 1e-9
    # negative feedback in the force balance: too far -> net pull towards the rover, and back
    for cmd, df, sign in ((harder, -1.5, -1), (softer, 1.5, 1)):
        net = cmd.thrust_force * math.sin(cmd.pitch) + T_EQ_H[0] + df
        assert sign * net > 0.0


@pytest.mark.parametrize("psi", [0.0, 2.0])
def test_yaw_signs(psi):
    c = FuzzyController(ControllerConfig(), M, G)
    left = c.step(inputs(T_EQ_H + [0, 1.0, 0], psi=psi), 0.02)  # pull to the left
    assert left.in1_yaw == pytest.approx(-1.0) and left.yaw_rate < -0.05  # turn right
    right = c.step(inputs(T_EQ_H + [0, -1.0, 0], psi=psi), 0.02)
    assert right.yaw_rate > 0.05
    cfg = ControllerConfig(yaw_mode="angle")
    a = FuzzyController(cfg, M, G).step(inputs(T_EQ_H + [0, 1.0, 0], psi=psi), 0.02)
    assert a.yaw_rate is None and a.yaw == pytest.approx(psi + a.psi_f) and a.psi_f < 0


def test_heading_frame_invariance():
    c = FuzzyController(ControllerConfig(), M, G)
    f, r = T_EQ_H + [-0.7, 0.4, 0.2], np.array([1.0, -2.0, 0.0])
    outs = [c.step(inputs(f, r, psi=p), 0.02) for p in (0.0, 0.9, -3.0)]
    for o in outs[1:]:
        assert o.theta_f == pytest.approx(outs[0].theta_f, abs=1e-12)
        assert o.psi_f == pytest.approx(outs[0].psi_f, abs=1e-12)


def test_explanations_per_tick():
    c = make_controller(ControllerConfig(), M, G)
    cmd = c.step(inputs(T_EQ_H + [-4.0, 0, 0]), 0.02)
    assert set(cmd.explanation) == {"pitch", "yaw"}
    assert cmd.explanation["pitch"]["output"] == pytest.approx(cmd.theta_f)
    assert "much harder" in cmd.explanation["pitch"]["sentence"]
    quiet = make_controller(ControllerConfig(explain=False), M, G)
    assert quiet.step(inputs(T_EQ_H + [-4.0, 0, 0]), 0.02).theta_f == pytest.approx(cmd.theta_f)
    assert (
        make_controller(ControllerConfig(kind="adaptive"), M, G)
        .step(inputs(T_EQ_H), 0.02)
        .explanation
        is None
    )


def test_adaptive_controller_signs():
    c = AdaptiveController(ControllerConfig(kind="adaptive"), M, G)
    rest = c.step(inputs(T_EQ_H), 0.02)
    assert abs(rest.theta_f) < 1e-12 and abs(rest.psi_f) < 1e-12
    assert np.allclose(rest.wind_estimate, 0.0)
    c = AdaptiveController(ControllerConfig(kind="adaptive"), M, G)
    # the drone drifts away from the rover faster than the reference: estimate grows, lean back
    for _ in range(50):
        cmd = c.step(inputs(T_EQ_H, drone_vel=[0.5, 0, 0]), 0.02)
    assert cmd.wind_estimate[0] == pytest.approx(0.22 * 0.5 * 1.0, rel=1e-9)
    assert cmd.theta_f < 0
    cmd = AdaptiveController(ControllerConfig(kind="adaptive"), M, G).step(
        inputs(T_EQ_H + [0, 1.0, 0]), 0.02
    )
    assert cmd.psi_f == pytest.approx(-0.01)  # Eq. 29, load-cell sense: pulled left, turn right


def test_fuzzy_adaptive_corrects_with_the_wind():
    from tetherkite.mission.adaptive import AdaptiveWindEstimator, MomentumWindObserver

    assert isinstance(
        make_controller(ControllerConfig(kind="fuzzy-adaptive"), M, G).wind, MomentumWindObserver
    )
    assert isinstance(
        make_controller(ControllerConfig(kind="adaptive"), M, G).wind, AdaptiveWindEstimator
    )
    # Eq. 22 with Gamma = 0 holds the estimate set below for this check
    cfg = ControllerConfig(
        kind="fuzzy-adaptive", adaptive={"observer": "paper", "Gamma": (0, 0, 0)}
    )
    c = make_controller(cfg, M, G)
    c.wind.F_w_hat = np.array([3.0, 0.0, 0.0])  # a wind pushing the drone away from the rover
    cmd = c.step(inputs(T_EQ_H), 0.02)
    a_x, a_z = T_EQ * math.cos(ALPHA) - 3.0, T_EQ * math.sin(ALPHA) + M * G
    assert cmd.theta_eq == pytest.approx(math.atan2(a_x, a_z))
    assert cmd.thrust_force == pytest.approx(math.hypot(a_x, a_z))
    assert cmd.roll == 0.0 and abs(cmd.yaw_rate) < 1e-9
    # thrust + tether at T^eq + wind balance exactly (Eq. 4-5 with the wind)
    thrust = cmd.thrust_force * paper_rotation(cmd.roll, cmd.theta_eq, 0.0)[:, 2]
    assert np.allclose(thrust + T_EQ_H + [3.0, 0, 0] - [0, 0, M * G], 0.0, atol=1e-9)
    # pushed to the left: roll so the thrust leans right, against the wind; heading unchanged
    c.wind.F_w_hat = np.array([0.0, 2.0, 0.0])
    cmd = c.step(inputs(T_EQ_H), 0.02)
    assert cmd.roll > 0 and abs(cmd.yaw_rate) < 1e-9
    thrust = cmd.thrust_force * paper_rotation(cmd.roll, cmd.theta_eq, 0.0)[:, 2]
    assert np.allclose(thrust + T_EQ_H + [0, 2.0, 0] - [0, 0, M * G], 0.0, atol=1e-9)


def test_bad_inputs_name_the_field():
    c = FuzzyController(ControllerConfig(), M, G)
    bad = inputs(T_EQ_H)
    with pytest.raises(ValueError, match="dt"):
        c.step(bad, 0.0)
    with pytest.raises(ValueError, match="force_rate"):
        c.step(ControlInputs(**{**bad.__dict__, "force_rate": np.array([np.nan, 0, 0])}), 0.02)
    with pytest.raises(ValueError, match="alpha_eq"):
        ControllerConfig(alpha_eq=2.0)
    with pytest.raises(ValueError, match="drone_mass"):
        make_controller(ControllerConfig(), 0.0)


def _fly(cfg, r0, psi0, seconds=30.0, dt=0.02, substeps=10, wind=(0.0, 0.0, 0.0), wind_on=4.0):
    """Point-mass drone, rover fixed at the origin, tether K = 20 N/m, C = 1 N s/m, l = 5 m."""
    K, C, l = 20.0, 1.0, 5.0
    ctl = make_controller(cfg, M, G) if isinstance(cfg, ControllerConfig) else cfg
    r, v, psi = np.array(r0, float), np.zeros(3), psi0
    prev_f = None
    log = []

    def tether(r, v):
        d = np.linalg.norm(r)
        u = r / d
        stretch = d - l
        t = max(0.0, K * stretch + C * float(v @ u)) if stretch > 0 else 0.0
        return -t * u, t

    for k in range(int(seconds / dt)):
        w = np.asarray(wind, float) if k * dt >= wind_on else np.zeros(3)
        f, tension = tether(r, v)
        rate = np.zeros(3) if prev_f is None else (f - prev_f) / dt
        prev_f = f
        cmd = ctl.step(
            ControlInputs(
                0.0, f, rate, r, v, psi, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
            ),
            dt,
        )
        for _ in range(substeps):
            f, _ = tether(r, v)
            thrust = cmd.thrust_force * paper_rotation(cmd.roll, cmd.pitch, psi)[:, 2]
            acc = (thrust + f + w - 0.05 * v) / M - [0.0, 0.0, G]  # a little air drag
            v = v + acc * dt / substeps
            r = r + v * dt / substeps
        psi += cmd.yaw_rate * dt
        away = math.atan2(r[1], r[0])
        est = cmd.wind_estimate if cmd.wind_estimate is not None else np.full(3, np.nan)
        log.append(
            (
                tension,
                math.atan2(r[2], math.hypot(r[0], r[1])),
                math.remainder(psi - away, 2 * math.pi),
                *est[:2],
                r[2],
            )
        )
    return np.array(log)


def test_closed_loop_tension_returns_to_equilibrium():
    d = 5.0 + T_EQ / 20.0 + 0.6  # 0.6 m too far: tension about 16 N
    log = _fly(
        ControllerConfig(explain=False), [d * math.cos(ALPHA), 0.0, d * math.sin(ALPHA)], 0.0
    )
    assert log[0, 0] > 10.0
    tail = log[-250:]  # the last 5 s
    assert np.all(np.abs(tail[:, 0] - T_EQ) < 0.5), (tail[:, 0].min(), tail[:, 0].max())
    assert np.all(np.abs(np.degrees(tail[:, 1]) - 70.0) < 5.0)


def test_closed_loop_nose_turns_away_from_the_rover():
    d = 5.0 + T_EQ / 20.0
    r0 = [d * math.cos(ALPHA), 0.0, d * math.sin(ALPHA)]
    # nose 35 deg off the tether line
    log = _fly(ControllerConfig(explain=False), r0, math.radians(35.0))
    assert abs(log[0, 2]) > math.radians(30)
    assert np.all(np.abs(log[-250:, 2]) < math.radians(5.0)), np.degrees(log[-250:, 2]).max()
    assert np.all(np.abs(log[-250:, 0] - T_EQ) < 0.5)


def test_closed_loop_fuzzy_adaptive_holds_the_paper_wind():
    """§6.1's wind, 6 N along X_W and 1 N along Y_W from t = 4 s, on the combined controller."""
    d = 5.0 + T_EQ / 20.0
    r0 = [d * math.cos(ALPHA), 0.0, d * math.sin(ALPHA)]
    cfg = ControllerConfig(kind="fuzzy-adaptive", explain=False)
    log = _fly(cfg, r0, 0.0, seconds=25.0, wind=(6.0, 1.0, 0.0))
    onset = int(4.0 / 0.02)
    within = onset + int(15.0 / 0.02)
    assert np.all(np.abs(log[within:, 3] - 6.0) < 0.6) and np.all(
        np.abs(log[within:, 4] - 1.0) < 0.3
    )
    tail = log[-250:]
    assert np.all(np.abs(tail[:, 0] - T_EQ) < 0.5)
    assert np.all(np.abs(np.degrees(tail[:, 1]) - 70.0) < 5.0)
    assert np.all(log[:, 5] > 2.0)  # never near the ground


def test_closed_loop_literal_yaw_sign_is_unstable():
    """The negative control: Table 1 fed +F_y^m (the force on the drone, read literally) makes
    the nose-away heading unstable: a 10 deg error grows into a widening swing (with the sign
    used, 35 deg dies out, above)."""
    d = 5.0 + T_EQ / 20.0
    r0 = [d * math.cos(ALPHA), 0.0, d * math.sin(ALPHA)]
    ctl = FuzzyController(ControllerConfig(explain=False), M, G)
    evaluate_full = ctl.yaw_fz.evaluate_full
    ctl.yaw_fz.evaluate_full = lambda x1, x2: evaluate_full(-x1, -x2)
    log = _fly(ctl, r0, math.radians(10.0), seconds=30.0)
    first, last = np.abs(log[:500, 2]).max(), np.abs(log[-500:, 2]).max()
    assert last > math.radians(15.0) and last > 1.5 * first
