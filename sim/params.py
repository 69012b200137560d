"""Validated parameters of the physics world (pydantic, unknown keys are errors).

No pybullet import here: the ground client loads scenario files through these models without
loading physics. Vehicle constants default to the values in the URDF ``<properties>``
(``tetherkite.sim.vehicles``); a field left ``None`` means "the vehicle model's value".

Errors name the field: ``validation_error_lines`` turns a pydantic ``ValidationError`` into
``"field.path: message, got value"`` lines (``ParamsError`` carries them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from tetherkite.common.config_errors import FieldError
from tetherkite.sim.vehicles import drone_properties, rover_properties

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]

_ROVER = rover_properties()
#: Height [m] of the tether anchor above flat ground with the rover resting on its wheels.
ROVER_ATTACH_HEIGHT: float = _ROVER["wheel_radius"] + _ROVER["anchor_z"]
#: Depth [m] of the paper drone's tether attachment below its centre of mass (base origin).
DRONE_ATTACH_DEPTH: float = -drone_properties("paper")["tether_attach_z"]

#: the largest number of links: pybullet 3.2.7 moves at most 128 degrees of freedom of one
#: multibody's state (43 links of 3 plus the base's 6 fit; 44 come back as NaN).
MAX_SEGMENTS = 40

#: MIL-F-8785C low-altitude turbulence: wind speed at 20 ft, W20 [m/s] (15, 30, 45 knots).
DRYDEN_W20 = {"light": 15 * 0.514444, "moderate": 30 * 0.514444, "severe": 45 * 0.514444}


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class RoverParams(_Model):
    """Differential-drive rover (``sim/assets/rover.urdf``)."""

    mass: PositiveFloat = Field(
        3.0,
        description=(
            "Rover mass [kg]; the paper's simulated rover 3 kg (§6.1), about 1 kg for a TurtleBot3"
        ),
    )
    max_wheel_torque: PositiveFloat = Field(
        1.5,
        description="Largest torque of each wheel's motor [N m] (a Dynamixel XL430's stall torque)",
    )
    brake_torque: PositiveFloat = Field(
        20.0, description="Torque holding each wheel while the rover is braked [N m]"
    )
    wheel_friction: PositiveFloat = Field(
        1.0, description="Lateral friction coefficient of the tyres [-]"
    )
    caster_friction: NonNegFloat = Field(0.01, description="Friction coefficient of the caster [-]")


class DroneParams(_Model):
    """Quadrotor: ``variant`` picks the URDF; ``None`` fields take its ``<properties>``."""

    variant: Literal["paper", "crazyflie"] = Field(
        "paper",
        description=(
            "Airframe, picks the URDF: the paper's 1 kg quadrotor or a Crazyflie (the paper's "
            "experiment)"
        ),
    )
    mass: PositiveFloat | None = Field(
        None, description="Drone mass [kg]; overrides the URDF's, its inertia scaled with it"
    )
    k_f: PositiveFloat | None = Field(
        None, description="Rotor thrust coefficient k_f of f = k_f w^2 (Eq. 8) [N s^2]"
    )
    k_m: PositiveFloat | None = Field(
        None, description="Rotor drag-moment coefficient k_m of M = k_m w^2 (Eq. 10) [N m s^2]"
    )
    arm_length: PositiveFloat | None = Field(
        None, description="Arm length L of Eq. 10, centre to rotor [m]"
    )
    max_rotor_speed: PositiveFloat | None = Field(None, description="Largest rotor speed [rad/s]")
    rotor_time_constant: NonNegFloat = Field(
        0.0, description="Time constant of a first-order rotor lag [s]; 0: none"
    )
    drag_coefficient: NonNegFloat | None = Field(
        None, description="Drag coefficient C_d of the wind drag model [-]"
    )
    frontal_area: NonNegFloat | None = Field(
        None, description="Frontal area A of the wind drag model [m^2]"
    )

    def resolved(self) -> dict[str, float]:
        """Every constant of this drone, the URDF's where the field is ``None``."""
        props = drone_properties(self.variant)
        out = {
            "mass": props["mass"],
            "k_f": props["kf"],
            "k_m": props["km"],
            "arm_length": props["arm"],
            "max_rotor_speed": props["max_rotor_speed"],
            "drag_coefficient": props["drag_coefficient"],
            "frontal_area": props["frontal_area"],
            "tether_attach_z": props["tether_attach_z"],
            "rotor_time_constant": self.rotor_time_constant,
        }
        for key in ("mass", "k_f", "k_m", "arm_length", "max_rotor_speed"):
            if getattr(self, key) is not None:
                out[key] = float(getattr(self, key))
        for key in ("drag_coefficient", "frontal_area"):
            if getattr(self, key) is not None:
                out[key] = float(getattr(self, key))
        return out

    def resolved_mass(self) -> float:
        return self.resolved()["mass"]


