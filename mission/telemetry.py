"""What the ground side knows of one vehicle, built from its MAVLink telemetry only.

Every timed message is checked against the last one of its kind: older or equal timestamps
(duplicated or reordered datagrams) are dropped and counted, so a stale sample never overwrites
a fresh one. A jump back in time by more than `restart_jump` seconds means the vehicle restarted:
the state is cleared and the jump accepted.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from tetherkite.common.px4_modes import Mode

#: COMMAND_ACK results kept per command id until the command queue takes them
ACKS_KEPT = 16
#: STATUSTEXT lines kept (the newest)
STATUSTEXT_KEPT = 64


#: the messages :meth:`VehicleState.handle` folds in (any other leaves the state as it was)
HANDLED = (
    "HEARTBEAT",
    "ATTITUDE",
    "LOCAL_POSITION_NED",
    "DEBUG_VECT",
    "SYSTEM_TIME",
    "PARAM_VALUE",
    "COMMAND_ACK",
    "STATUSTEXT",
)
#: their message ids, for a link that builds only the messages its reader looks at
HANDLED_IDS = frozenset(getattr(mavlink, f"MAVLINK_MSG_ID_{kind}") for kind in HANDLED)


@dataclass
class LoadCellSample:
    """One raw DEBUG_VECT "TETHER" sample: sim/vehicle time (s) and force on the rover, NED (N),
    as the three finite floats DEBUG_VECT carried (``force_xyz``)."""

    t: float
    force_xyz: tuple[float, float, float]

    @property
    def force_ned(self) -> np.ndarray:
        return np.array(self.force_xyz)


@dataclass
class VehicleState:
    sysid: int | None = None
    restart_jump: float = 1.0
    # heartbeat
    base_mode: int = 0
    custom_mode: int = 0
    # attitude, NED/FRD as MAVLink has it
    attitude_t: float = -math.inf
    roll: float = math.nan
    pitch: float = math.nan
    yaw: float = math.nan
    rollspeed: float = math.nan
    pitchspeed: float = math.nan
    yawspeed: float = math.nan
    # local position, NED, as LOCAL_POSITION_NED's floats (x, y, z) and (vx, vy, vz)
    position_t: float = -math.inf
    pos_xyz: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    vel_xyz: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    # load cell samples not yet consumed by the estimator
    loadcell_t: float = -math.inf
    pending_samples: list[LoadCellSample] = field(default_factory=list)
    last_sample: LoadCellSample | None = None
    # lockstep tick marker (SYSTEM_TIME.time_boot_ms), and latest time seen
    marker_ms: int | None = None
    time_s: float = 0.0
    params: dict[str, float] = field(default_factory=dict)
    # command -> results not yet taken, oldest first; bounded (ACKS_KEPT per command, and the
    # last STATUSTEXT_KEPT texts) so hours of unsolicited acks and notices never grow memory
    acks: dict[int, deque[int]] = field(default_factory=dict)
    statustext: deque[str] = field(default_factory=lambda: deque(maxlen=STATUSTEXT_KEPT))
    stale_dropped: int = 0
    restarts: int = 0

    @property
    def pos_ned(self) -> np.ndarray:
        """Local position NED (m), NaN until reported."""
        return np.array(self.pos_xyz, dtype=float)

    @property
    def vel_ned(self) -> np.ndarray:
        """Local velocity NED (m/s), NaN until reported."""
        return np.array(self.vel_xyz, dtype=float)

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str:
        return Mode.from_custom_mode(self.custom_mode).name

    def _fresh(self, last: float, now: float) -> bool:
        """True if `now` is newer than `last`; detects a vehicle restart (big jump back)."""
        if now > last:
            return True
        if last - now > self.restart_jump:
            self._restart()
            return True
        self.stale_dropped += 1
        return False

    def _restart(self) -> None:
        self.restarts += 1
        self.attitude_t = self.position_t = self.loadcell_t = -math.inf
        self.pending_samples.clear()
        self.marker_ms = None
        self.time_s = 0.0

    def handle(self, msg) -> None:
        """Fold one message of this vehicle into the state."""
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.base_mode = msg.base_mode
            self.custom_mode = msg.custom_mode
        elif kind == "ATTITUDE":
            t = msg.time_boot_ms / 1e3
            if self._fresh(self.attitude_t, t):
                self.attitude_t = t
                self.roll, self.pitch, self.yaw = msg.roll, msg.pitch, msg.yaw
                self.rollspeed, self.pitchspeed = msg.rollspeed, msg.pitchspeed
                self.yawspeed = msg.yawspeed
                self.time_s = max(self.time_s, t)
        elif kind == "LOCAL_POSITION_NED":
            t = msg.time_boot_ms / 1e3
            if self._fresh(self.position_t, t):
                self.position_t = t
                self.pos_xyz = (float(msg.x), float(msg.y), float(msg.z))
                self.vel_xyz = (float(msg.vx), float(msg.vy), float(msg.vz))
                self.time_s = max(self.time_s, t)
        elif kind == "DEBUG_VECT":
            if msg.name.rstrip("\x00") != "TETHER":
                return
            t = msg.time_usec / 1e6
            x, y, z = float(msg.x), float(msg.y), float(msg.z)
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
                self.stale_dropped += 1
                return
            if self._fresh(self.loadcell_t, t):
                self.loadcell_t = t
                sample = LoadCellSample(t, (x, y, z))
                self.pending_samples.append(sample)
                self.last_sample = sample
        elif kind == "SYSTEM_TIME":
            t = msg.time_boot_ms / 1e3
            if self.marker_ms is not None and msg.time_boot_ms <= self.marker_ms:
                if self.marker_ms / 1e3 - t > self.restart_jump:
                    self._restart()
                else:
                    self.stale_dropped += 1
                    return
            self.marker_ms = msg.time_boot_ms
            self.time_s = max(self.time_s, t)
        elif kind == "PARAM_VALUE":
            self.params[msg.param_id.rstrip("\x00")] = float(msg.param_value)
        elif kind == "COMMAND_ACK":
            self.acks.setdefault(int(msg.command) & 0xFFFF, deque(maxlen=ACKS_KEPT)).append(
                msg.result
            )
        elif kind == "STATUSTEXT":
            self.statustext.append(msg.text.rstrip("\x00"))

    def take_samples(self) -> list[LoadCellSample]:
        out, self.pending_samples = self.pending_samples, []
        return out
