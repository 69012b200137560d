"""The rover's winch: a torque-limited drum that pays out and reels in the tether, and the
tether's rated load (past the paper, whose §6.1 tether has a fixed length l = 5 m: "we do not
use a winch system").

Length and elasticity. l is the unstretched length out [m]. A rope's stiffness is EA / l, so the
paper's Kelvin-Voigt element (§6.1: K = 20 N/m, C = 1 N s/m at l = 5 m) becomes

    K(l) = K_ref l_ref / l,    C(l) = C_ref l_ref / l

(C = eta A / l for the viscous part), with K_ref, C_ref = ``tether.stiffness``, ``tether.damping``
at l_ref = ``tether.length`` (``TetherParams.stiffness_at``). Without a winch l = l_ref: the
paper's element exactly.

The segments follow the length: a segment taken in and paid out at the drum. The chain (one
PyBullet multibody, ``tetherkite.sim.tether``: rigid links whose lengths cannot change after
creation) is built ``min_length`` long, and the element between the rover's anchor A and the
chain's first end P_0 gets the rest length r = l - min_length, the part of the line that has
left the drum but is not in the chain:

    T = max(0, K(l) (|P_0 - A| - r) + C(l) (d/dt |D - A| - l_dot)),

the damping term on while |D - A| > l (D the drone's attachment). Why this and not links that
shorten: rebuilding a multibody mid-run resets its joint state and costs O(N) pybullet calls per
change (a reel-in changes l every step); maximal-coordinate links whose p2p pivots
``changeConstraint`` moves bring back the solver compliance the multibody removed (K 12 % low at
N = 10, divergence beyond: the module docstring of ``tetherkite.sim.tether``). The element's
rest length costs nothing per step, keeps the cost linear in N, and the chain keeps its exactly
rigid links at every length. What it gives up: the paid-out part beyond ``min_length`` is
straight and mass-less (the paper's tether is mass-less), and while the line is slack the
chain's first end is free (the slack part has no shape).

The drum (``advance``, once per physics step before the element's force): the motor's line speed
v_m follows the commanded rate, clipped to +-``max_speed``, changing by at most
``max_acceleration`` a per step and braking ahead of ``min_length`` / ``max_length`` so that it
stops at them at a (the largest v with v^2 / (2 a) + v dt / 2 <= distance left, which a
deceleration of a per step meets exactly). Torque limit: the drum is mass-less and the motor
holds at most ``torque_limit`` tau, so the line cannot pull harder than T_hold = tau / R
(R = ``drum_radius``): when the length the motor would give leaves the elastic tension above
T_hold, the drum is back-driven and pays out to the length where the tension is T_hold,

    l = (|P_0 - A| + l_min) / (1 + T_hold / EA),    EA = K_ref l_ref,

(a slipping, quasi-static drum: the tension that reaches the rover is capped at T_hold); the
motor's own speed v_m is not changed by the slip, so once the pull drops below T_hold the drum
follows the motor again. ``relaxed`` (free spool, MAV_CMD_DO_WINCH action 0): no motor torque,
T_hold = 0: the line runs off the drum whenever it is pulled and the tension is zero; the motor's
speed is zero while relaxed. At ``max_length`` the line's end is tied to the drum's core: no
slip, the full tension holds (and may break the tether).

Rated load: when the element's tension of a step exceeds ``tether.breaking_load`` the tether
parts at the rover end (``WinchState``'s docstring says why): the element is no longer applied
from that step on (the step's force is zero), the chain stays pinned to the drone and falls to
hang from it, the load cell's input is zero (its bias and noise stay, as a real cell's would).
"""

from __future__ import annotations

import math

from tetherkite.sim.params import TetherParams, WinchParams
from tetherkite.sim.state import BREAK_NONE, BREAK_ROVER_END, WinchState


