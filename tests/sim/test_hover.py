"""The paper's hover equilibrium (Eq. 4-8) and the sign conventions of docs/interfaces.md
("Frames") and README.md ("The control laws, frames and signs")."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from tests.helpers.sim import ALPHA_EQ, T_EQ, G, hold_attitude, tether_span
from tetherkite.sim.world import World

K_F = 2.2e-4


def test_equations_6_to_8_give_the_papers_numbers():
    theta_eq = math.atan(T_EQ * math.cos(ALPHA_EQ) / (T_EQ * math.sin(ALPHA_EQ) + 1.0 * G))
    f_eq = math.hypot(T_EQ * math.cos(ALPHA_EQ), T_EQ * math.sin(ALPHA_EQ) + 1.0 * G)
    assert theta_eq == pytest.approx(0.1005, abs=5e-5)
    assert f_eq == pytest.approx(13.64, abs=0.01)
    assert math.sqrt(f_eq / (4 * K_F)) == pytest.approx(124.5, abs=0.05)


def test_hover_equilibrium_settles_at_4N_and_70_degrees():
    """Drone held at theta_eq and omega_h, rover braked: T = 4 N +- 5 %, alpha = 70 +- 2 deg."""
    theta_eq = math.atan(T_EQ * math.cos(ALPHA_EQ) / (T_EQ * math.sin(ALPHA_EQ) + G))
    f_eq = math.hypot(T_EQ * math.cos(ALPHA_EQ), T_EQ * math.sin(ALPHA_EQ) + G)
    w = World()  # drone starts at the equilibrium geometry, rover at the origin
    w.set_rover_brake(True)
    w.set_rotor_speeds([math.sqrt(f_eq / (4 * w.k_f))] * 4)
    quat = p.getQuaternionFromEuler([0.0, theta_eq, 0.0])
    t_drone, t_rover, angle = [], [], []
    for k in range(240 * 20):
        hold_attitude(w, quat)
        w.step()
        if k >= 240 * 10:
            s = w.state()
            span = tether_span(s, 0.0)
            t_drone.append(np.linalg.norm(s.tension_drone))
            t_rover.append(np.linalg.norm(s.tension_rover))
            angle.append(math.degrees(math.atan2(span[2], math.hypot(span[0], span[1]))))
    w.close()
    assert np.mean(t_drone) == pytest.approx(4.0, rel=0.05)
    assert np.mean(t_rover) == pytest.approx(4.0, rel=0.05)
    assert np.mean(angle) == pytest.approx(70.0, abs=2.0)
    assert np.ptp(angle) < 4.0  # no drift: the swing stays small


def test_positive_paper_pitch_tilts_thrust_towards_plus_x_body():
    """Eq. 3 with phi = psi = 0: third column [sin theta, 0, cos theta]."""
    w = World({"drone_start": [0.0, 0.0, 3.0]})
    theta = 0.2
    quat = p.getQuaternionFromEuler([0.0, theta, 0.0])
    rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    assert rot[:, 2] == pytest.approx([math.sin(theta), 0.0, math.cos(theta)])
    w.set_rotor_speeds([w.hover_speed() * 1.2] * 4)
    for _ in range(48):
        hold_attitude(w, quat)
        w.step()
    s = w.state()
    w.close()
    assert s.drone_vel[0] > 0.05 and abs(s.drone_vel[1]) < 1e-6


def test_rotor_moments_follow_equation_10():
    """Pitch L (f3 - f1) > 0 rotates about +Y_B, roll L (f2 - f4) about +X_B, and the yaw
    moment M1 - M2 + M3 - M4 (paper numbering) about +Z_B: rotors 1 and 3 drag +z."""
    cases = [  # rotor scales, expected sign of (omega_x, omega_y, omega_z); 0 = none
        ([1.0, 1.0, 1.1, 1.0], (0, 1, 1)),  # paper rotor 3 (back) faster: +pitch, +yaw
        ([1.0, 1.1, 1.0, 1.0], (1, 0, -1)),  # paper rotor 2 (left) faster: +roll, -yaw
        ([1.1, 1.0, 1.1, 1.0], (0, 0, 1)),  # rotors 1 and 3 faster: +yaw only
    ]
    for scale, signs in cases:
        w = World({"drone_start": [0.0, 0.0, 3.0]})
        w.set_rotor_speeds(np.array(scale) * w.hover_speed())
        for _ in range(6):
            w.step()
        omega = w.state().drone_omega
        w.close()
        big = np.max(np.abs(omega))
        for axis, sign in enumerate(signs):
            if sign == 0:
                assert abs(omega[axis]) < 1e-3 * big, (scale, omega)
            else:
                assert np.sign(omega[axis]) == sign and abs(omega[axis]) > 1e-2 * big