class TetherParams(_Model):
    """Elastic tether: a chain of ``segments`` rigid links in series with a Kelvin-Voigt element.

    ``stiffness`` K [N/m] and ``damping`` C [N s/m] are the paper's (§6.1: 20 and 1), ``length``
    l [m] the unstretched length (5). With a ``[winch]``, ``length`` is the reference length of
    K and C (K(l) = K length / l, ``stiffness_at``) and the run starts at
    ``winch.initial_length``. ``breaking_load`` [N]: the rated load, above which it parts.

    Why N = 5 by default. Accuracy does not ask for more: the chain is one multibody whose joints
    hold exactly, so the pull and velocity-step tests measure the same K = 19.84 N/m (-0.8 %) and C
    = 0.999 N s/m (-0.1 %) at N = 5, 10, 20 and 40, and the paper's scenario flies alike at N = 5
    and 20 (tension 3.98..4.02 N, angle 69.5..70.3 deg). What N buys is the shape of a sagging or
    slack tether (1 m links at N = 5) and the tether's own dynamics (transverse waves, not in the
    paper's mass-less model). Cost grows linearly, about 3 us per link per step
    (``bench/physics.py``: 77 us per step at N = 5, 54x real time, against 96 us, 44x, at N = 10, on
    the shared 2-core machine): N = 5 is the one that keeps the world above 50x real time. Chains of
    1..40 links (``MAX_SEGMENTS``); ``solver_iterations`` 10: the pin at the
    drone and the rover's wheel contacts are the only constraints the iterative solver has left.
    """

    length: PositiveFloat = Field(
        5.0,
        description=(
            "Unstretched length l [m]; with a [winch], the reference length l_ref of stiffness "
            "and damping"
        ),
    )
    stiffness: PositiveFloat = Field(
        20.0, description="Stiffness K of the Kelvin-Voigt element at length [N/m]; the paper's 20"
    )
    damping: NonNegFloat = Field(
        1.0, description="Damping C of the Kelvin-Voigt element at length [N s/m]; the paper's 1"
    )
    segments: Annotated[int, Field(ge=1, le=MAX_SEGMENTS)] = Field(
        5, description="Rigid links of the chain [-] (1 to 40: one PyBullet multibody)"
    )
    mass_per_metre: PositiveFloat = Field(
        0.001, description="Mass per metre [kg/m]: 5 g over 5 m, near the paper's mass-less tether"
    )
    drag_coefficient: NonNegFloat = Field(
        1.2,
        description="Cross-flow drag coefficient C_d of the links, as a cylinder [-]; 0: no drag",
    )
    diameter: PositiveFloat = Field(0.003, description="Diameter, for the drag area [m]")
    solver_iterations: Annotated[int, Field(ge=1, le=1000)] = Field(
        10, description="Iterations of PyBullet's constraint solver per step [-]"
    )
    #: N, the rated load: above it the tether parts (``tetherkite.sim.winch``); None: never
    breaking_load: PositiveFloat | None = Field(
        None, description="Rated load: above it the tether parts at the rover end [N]; unset: never"
    )

    def stiffness_at(self, length: float) -> float:
        """K(l) = K l_ref / l [N/m]: a rope's EA / l, the paper's K at l_ref = ``length``."""
        return self.stiffness if length == self.length else self.stiffness * self.length / length

    def damping_at(self, length: float) -> float:
        """C(l) = C l_ref / l [N s/m]: a Kelvin-Voigt rod's eta A / l."""
        return self.damping if length == self.length else self.damping * self.length / length