class Winch:
    """The drum's state and the tether's integrity; ``advance`` writes the element's K, C, rest
    length, slack length, line speed and holding tension into the ``Tether`` for the coming
    step. With ``params`` None (a tether with only a ``breaking_load``) the length is fixed at
    ``tether.length`` and the drum holds any tension."""

    def __init__(self, params: WinchParams | None, tether: TetherParams, dt: float):
        self.wp = params
        self.dt = dt
        self.ea = tether.stiffness * tether.length  # EA [N] = K_ref l_ref
        self.eta = tether.damping * tether.length  # eta A [N s] = C_ref l_ref
        self.tp = tether
        if params is None:
            self.length = self.l_min = self.l_max = tether.length
            self.v_max = self.a_max = 0.0
            self.t_hold = math.inf
        else:
            self.length = params.initial_length
            self.l_min, self.l_max = params.min_length, params.max_length
            self.v_max, self.a_max = params.max_speed, params.max_acceleration
            self.t_hold = params.holding_tension
        #: m, the chain's length (``min_length``): the rest of l is the element's rest length
        self.chain_length = self.l_min
        self.speed = 0.0  # m/s, the line's (+ out)
        self.v_motor = 0.0  # m/s, the motor's own speed profile
        self.cmd = 0.0  # m/s, the commanded rate
        self.relaxed = False
        self.slipping = False  # back-driven (or running off a relaxed drum) in the last step
        self.broken = False
        self.break_t = math.nan
        self.break_end = BREAK_NONE

    # -- commands -------------------------------------------------------------------------
    def set_rate(self, rate: float) -> None:
        """Line speed command [m/s], + pays out; clipped to +-max_speed."""
        rate = float(rate)
        if not math.isfinite(rate):
            raise ValueError(f"winch rate: expected a finite number [m/s], got {rate!r}")
        self.cmd = min(max(rate, -self.v_max), self.v_max)

    def set_relaxed(self, on: bool) -> None:
        """Free spool (no motor torque) on or off."""
        if isinstance(on, float) or on not in (True, False):
            raise ValueError(f"winch relaxed: expected a bool, got {on!r}")
        self.relaxed = bool(on)

    # -- physics --------------------------------------------------------------------------
    def _stop_speed(self, distance: float) -> float:
        """The largest speed [m/s] from which braking at a per step stops within distance."""
        if distance <= 0.0:
            return 0.0
        a, dt = self.a_max, self.dt
        return a * (math.sqrt(0.25 * dt * dt + 2.0 * distance / a) - 0.5 * dt)

    def advance(self, tether, anchor) -> None:
        """The drum's length for the coming step, from the chain's first end P_0 after the last
        step; then the element's parameters into ``tether``."""
        if self.wp is not None:
            dt, l0 = self.dt, self.length
            if self.relaxed:
                self.v_motor = 0.0
            else:
                target = self.cmd
                up, down = self._stop_speed(self.l_max - l0), self._stop_speed(l0 - self.l_min)
                target = min(max(target, -down), up)
                dv = self.a_max * dt
                v = self.v_motor
                v = min(max(target, v - dv), v + dv)
                self.v_motor = v
            length = l0 + self.v_motor * dt
            if length >= self.l_max:
                length, self.v_motor = self.l_max, 0.0
            elif length <= self.l_min:
                length, self.v_motor = self.l_min, 0.0
            hold = 0.0 if self.relaxed else self.t_hold
            self.slipping = False
            if length < self.l_max and not self.broken:
                p0 = tether.joints[0]
                d = math.dist(p0, anchor)
                reach = d + self.chain_length  # the element's length plus the chain's
                if self.ea * (reach - length) > hold * length:  # elastic tension > T_hold
                    length = min(reach / (1.0 + hold / self.ea), self.l_max)
                    self.slipping = True
            self.speed = (length - l0) / dt
            self.length = length
            tether.hold = hold if length < self.l_max else math.inf
        tether.set_length(self.length, self.chain_length, self.speed)

    def mark_broken(self, t: float) -> None:
        """The tether parted at the rover end at sim time t [s]."""
        self.broken = True
        self.break_t = t
        self.break_end = BREAK_ROVER_END

    def state(self) -> WinchState:
        return WinchState(
            length=self.length,
            speed=self.speed,
            relaxed=self.relaxed,
            broken=self.broken,
            break_t=self.break_t,
            break_end=self.break_end,
        )
