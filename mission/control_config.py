"""Typed configuration of the ground-side control laws (the scenario's `[controller]` table).

Pydantic models with ``extra="forbid"`` so that a misspelt key in a scenario is an error naming
the field. Defaults are the paper's numbers where it gives them (§6.1) and documented choices
where it does not (the fuzzy universes and widths: the paper prints no numbers).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

TERMS: tuple[str, ...] = ("NL", "NM", "Z", "PM", "PL")
"""The five linguistic terms of §5.1, in order along each universe."""

# A Gaussian's sigma at which two neighbours cross at membership 0.5: spacing / (2 sqrt(2 ln 2)).
_HALF_CROSSING_RATIO = 1.0 / (2.0 * math.sqrt(2.0 * math.log(2.0)))


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FuzzyVariableConfig(_Strict):
    """One fuzzy variable: universe [-limit, limit], five Gaussian MFs NL..PL evenly spread.

    The MF centres are -limit, -limit/2, 0, limit/2, limit. ``sigma`` is each Gaussian's width in
    the variable's unit; ``None`` picks the width at which neighbours cross at 0.5.
    """

    limit: float = Field(
        gt=0.0,
        description=(
            "Half-width of the universe, from -limit to limit, in the variable's unit [N, N/s, "
            "rad or rad/s]"
        ),
    )
    sigma: float | None = Field(
        default=None,
        gt=0.0,
        description=(
            "Width of each Gaussian membership function, in the variable's unit [N, N/s, rad "
            "or rad/s]; unset: neighbours cross at 0.5"
        ),
    )
    points: int = Field(
        default=201, ge=11, le=20001, description="Samples of the universe for the centroid [-]"
    )

    def centres(self) -> list[float]:
        step = self.limit / 2.0
        return [k * step for k in (-2, -1, 0, 1, 2)]

    def width(self) -> float:
        return self.sigma if self.sigma is not None else _HALF_CROSSING_RATIO * self.limit / 2.0


class FuzzyAxisConfig(_Strict):
    """The rule base of one axis (Table 1): two inputs and one output."""

    input1: FuzzyVariableConfig
    input2: FuzzyVariableConfig
    output: FuzzyVariableConfig


def _pitch_default() -> FuzzyAxisConfig:
    # input1 = F_x^m - T_x^eq [N], input2 = dF_x^m/dt [N/s], output theta^f [rad]
    return FuzzyAxisConfig(
        input1=FuzzyVariableConfig(limit=4.0),
        # Tuned in closed loop (paper-fuzzy, lockstep): with +-10 N/s the rate input hardly
        # fires (the pendulum swing of the drone on its tether changes F_x by ~0.5 N/s) and the
        # swing stays undamped at 57-76 deg; +-1 N/s damps it within one period.
        input2=FuzzyVariableConfig(limit=1.0),
        output=FuzzyVariableConfig(limit=0.15),
    )


def _yaw_default() -> FuzzyAxisConfig:
    # input1 = -F_y^m [N], input2 = -dF_y^m/dt [N/s], output psi^f [rad/s in "rate" mode]
    return FuzzyAxisConfig(
        input1=FuzzyVariableConfig(limit=4.0),
        input2=FuzzyVariableConfig(limit=10.0),
        output=FuzzyVariableConfig(limit=0.5),
    )


class ForceEstimatorConfig(_Strict):
    """Kalman filter of the load-cell force, one constant-velocity model per axis.

    ``process_noise``: spectral density q of the white force-acceleration, (N/s^2)^2 s.
    ``measurement_noise``: load-cell noise standard deviation r, N.
    """

    process_noise: float = Field(
        default=50.0,
        gt=0.0,
        description="Spectral density q of the white force acceleration [(N/s^2)^2 s]",
    )
    measurement_noise: float = Field(
        default=0.3, gt=0.0, description="Standard deviation r of the load cell's noise [N]"
    )
    initial_rate_std: float = Field(
        default=5.0,
        gt=0.0,
        description="Initial standard deviation of the force rate estimate [N/s]",
    )


class AdaptiveConfig(_Strict):
    """§3.2, §4, §5.2: the proportional controller with the adaptive wind-force estimate.

    Paper values (§6.1): k_t_theta = k_t_psi = 0.01, K_o = diag(0.01, 0.01, 0),
    Gamma = diag(0.22, 1, 0). ``k_o`` (Eq. 21) is not given by the paper; 1 by default.
    ``k_t_phi`` (past the paper) rolls the lateral share of Eq. 17's damping in, phi^f =
    k_t_phi (K_o s_o)_y; 0 (the paper: no roll command) by default. With k_t_theta = k_t_phi =
    1 / F^eq (0.0733 rad/N for the paper's drone) u_o is a force in newtons and K_o a damping in
    N s/m.
    ``leakage`` (sigma-modification, past the paper) pulls the estimate back towards zero at that
    rate [1/s] so that it can follow a time-varying wind; 0 is the paper's law (Eq. 22).
    ``observer`` "paper" integrates Eq. 22; "momentum" (past the paper) estimates the wind from the
    drone's momentum balance m dv/dt = thrust + F^m + F_w with bandwidth ``observer_bandwidth``.
    Unset, it is "paper" for kind "adaptive" and "momentum" for kind "fuzzy-adaptive". Eq. 22
    integrates the velocity error, so its estimate is Gamma times the drone's displacement
    relative to the rover's reference: it settles where the motion stops, not at the wind force.
    """

    k_t_theta: float = Field(
        0.01, description="Gain k_t_theta from u_o to pitch, Eq. 28 [rad/N]; the paper's 0.01"
    )
    k_t_psi: float = Field(
        0.01, description="Gain k_t_psi from u_o to yaw, Eq. 29 [rad/N]; the paper's 0.01"
    )
    k_t_phi: float = Field(
        default=0.0,
        ge=0.0,
        description=(
            "Gain from the lateral share of Eq. 17's damping to roll [rad/N] (past the paper); "
            "0: no roll"
        ),
    )
    K_o: tuple[float, float, float] = Field(
        (0.01, 0.01, 0.0),
        description="Diagonal of K_o, the damping of Eq. 17 [N s/m]; the paper's (0.01, 0.01, 0)",
    )
    Gamma: tuple[float, float, float] = Field(
        (0.22, 1.0, 0.0),
        description=(
            "Diagonal of Gamma, the adaptation gains of Eq. 22 [N s/m]; the paper's (0.22, 1, 0)"
        ),
    )
    k_o: float = Field(
        default=1.0,
        ge=0.0,
        description="Gain k_o of the filtered error of Eq. 21 [1/s]; not given by the paper",
    )
    leakage: float = Field(
        default=0.0,
        ge=0.0,
        description=(
            "Sigma-modification rate pulling the estimate back to zero [1/s] (past the paper); "
            "0: the paper's Eq. 22"
        ),
    )
    observer: Literal["paper", "momentum"] | None = Field(
        None,
        description=(
            "paper: integrate Eq. 22; momentum: estimate the wind from m dv/dt = thrust + F^m "
            "+ F_w (past the paper); unset: paper for adaptive, momentum for fuzzy-adaptive"
        ),
    )
    observer_bandwidth: float = Field(
        default=2.0, gt=0.0, description="Bandwidth of the momentum observer [rad/s]"
    )
    estimate_limit: float = Field(
        default=20.0, gt=0.0, description="Clamp of the wind-force estimate per axis [N]"
    )
    accel_filter_tau: float = Field(
        default=0.1,
        gt=0.0,
        description=(
            "Time constant of the low-pass on the differentiated drone velocity (Eq. 21) [s]"
        ),
    )

    @field_validator("K_o", "Gamma")
    @classmethod
    def _non_negative(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if any(x < 0.0 for x in v):
            raise ValueError(f"expected three non-negative gains, got {list(v)}")
        return v


class ControllerConfig(_Strict):
    """The scenario's `[controller]` table.

    kind: "fuzzy" (§5.1, Eq. 11-14), "adaptive" (§5.2, Eq. 17-22, 28-29) or "fuzzy-adaptive"
    (past the paper: the fuzzy controller with the adaptive wind estimate correcting its inputs).
    yaw_mode: "rate" commands psi^f as a yaw rate (the paper's experiment); "angle" commands
    psi^d = psi + psi^f (Eq. 12 read in the drone's heading frame).
    """

    kind: Literal["fuzzy", "adaptive", "fuzzy-adaptive"] = Field(
        "fuzzy",
        description=(
            "Controller: fuzzy (§5.1, Eq. 11-14), adaptive (§5.2, Eq. 17-22, 28-29) or "
            "fuzzy-adaptive (the fuzzy controller with the adaptive wind estimate, past the "
            "paper)"
        ),
    )
    T_eq: float = Field(default=4.0, gt=0.0, description="Equilibrium tether tension T_eq [N]")
    alpha_eq: float = Field(
        default=1.22, description="Equilibrium tether angle with the ground alpha_eq [rad]"
    )
    theta_eq: float | None = Field(
        default=None,
        description=(
            "Equilibrium pitch, overriding Eq. 6 [rad] (the experiment used 0.07); unset: Eq. 6"
        ),
    )
    yaw_mode: Literal["rate", "angle"] = Field(
        "rate",
        description=(
            "rate: psi^f is a yaw rate (the paper's experiment); angle: psi^d = psi + psi^f "
            "(Eq. 12)"
        ),
    )
    max_tilt: float = Field(
        default=0.5, gt=0.0, lt=1.5, description="Clamp of the pitch command |theta^d| [rad]"
    )
    max_yaw_rate: float = Field(
        default=1.0, gt=0.0, description="Clamp of the yaw-rate command [rad/s]"
    )
    pitch: FuzzyAxisConfig = Field(default_factory=_pitch_default)
    yaw: FuzzyAxisConfig = Field(default_factory=_yaw_default)
    adaptive: AdaptiveConfig = Field(default_factory=AdaptiveConfig)
    estimator: ForceEstimatorConfig = Field(default_factory=ForceEstimatorConfig)
    explain: bool = Field(
        default=True,
        description="true: build the fuzzy controller's explanation at each tick (explain.jsonl)",
    )

    @model_validator(mode="after")
    def _check_angles(self) -> ControllerConfig:
        if not 0.0 < self.alpha_eq < math.pi / 2:
            raise ValueError(f"alpha_eq: expected 0 < alpha_eq < pi/2 rad, got {self.alpha_eq}")
        if self.theta_eq is not None and abs(self.theta_eq) >= self.max_tilt:
            raise ValueError(
                f"theta_eq: expected |theta_eq| < max_tilt = {self.max_tilt}, got {self.theta_eq}"
            )
        return self