class WinchWaypoint(_Model):
    """One point of a scripted length schedule: the length [m] wanted at time t [s]."""

    t: NonNegFloat = Field(description="Time at which the line is to be at length [s]")
    length: PositiveFloat = Field(
        description="Length out wanted at t [m], within [min_length, max_length]"
    )


class WinchParams(_Model):
    """``[winch]``: a drum on the rover that pays out and reels in the tether (past the paper,
    §6.1: "we do not use a winch system"; ``tetherkite.sim.winch``).

    Lengths are the unstretched length out l [m]. With a winch the tether's K and C scale with
    it as a rope's do, K(l) = K_ref l_ref / l, C(l) = C_ref l_ref / l (EA / l and eta A / l),
    where K_ref, C_ref are ``tether.stiffness`` and ``tether.damping`` at the reference length
    l_ref = ``tether.length`` (the paper's K = 20 N/m, C = 1 N s/m at 5 m); the run starts at
    ``initial_length``. The motor's line speed is limited to ``max_speed`` [m/s] and changes by
    at most ``max_acceleration`` [m/s^2]; it holds at most ``torque_limit`` [N m] on a drum of
    ``drum_radius`` [m], so a line tension above torque_limit / drum_radius back-drives it.

    ``schedule`` is data for the rover's firmware, which plays it by commanding the rate
    (MAV_CMD_DO_WINCH); the physics never reads it.
    """

    initial_length: PositiveFloat = Field(
        5.0, description="Unstretched length out at the start [m]"
    )
    min_length: PositiveFloat = Field(
        1.0, description="Shortest length out: the drum stops there [m]"
    )
    max_length: PositiveFloat = Field(
        10.0, description="Longest length out: the drum stops there [m]"
    )
    max_speed: PositiveFloat = Field(0.5, description="Largest line speed of the motor [m/s]")
    max_acceleration: PositiveFloat = Field(
        1.0, description="Largest change of the line speed [m/s^2]"
    )
    torque_limit: PositiveFloat = Field(
        1.0,
        description=(
            "Largest torque the motor holds [N m]; a tension above torque_limit / drum_radius "
            "back-drives it"
        ),
    )
    drum_radius: PositiveFloat = Field(0.05, description="Radius of the drum [m]")
    schedule: tuple[WinchWaypoint, ...] = ()

    @model_validator(mode="after")
    def _lengths(self):
        lo, hi = self.min_length, self.max_length
        if not lo < hi:
            raise FieldError("max_length", f"must be > min_length ({lo})", hi)
        if not lo <= self.initial_length <= hi:
            raise FieldError(
                "initial_length", f"must be within [min_length, max_length] = [{lo}, {hi}]",
                self.initial_length,
            )  # fmt: skip
        prev = None
        for i, wp in enumerate(self.schedule):
            if prev is not None and not wp.t > prev:
                raise FieldError(
                    f"schedule[{i}].t", f"must be > the previous entry's t ({prev})", wp.t
                )
            if not lo <= wp.length <= hi:
                raise FieldError(
                    f"schedule[{i}].length",
                    f"must be within [min_length, max_length] = [{lo}, {hi}]",
                    wp.length,
                )
            prev = wp.t
        return self

    @property
    def holding_tension(self) -> float:
        """N, the largest line tension the motor holds: torque_limit / drum_radius."""
        return self.torque_limit / self.drum_radius


class LoadCellParams(_Model):
    """3-axis load cell at the rover's anchor (an HX711-class board: 10 or 80 Hz)."""

    rate_hz: PositiveFloat = Field(
        80.0, description="Sample rate of the load cell [Hz]; an HX711-class board gives 10 or 80"
    )
    noise_std: NonNegFloat = Field(
        0.0, description="Standard deviation of the Gaussian noise per axis [N]"
    )
    bias: Vec3 = Field((0.0, 0.0, 0.0), description="Constant bias per axis, world frame [N]")
    resolution: NonNegFloat = Field(0.0, description="Quantisation step [N]; 0: none")


