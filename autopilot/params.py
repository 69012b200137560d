"""AutopilotParams: the firmware's settings, the scenario's ``[autopilot]`` table.

Pure pydantic (no pybullet), so the scenario loader can validate it in any process. Field names
that are PX4 parameters keep PX4's spelling (COM_OF_LOSS_T); the paper's gains keep its symbols.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Vec3 = tuple[float, float, float]
Vec2 = tuple[float, float]


class AutopilotParams(BaseModel):
    """Settings of both vehicles' firmware.

    - ``k_eta_p``, ``k_eta_d``: PD gains of Eq. 30-32 (roll, pitch, yaw), output rad/s of rotor
      speed deviation per rad (per rad/s). Paper §6.1: [100, 100, 100] and [20, 20, 20].
    - ``COM_OF_LOSS_T``: seconds without an offboard setpoint before the failsafe (PX4's name).
    - ``failsafe``: action on offboard loss. ``"descend"`` levels the drone and sinks at
      ``land_speed`` (PX4 AUTO.LAND), ``"hold"`` levels and holds height (AUTO.LOITER),
      ``"disarm"`` stops the rotors.
    - ``land_speed``: descent rate of LAND and of the failsafe [m/s] (PX4 MPC_LAND_SPEED).
    - ``vz_kp``, ``vz_ki``: vertical-speed loop of the firmware's own modes [N per m/s, N per m].
    - ``rover_law``: ``"tracker"`` (the rover's own go-to-goal / velocity tracker) or
      ``"paper"`` (Eq. 20 with k_g^p, k_g^d).
    - ``k_g_p``, ``k_g_d``: gains of Eq. 20 along X_W, Y_W (paper: [0.4, 0.4], [1, 1]).
    - ``lockstep_timeout``: wall seconds the lockstep clock waits for a tick's setpoints.
    - ``client_latency_ticks``: the ground client's latency in control ticks the lockstep clock
      allows (the scenario's ``[rates] client_latency_ticks``): 0, tick k's setpoint acts from
      t_k (the sim waits for it); 1, from t_k+1 (the sim steps [t_k, t_k+1] meanwhile).
    - ``start_airborne``: the drone starts armed in AUTO.LOITER, holding its start position, as a
      tethered drone already flying when the ground client connects (a scenario starts it in the
      air on its tether, and the scenario loader makes this the default there); ``False`` (the
      default here) starts it disarmed in STABILIZED, as PX4 boots. Disarmed in the air it would
      fall for as long as a real-time client takes to connect. A ground start boots disarmed,
      landed, in AUTO.LOITER, as PX4's commander does (``UserModeIntention``: the intended nav
      state starts as NAVIGATION_STATE_AUTO_LOITER).
    - ``MPC_*``: PX4's multicopter position controller (``tetherkite.autopilot.position_control``),
      its names, units and defaults (``mc_pos_control/*_params.yaml``), except that the tilt limit
      is ``max_tilt`` above (MPC_TILTMAX_AIR, in radians here) and the hover thrust the airframe's
      own (MPC_THR_HOVER, read-only). ``MPC_TKO_SPEED``, ``MPC_TKO_RAMP_T``: the takeoff climb.
    - ``MIS_TAKEOFF_ALT``: takeoff height above the current altitude when NAV_TAKEOFF's param 7
      is NaN (PX4 ``takeoff.cpp``).
    - ``RTL_RETURN_ALT``: return altitude above home, 3 m, not PX4's 60 m: a 5 m tether anchored
      on a rover beside home cannot reach 60 m, and 3 m above home keeps the drone within about
      3.2 m of the anchor, inside the tether's reach with margin, and above MIS_TAKEOFF_ALT so a
      return from the takeoff height climbs a little first, as PX4's would. Near home PX4's cone
      (``rtl.cpp`` computeReturnAltitude, RTL_MIN_DIST, RTL_CONE_ANG, NAV_ACC_RAD) limits it
      anyway. ``RTL_DESCEND_ALT`` (2 m, PX4 30 m) likewise; ``RTL_LAND_DELAY`` PX4's.
    - ``NAV_ACC_RAD``: horizontal acceptance radius of a reposition and of RTL's legs, 0.5 m
      (PX4's 10 m is a fixed-wing-sized radius: on a 5 m tether every point would be "reached"
      at once); ``NAV_MC_ALT_RAD`` the vertical one, PX4's 0.8 m.
    - ``COM_DISARM_LAND``: seconds landed after a takeoff before the auto-disarm (<= 0: never);
      ``COM_DISARM_PRFLT`` the same for an armed vehicle that never took off (PX4
      ``Commander.cpp`` handleAutoDisarm). ``LNDMC_*``: the multicopter land detector
      (``tetherkite.autopilot.land_detector``).
    - ``SIM_GPS_USED``: satellites the simulated GPS receiver uses (PX4 SITL's parameter, 10);
      below 4 there is no fix, so no global position (GPS_RAW_INT fix 0, SYS_STATUS GPS
      unhealthy, no GLOBAL_POSITION_INT), as PX4 SITL's sensor_gps_sim.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    k_eta_p: Vec3 = Field(
        (100.0, 100.0, 100.0),
        description=(
            "Proportional gains of the attitude law Eq. 30-32, roll, pitch, yaw [(rad/s)/rad]: "
            "rotor-speed deviation per rad of attitude error; the paper's 100"
        ),
    )
    k_eta_d: Vec3 = Field(
        (20.0, 20.0, 20.0),
        description=(
            "Derivative gains of Eq. 30-32, roll, pitch, yaw [(rad/s)/(rad/s)]: rotor-speed "
            "deviation per rad/s of rate error; the paper's 20"
        ),
    )
    COM_OF_LOSS_T: float = Field(
        1.0,
        gt=0.0,
        le=60.0,
        description=(
            "Time without an offboard setpoint before the failsafe acts [s] (PX4's COM_OF_LOSS_T)"
        ),
    )
    failsafe: Literal["descend", "hold", "disarm"] = Field(
        "descend",
        description=(
            "Action on offboard loss: descend (level, sink at land_speed: PX4 AUTO.LAND), hold "
            "(level, hold height: AUTO.LOITER) or disarm (rotors off)"
        ),
    )
    land_speed: float = Field(
        0.5,
        gt=0.0,
        le=3.0,
        description="Descent rate of LAND and of the failsafe [m/s] (PX4's MPC_LAND_SPEED)",
    )
    vz_kp: float = Field(
        4.0,
        ge=0.0,
        description=(
            "Proportional gain of the vertical-speed loop of the firmware's own modes "
            "[N/(m/s)] (parameter MPC_Z_VEL_P)"
        ),
    )
    vz_ki: float = Field(
        2.0,
        ge=0.0,
        description="Integral gain of the vertical-speed loop [N/m] (parameter MPC_Z_VEL_I)",
    )
    max_tilt: float = Field(
        0.6,
        gt=0.0,
        le=1.5,
        description=(
            "Tilt limit of the firmware's modes and setpoints [rad] (PX4's MPC_TILTMAX_AIR, in "
            "degrees there)"
        ),
    )
    rover_law: Literal["tracker", "paper"] = Field(
        "tracker",
        description=(
            "The rover's law: tracker (its own go-to-goal and velocity tracker) or paper (Eq. "
            "20 with k_g_p, k_g_d)"
        ),
    )
    k_g_p: Vec2 = Field(
        (0.4, 0.4), description="Gains rho of Eq. 20 along X_W, Y_W [1/s]; the paper's 0.4"
    )
    k_g_d: Vec2 = Field(
        (1.0, 1.0),
        description="Gains k_g^d of Eq. 20 along X_W, Y_W, on the path velocity [-]; the paper's 1",
    )
    rover_max_speed: float = Field(
        1.0, gt=0.0, description="Top speed of the rover [m/s] (parameter GND_SPEED_MAX)"
    )
    rover_heading_gain: float = Field(
        3.0,
        gt=0.0,
        description=(
            "Heading gain of the rover's tracker [1/s]: yaw rate per rad of heading error "
            "(GND_HDG_P)"
        ),
    )
    rover_speed_gain: float = Field(
        1.0,
        gt=0.0,
        description=(
            "Speed gain of the rover's tracker [1/s]: speed per m of distance to the target "
            "(GND_SPEED_P)"
        ),
    )
    rover_accept_radius: float = Field(
        0.05,
        ge=0.0,
        description=(
            "Distance at which the rover's tracker counts a target reached [m] (GND_ACC_RAD)"
        ),
    )
    lockstep_timeout: float = Field(
        2.0, gt=0.0, description="Wall time the lockstep clock waits for a tick's setpoints [s]"
    )
    client_latency_ticks: Literal[0, 1] = Field(
        0,
        description=(
            "The ground client's latency in control ticks [-]: set in [rates] client_latency_ticks"
        ),
    )
    start_airborne: bool = Field(
        False,
        description=(
            "true: the drone starts armed in AUTO.LOITER at its start position, as a tethered "
            "drone already flying; false: disarmed, as PX4 boots"
        ),
    )
    # PX4's multicopter position control (mc_pos_control), PX4's names, units and defaults
    MPC_XY_P: float = Field(
        0.95,
        ge=0.0,
        le=2.0,
        description="Proportional gain of the horizontal position error [1/s] (PX4)",
    )
    MPC_Z_P: float = Field(
        1.0,
        ge=0.0,
        le=1.5,
        description="Proportional gain of the vertical position error [1/s] (PX4)",
    )
    MPC_XY_VEL_P_ACC: float = Field(
        1.8,
        gt=0.0,
        le=15.0,
        description="Proportional gain of the horizontal velocity error [1/s]: m/s^2 per m/s (PX4)",
    )
    MPC_XY_VEL_I_ACC: float = Field(
        0.4,
        ge=0.0,
        le=60.0,
        description="Integral gain of the horizontal velocity error [1/s^2] (PX4)",
    )
    MPC_XY_VEL_D_ACC: float = Field(
        0.2,
        ge=0.0,
        le=2.0,
        description="Derivative gain of the horizontal velocity error [-]: m/s^2 per m/s^2 (PX4)",
    )
    MPC_Z_VEL_P_ACC: float = Field(
        4.0,
        ge=2.0,
        le=15.0,
        description="Proportional gain of the vertical velocity error [1/s] (PX4)",
    )
    MPC_Z_VEL_I_ACC: float = Field(
        2.0,
        ge=0.2,
        le=3.0,
        description="Integral gain of the vertical velocity error [1/s^2] (PX4)",
    )
    MPC_Z_VEL_D_ACC: float = Field(
        0.0, ge=0.0, le=2.0, description="Derivative gain of the vertical velocity error [-] (PX4)"
    )
    MPC_XY_VEL_MAX: float = Field(
        12.0, ge=0.0, le=20.0, description="Largest horizontal velocity [m/s] (PX4)"
    )
    MPC_XY_CRUISE: float = Field(
        5.0, ge=0.0, le=20.0, description="Horizontal cruise speed of the auto modes [m/s] (PX4)"
    )
    MPC_Z_VEL_MAX_UP: float = Field(
        3.0, ge=0.5, le=8.0, description="Largest climb rate [m/s] (PX4)"
    )
    MPC_Z_VEL_MAX_DN: float = Field(
        1.5, ge=0.5, le=4.0, description="Largest descent rate [m/s] (PX4)"
    )
    MPC_ACC_HOR: float = Field(
        3.0, ge=2.0, le=15.0, description="Largest horizontal acceleration [m/s^2] (PX4)"
    )
    MPC_THR_MIN: float = Field(
        0.12,
        ge=0.05,
        le=1.0,
        description="Least collective thrust in the auto modes, normalised [-] (PX4)",
    )
    MPC_THR_MAX: float = Field(
        1.0, ge=0.0, le=1.0, description="Largest collective thrust, normalised [-] (PX4)"
    )
    MPC_TKO_SPEED: float = Field(
        1.5, ge=1.0, le=5.0, description="Climb rate of a takeoff [m/s] (PX4)"
    )
    MPC_TKO_RAMP_T: float = Field(
        3.0, ge=0.1, le=1.0e3, description="Time of the takeoff's thrust ramp [s] (PX4)"
    )
    # navigator (mission_params.yaml, rtl_params.yaml, navigator_params.yaml)
    MIS_TAKEOFF_ALT: float = Field(
        2.5,
        ge=0.0,
        description=(
            "Takeoff height above the current altitude when NAV_TAKEOFF's param 7 is NaN [m] (PX4)"
        ),
    )
    RTL_RETURN_ALT: float = Field(
        3.0,
        ge=0.0,
        le=150.0,
        description=(
            "Return altitude above home [m]; 3 m, not PX4's 60 m, within a 5 m tether's reach"
        ),
    )
    RTL_DESCEND_ALT: float = Field(
        2.0,
        ge=0.0,
        le=100.0,
        description="Altitude above home a return descends to before it lands [m]; PX4's is 30 m",
    )
    RTL_LAND_DELAY: float = Field(
        0.0,
        ge=-1.0,
        le=300.0,
        description="Hover time at RTL_DESCEND_ALT before landing [s]; -1: stay (PX4)",
    )
    RTL_MIN_DIST: float = Field(
        10.0,
        ge=0.5,
        le=100.0,
        description=(
            "Horizontal distance from home within which the return altitude follows the cone "
            "[m] (PX4)"
        ),
    )
    RTL_CONE_ANG: float = Field(
        45.0,
        ge=0.0,
        le=90.0,
        description="Half-angle of the return-altitude cone above home [deg] (PX4)",
    )
    NAV_ACC_RAD: float = Field(
        0.5,
        ge=0.05,
        le=200.0,
        description=(
            "Horizontal acceptance radius of a reposition and of the return's legs [m]; PX4's "
            "10 m is a fixed-wing's"
        ),
    )
    NAV_MC_ALT_RAD: float = Field(
        0.8, ge=0.05, le=200.0, description="Vertical acceptance radius [m] (PX4)"
    )
    # commander and land detector (commander_params.yaml, land_detector_params_mc.c)
    COM_DISARM_LAND: float = Field(
        2.0,
        le=20.0,
        description="Time landed after a takeoff before the auto-disarm [s]; <= 0: never (PX4)",
    )
    COM_DISARM_PRFLT: float = Field(
        10.0, le=20.0, description="Time armed without a takeoff before the auto-disarm [s] (PX4)"
    )
    LNDMC_TRIG_TIME: float = Field(
        1.0, ge=0.1, le=10.0, description="Time the land detector's conditions must hold [s] (PX4)"
    )
    LNDMC_Z_VEL_MAX: float = Field(
        0.25, gt=0.0, description="Largest vertical speed of a landed vehicle [m/s] (PX4)"
    )
    LNDMC_XY_VEL_MAX: float = Field(
        1.5, gt=0.0, description="Largest horizontal speed of a landed vehicle [m/s] (PX4)"
    )
    LNDMC_ROT_MAX: float = Field(
        20.0, gt=0.0, description="Largest rotation rate of a landed vehicle [deg/s] (PX4)"
    )
    # PX4 SITL's simulated GPS receiver (sensor_gps_sim): satellites used, a 3-D fix from 4
    SIM_GPS_USED: int = Field(
        10,
        ge=0,
        le=50,
        description=(
            "Satellites the simulated GPS receiver uses [-]; below 4 there is no fix (PX4 SITL)"
        ),
    )

    @field_validator("k_eta_p", "k_eta_d", "k_g_p", "k_g_d")
    @classmethod
    def _non_negative(cls, v):
        if any(not (x >= 0.0) for x in v):
            raise ValueError(f"expected non-negative gains, got {list(v)}")
        return v
