"""The MAVLink parameter protocol's table: PX4-style names onto AutopilotParams fields.

Each entry has PX4's type for that name (``param_type``: MAV_PARAM_TYPE_REAL32 unless PX4 declares
the parameter ``int32``, as COM_OBL_RC_ACT); the edge encodes INT32 values byte-wise
(:mod:`tetherkite.autopilot.param_encoding`) and refuses a PARAM_SET of the other type, as PX4 does.
An INT32 entry's value is an int, a REAL32 entry's a float. A PARAM_SET that fails AutopilotParams'
validation or touches a read-only entry leaves the value unchanged; the reply carries the value in
force, as PX4 answers, and the reason goes to STATUSTEXT.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import ValidationError

from tetherkite.autopilot.param_encoding import INT32, REAL32
from tetherkite.autopilot.params import AutopilotParams


@dataclass(frozen=True)
class ParamEntry:
    """One parameter: ``field`` (and ``index`` for vector fields) of AutopilotParams, or a
    read-only value computed by ``getter``. ``encode``/``decode`` map enums to numbers.
    ``param_type``: MAV_PARAM_TYPE_REAL32 (the default) or MAV_PARAM_TYPE_INT32, as PX4
    declares the parameter (its ``*_params.yaml`` / ``*_params.c``). ``scale``: the parameter's
    value is the field's times ``scale``, where PX4's unit differs from the field's (degrees on
    the wire for a field in radians)."""

    name: str
    field: str | None = None
    index: int | None = None
    getter: Callable[[], float] | None = None
    encode: dict | None = None
    param_type: int = REAL32
    scale: float = 1.0


FAILSAFE_CODES = {"descend": 4, "hold": 5, "disarm": 7}  # PX4 COM_OBL_RC_ACT: land, hold, ...
ROVER_LAW_CODES = {"tracker": 0, "paper": 1}


class ParamTable:
    """Ordered parameters over a mutable AutopilotParams held by the vehicle."""

    def __init__(self, entries: list[ParamEntry], get_params, set_params):
        for e in entries:
            if len(e.name) > 16:
                raise ValueError(f"param name: expected at most 16 characters, got {e.name!r}")
        self.entries = entries
        self.by_name = {e.name: i for i, e in enumerate(entries)}
        self._get = get_params
        self._set = set_params

    def __len__(self) -> int:
        return len(self.entries)

    def value(self, i: int) -> int | float:
        e = self.entries[i]
        if e.getter is not None:
            v = e.getter()
        else:
            v = getattr(self._get(), e.field)
            if e.index is not None:
                v = v[e.index]
            if e.encode is not None:
                v = e.encode[v]
        return int(v) if e.param_type == INT32 else float(v) * e.scale

    def set(self, name: str, value: float) -> tuple[int, str]:
        """Set by name; returns (index, error text or "")."""
        if name not in self.by_name:
            return -1, f"Param {name} unknown"
        i = self.by_name[name]
        e = self.entries[i]
        if e.getter is not None:
            return i, f"Param {name} is read-only"
        if not math.isfinite(value):
            return i, f"Param {name}: expected a finite number, got {value}"
        if e.encode is not None:
            decode = {code: key for key, code in e.encode.items()}
            if int(value) != value or int(value) not in decode:
                return i, f"Param {name}: expected one of {sorted(decode)}, got {value:g}"
            new = decode[int(value)]
        elif e.param_type == INT32:
            if int(value) != value:
                return i, f"Param {name}: expected an integer, got {value:g}"
            new = int(value)
        else:
            new = float(value) / e.scale
        cur = self._get()
        data = cur.model_dump()
        if e.index is not None:
            vec = list(data[e.field])
            vec[e.index] = new
            new = vec
        data[e.field] = new
        try:
            params = AutopilotParams.model_validate(data)
        except ValidationError as err:
            first = err.errors()[0]
            return i, f"Param {name}: {first['msg']}"
        self._set(params)
        return i, ""


def drone_entries(hover_thrust: Callable[[], float], max_thrust: Callable[[], float]):
    """Parameters of the drone firmware."""
    axes = ("ROLL", "PITCH", "YAW")
    entries = [ParamEntry(f"ATT_KP_{a}", "k_eta_p", i) for i, a in enumerate(axes)]
    entries += [ParamEntry(f"ATT_KD_{a}", "k_eta_d", i) for i, a in enumerate(axes)]
    entries += [
        ParamEntry("COM_OF_LOSS_T", "COM_OF_LOSS_T"),
        ParamEntry("COM_OBL_RC_ACT", "failsafe", encode=FAILSAFE_CODES, param_type=INT32),
        ParamEntry("MPC_LAND_SPEED", "land_speed"),
        ParamEntry("MPC_Z_VEL_P", "vz_kp"),
        ParamEntry("MPC_Z_VEL_I", "vz_ki"),
        ParamEntry("MPC_TILTMAX_AIR", "max_tilt", scale=180.0 / math.pi),  # PX4: degrees
        ParamEntry("MPC_THR_HOVER", getter=hover_thrust),
        ParamEntry("TK_MAX_THRUST", getter=max_thrust),
    ]
    # PX4 float parameters that are AutopilotParams fields of the same name (position control,
    # takeoff, return, land detector, auto-disarm), appended so earlier indices stay
    entries += [ParamEntry(name, name) for name in PX4_FLOAT_FIELDS]
    entries.append(ParamEntry("SIM_GPS_USED", "SIM_GPS_USED", param_type=INT32))
    return entries


PX4_FLOAT_FIELDS = (
    "MPC_XY_P",
    "MPC_Z_P",
    "MPC_XY_VEL_P_ACC",
    "MPC_XY_VEL_I_ACC",
    "MPC_XY_VEL_D_ACC",
    "MPC_Z_VEL_P_ACC",
    "MPC_Z_VEL_I_ACC",
    "MPC_Z_VEL_D_ACC",
    "MPC_XY_VEL_MAX",
    "MPC_XY_CRUISE",
    "MPC_Z_VEL_MAX_UP",
    "MPC_Z_VEL_MAX_DN",
    "MPC_ACC_HOR",
    "MPC_THR_MIN",
    "MPC_THR_MAX",
    "MPC_TKO_SPEED",
    "MPC_TKO_RAMP_T",
    "MIS_TAKEOFF_ALT",
    "RTL_RETURN_ALT",
    "RTL_DESCEND_ALT",
    "RTL_LAND_DELAY",
    "RTL_MIN_DIST",
    "RTL_CONE_ANG",
    "NAV_ACC_RAD",
    "NAV_MC_ALT_RAD",
    "COM_DISARM_LAND",
    "COM_DISARM_PRFLT",
    "LNDMC_TRIG_TIME",
    "LNDMC_Z_VEL_MAX",
    "LNDMC_XY_VEL_MAX",
    "LNDMC_ROT_MAX",
)


def rover_entries():
    """Parameters of the rover firmware."""
    return [
        ParamEntry("COM_OF_LOSS_T", "COM_OF_LOSS_T"),
        ParamEntry("GND_LAW", "rover_law", encode=ROVER_LAW_CODES, param_type=INT32),
        ParamEntry("GND_KGP_X", "k_g_p", 0),
        ParamEntry("GND_KGP_Y", "k_g_p", 1),
        ParamEntry("GND_KGD_X", "k_g_d", 0),
        ParamEntry("GND_KGD_Y", "k_g_d", 1),
        ParamEntry("GND_SPEED_MAX", "rover_max_speed"),
        ParamEntry("GND_SPEED_P", "rover_speed_gain"),
        ParamEntry("GND_HDG_P", "rover_heading_gain"),
        ParamEntry("GND_ACC_RAD", "rover_accept_radius"),
        ParamEntry("SIM_GPS_USED", "SIM_GPS_USED", param_type=INT32),
    ]