class _WindBase(_Model):
    """A wind event on the drone: a ``force`` [N, world] or an ``air_velocity`` [m/s, world]
    turned into force by the drag model 0.5 rho C_d A |v_rel| v_rel."""

    t_start: NonNegFloat = Field(0.0, description="Onset of the event [s]")
    force: Vec3 | None = Field(
        None, description="Force on the drone, world frame W [N]; give this or air_velocity"
    )
    air_velocity: Vec3 | None = Field(
        None,
        description=(
            "Air velocity, world frame W, turned into force by the drag model 0.5 rho C_d A "
            "|v_rel| v_rel [m/s]; give this or force"
        ),
    )

    @model_validator(mode="after")
    def _one_of(self):
        if (self.force is None) == (self.air_velocity is None):
            raise ValueError("give exactly one of force or air_velocity")
        return self

    @property
    def vector(self) -> tuple[float, float, float]:
        return self.force if self.force is not None else self.air_velocity  # type: ignore[return-value]


class ConstantWind(_WindBase):
    """The full value from ``t_start`` on (the paper's 6 N, 1 N wind from 4 s)."""

    kind: Literal["constant"] = Field(
        "constant", description="Event kind: the full value from t_start on"
    )


class StepWind(_WindBase):
    """The full value from ``t_start`` for ``duration`` s (``None``: to the end)."""

    kind: Literal["step"] = Field(
        "step", description="Event kind: the full value from t_start for duration"
    )
    duration: PositiveFloat | None = Field(
        None, description="How long the step lasts [s]; unset: to the end of the run"
    )


class RampWind(_WindBase):
    """Rises linearly from 0 at ``t_start`` to the value over ``duration`` s, then holds."""

    kind: Literal["ramp"] = Field(
        "ramp", description="Event kind: a linear rise from 0, then the value held"
    )
    duration: PositiveFloat = Field(1.0, description="Rise time from 0 to the full value [s]")


class OneMinusCosineWind(_WindBase):
    """MIL-F-8785C discrete gust v = V_m/2 (1 - cos(pi x / d_m)), 0 <= x <= 2 d_m, expressed
    over time: peak V_m at ``t_start + duration / 2``, back to 0 at ``t_start + duration``."""

    kind: Literal["one_minus_cosine"] = Field(
        "one_minus_cosine", description="Event kind: the MIL-F-8785C discrete gust V_m/2 (1 - cos)"
    )
    duration: PositiveFloat = Field(
        1.0,
        description=(
            "Length of the gust: peak at t_start + duration / 2, back to 0 at t_start + "
            "duration [s]"
        ),
    )


class DrydenWind(_Model):
    """MIL-F-8785C low-altitude Dryden turbulence, an air velocity through the drag model.

    sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
    L_u = L_v = h / (0.177 + 0.000823 h)^1.2, L_w = h (h and L in feet), u along the mean wind.
    ``w20`` [m/s] or ``intensity`` (light / moderate / severe = 15 / 30 / 45 kt) sets W20;
    ``altitude`` h [m]; ``airspeed`` V [m/s] turns lengths into times (Taylor's frozen field),
    default |mean_air_velocity|, or W20 when there is no mean wind.
    """

    kind: Literal["dryden"] = Field(
        "dryden", description="Event kind: MIL-F-8785C Dryden turbulence"
    )
    t_start: NonNegFloat = Field(0.0, description="Onset of the turbulence [s]")
    intensity: Literal["light", "moderate", "severe"] | None = Field(
        None,
        description=(
            "Wind speed at 20 ft, W20, by name: light, moderate, severe = 15, 30, 45 kt; give "
            "this or w20"
        ),
    )
    w20: PositiveFloat | None = Field(
        None, description="Wind speed at 20 ft, W20 [m/s]; give this or intensity"
    )
    altitude: Annotated[float, Field(gt=0, le=304.8, allow_inf_nan=False)] = Field(
        5.0, description="Altitude h of the turbulence's scales [m], at most 1000 ft"
    )
    mean_air_velocity: Vec3 = Field(
        (0.0, 0.0, 0.0), description="Mean wind the turbulence rides on, world frame W [m/s]"
    )
    airspeed: PositiveFloat | None = Field(
        None,
        description=(
            "Speed V that turns the scale lengths into times (Taylor's frozen field) [m/s]; "
            "unset: |mean_air_velocity|, or W20 without a mean wind"
        ),
    )

    @model_validator(mode="after")
    def _intensity(self):
        if (self.intensity is None) == (self.w20 is None):
            raise ValueError("give exactly one of intensity or w20")
        return self

    @property
    def w20_mps(self) -> float:
        return float(self.w20) if self.w20 is not None else DRYDEN_W20[self.intensity]


