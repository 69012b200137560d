"""The MAVLink parameter protocol's table: PX4-style names onto AutopilotParams fields.

Every value travels as MAV_PARAM_TYPE_REAL32 (plain float, which MAVProxy and pymavlink read
without PX4's byte-wise integer encoding). A PARAM_SET that fails AutopilotParams' validation or
touches a read-only entry leaves the value unchanged; the reply carries the value in force, as
PX4 answers, and the reason goes to STATUSTEXT.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import ValidationError

from tetherkite.autopilot.params import AutopilotParams


@dataclass(frozen=True)
class ParamEntry:
    """One parameter: ``field`` (and ``index`` for vector fields) of AutopilotParams, or a
    read-only value computed by ``getter``. ``encode``/``decode`` map enums to numbers."""

    name: str
    field: str | None = None
    index: int | None = None
    getter: Callable[[], float] | None = None
    encode: dict | None = None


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

    def value(self, i: int) -> float:
        e = self.entries[i]
        if e.getter is not None:
            return float(e.getter())
        v = getattr(self._get(), e.field)
        if e.index is not None:
            v = v[e.index]
        if e.encode is not None:
            v = e.encode[v]
        return float(v)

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
        else:
            new = float(value)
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
        ParamEntry("COM_OBL_RC_ACT", "failsafe", encode=FAILSAFE_CODES),
        ParamEntry("MPC_LAND_SPEED", "land_speed"),
        ParamEntry("MPC_Z_VEL_P", "vz_kp"),
        ParamEntry("MPC_Z_VEL_I", "vz_ki"),
        ParamEntry("MPC_TILTMAX_AIR", "max_tilt"),
        ParamEntry("MPC_THR_HOVER", getter=hover_thrust),
        ParamEntry("TK_MAX_THRUST", getter=max_thrust),
    ]
    return entries


def rover_entries():
    """Parameters of the rover firmware."""
    return [
        ParamEntry("COM_OF_LOSS_T", "COM_OF_LOSS_T"),
        ParamEntry("GND_LAW", "rover_law", encode=ROVER_LAW_CODES),
        ParamEntry("GND_KGP_X", "k_g_p", 0),
        ParamEntry("GND_KGP_Y", "k_g_p", 1),
        ParamEntry("GND_KGD_X", "k_g_d", 0),
        ParamEntry("GND_KGD_Y", "k_g_d", 1),
        ParamEntry("GND_SPEED_MAX", "rover_max_speed"),
        ParamEntry("GND_SPEED_P", "rover_speed_gain"),
        ParamEntry("GND_HDG_P", "rover_heading_gain"),
        ParamEntry("GND_ACC_RAD", "rover_accept_radius"),
    ]