WindEvent = Annotated[
    ConstantWind | StepWind | RampWind | OneMinusCosineWind | DrydenWind,
    Field(discriminator="kind"),
]


class WorldParams(_Model):
    """Everything ``tetherkite.sim.world.World`` is built from."""

    physics_hz: Annotated[float, Field(ge=30, le=10000, allow_inf_nan=False)] = 240.0
    seed: Annotated[int, Field(ge=0)] = 0
    gravity: PositiveFloat = 9.81
    air_density: PositiveFloat = 1.225  # kg/m^3
    rover: RoverParams = RoverParams()
    drone: DroneParams = DroneParams()
    tether: TetherParams = TetherParams()
    winch: WinchParams | None = None
    loadcell: LoadCellParams = LoadCellParams()
    wind: list[WindEvent] = []
    rover_start: Vec3 = Field(
        (0.0, 0.0, 0.0), description="Rover start pose x, y, yaw in the world frame W [m, m, rad]"
    )
    # drone centre of mass [m]; None: the paper's equilibrium geometry (Eq. 4-6) for T_eq = 4 N
    # at alpha_eq = 70 deg, the tether stretched to l + T_eq / K, the drone along +X_W.
    drone_start: Vec3 | None = Field(
        None,
        description=(
            "Drone start position (centre of mass) in the world frame W [m]; unset: the "
            "equilibrium on the taut tether (Eq. 4-6)"
        ),
    )

    def initial_tether_length(self) -> float:
        """The unstretched length out at the start [m]: ``winch.initial_length``, or
        ``tether.length`` without a winch."""
        return self.winch.initial_length if self.winch is not None else self.tether.length

    def resolved_drone_start(self) -> tuple[float, float, float]:
        if self.drone_start is not None:
            return self.drone_start
        x, y, _ = self.rover_start
        length = self.initial_tether_length()
        reach = length + 4.0 / self.tether.stiffness_at(length)
        alpha = math.radians(70.0)
        depth = -self.drone.resolved()["tether_attach_z"]
        return (
            x + reach * math.cos(alpha),
            y,
            ROVER_ATTACH_HEIGHT + reach * math.sin(alpha) + depth,
        )


class ParamsError(ValueError):
    """Bad world parameters; ``lines`` holds one ``"field.path: message, got value"`` each."""

    def __init__(self, lines: list[str]):
        self.lines = lines
        super().__init__("invalid world parameters:\n  " + "\n  ".join(lines))


def validation_error_lines(err: ValidationError) -> list[str]:
    """``"field.path: message, got value"`` for each error of a pydantic ``ValidationError``.

    The path skips pydantic's union-tag entries (``wind.0.dryden.w20`` -> ``wind.0.w20``).
    """
    tags = {"constant", "step", "ramp", "one_minus_cosine", "dryden"}
    lines = []
    for e in err.errors():
        loc = [str(p) for p in e["loc"]]
        loc = [p for i, p in enumerate(loc) if not (p in tags and i > 0 and loc[i - 1].isdigit())]
        cause = e.get("ctx", {}).get("error")
        if isinstance(cause, FieldError):  # our validators name the exact field
            path = ".".join([*loc, cause.field])
            lines.append(f"{path}: {cause.expected}, got {cause.got!r}")
            continue
        path = ".".join(loc) or "(top)"
        msg = e["msg"].removeprefix("Value error, ")
        lines.append(f"{path}: {msg}, got {e.get('input')!r}")
    return lines


def parse_world_params(data: WorldParams | Mapping[str, Any]) -> WorldParams:
    """``WorldParams`` from a mapping (or as given); raises ``ParamsError`` naming each field."""
    if isinstance(data, WorldParams):
        return data
    try:
        return WorldParams.model_validate(dict(data))
    except ValidationError as err:
        raise ParamsError(validation_error_lines(err)) from None
