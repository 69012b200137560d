"""Telemetry streams on sim time, per link as PX4 keeps them: which message is due when.

PX4 runs one ``Mavlink`` instance per link, each with its own stream list and rates, set at start
from the link's mode (``src/modules/mavlink/mavlink_main.cpp``, ``configure_streams_to_default``)
and changed by SET_MESSAGE_INTERVAL on that link only. PX4 SITL starts the offboard-API port
(14540) in mode "onboard" and the ground-station port (14550) in mode "normal"
(``ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink``), which then raises some of the
ground-station port's streams to 50 Hz (``mavlink stream -r 50 -s ...``). :data:`PX4_STREAM_HZ`
copies both mode tables for the messages this firmware builds, :data:`SITL_GCS_HZ` the SITL
raises; :func:`link_rates` combines them per link. Each link owns a :class:`StreamScheduler`.

Due times are multiples of the interval on sim time, so a lockstep run emits the same messages at
the same ticks however fast the machine.
"""

from __future__ import annotations

import math

ONBOARD = "onboard"
NORMAL = "normal"
#: The mode of each destination port, in the order the Simulator passes them (offboard, GCS)
LINK_MODES = (ONBOARD, NORMAL)

#: PX4's sim GPS (src/modules/simulation/sensor_gps_sim/SensorGpsSim.cpp) samples at 8 Hz. The
#: onboard mode streams GPS_RAW_INT "unlimited": every new sample, hence this rate.
GPS_SAMPLE_HZ = 8.0

#: WINCH_STATUS [Hz] on every link (the rover's winch): PX4's mavlink module has no winch stream;
#: ArduPilot streams it in an SRx_EXTRA group.
WINCH_STATUS_HZ = 10.0

#: Default rates [Hz] per link mode, from mavlink_main.cpp's streams_mode_onboard and
#: streams_mode_normal. HEARTBEAT is configured at 1 Hz on every link (Mavlink::task_main). A
#: stream a mode does not list is off there (0) but can be switched on by SET_MESSAGE_INTERVAL.
PX4_STREAM_HZ: dict[str, dict[str, float]] = {
    ONBOARD: {
        "HEARTBEAT": 1.0,
        "ATTITUDE": 100.0,
        "ATTITUDE_QUATERNION": 50.0,
        "ATTITUDE_TARGET": 10.0,
        "LOCAL_POSITION_NED": 30.0,
        "GLOBAL_POSITION_INT": 50.0,
        "GPS_RAW_INT": GPS_SAMPLE_HZ,
        "ALTITUDE": 10.0,
        "VFR_HUD": 10.0,
        "SYS_STATUS": 5.0,
        "EXTENDED_SYS_STATE": 5.0,
        "HOME_POSITION": 0.5,
        "BATTERY_STATUS": 0.5,
        "SYSTEM_TIME": 1.0,
        "WINCH_STATUS": WINCH_STATUS_HZ,
    },
    NORMAL: {
        "HEARTBEAT": 1.0,
        "ATTITUDE": 15.0,
        "ATTITUDE_QUATERNION": 10.0,
        "ATTITUDE_TARGET": 2.0,
        "LOCAL_POSITION_NED": 1.0,
        "GLOBAL_POSITION_INT": 5.0,
        "GPS_RAW_INT": 5.0,
        "ALTITUDE": 1.0,
        "VFR_HUD": 4.0,
        "SYS_STATUS": 1.0,
        "EXTENDED_SYS_STATE": 1.0,
        "HOME_POSITION": 0.5,
        "BATTERY_STATUS": 0.5,
        "WINCH_STATUS": WINCH_STATUS_HZ,
    },
}


#: What PX4 SITL's px4-rc.mavlink sets on the ground-station link after starting it [Hz].
SITL_GCS_HZ = {
    "LOCAL_POSITION_NED": 50.0,
    "GLOBAL_POSITION_INT": 50.0,
    "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 50.0,
    "ATTITUDE_TARGET": 50.0,
}


def link_mode(index: int) -> str:
    """The PX4 mode of destination port ``index`` (0 the offboard API, then ground stations)."""
    return LINK_MODES[min(index, len(LINK_MODES) - 1)]


def link_rates(mode: str, names) -> dict[str, float]:
    """PX4 SITL's default rate [Hz] on a link of ``mode`` of each stream in ``names`` (0: off)."""
    table = PX4_STREAM_HZ[mode]
    if mode == NORMAL:
        table = {**table, **SITL_GCS_HZ}
    return {name: table.get(name, 0.0) for name in names}


#: [s] a stream is due this much before its due time: sim times are float products of the step
#: count, and a due time an exact multiple of the interval must not miss its step by one ulp
DUE_TOLERANCE = 1e-9


class StreamScheduler:
    """One link's streams: message name -> interval [s]; ``due(now)`` yields the names to send.

    ``earliest`` is the first due time of any stream (nothing is due before it), so a caller at
    the physics rate (240 Hz), where most steps have nothing due, can skip with one compare;
    ``on_change(earliest)``, when set, is called whenever SET_MESSAGE_INTERVAL moves it earlier.
    """

    def __init__(self, defaults_hz: dict[str, float]):
        self.defaults = {name: (1.0 / hz if hz > 0 else None) for name, hz in defaults_hz.items()}
        self.interval: dict[str, float | None] = dict(self.defaults)
        self.next_due: dict[str, float] = dict.fromkeys(self.defaults, 0.0)
        self.earliest = 0.0
        self.on_change = None

    def known(self, name: str) -> bool:
        return name in self.defaults

    def set_interval_us(self, name: str, interval_us: float, now: float) -> None:
        """SET_MESSAGE_INTERVAL semantics: -1 disables, 0 restores the default, >0 microseconds."""
        if interval_us == 0:
            self.interval[name] = self.defaults[name]
        elif interval_us < 0:
            self.interval[name] = None
        else:
            self.interval[name] = interval_us * 1e-6
        self.next_due[name] = now
        self.earliest = min(self.earliest, now)
        if self.on_change is not None:
            self.on_change(self.earliest)

    def interval_us(self, name: str) -> int:
        """MESSAGE_INTERVAL's value: -1 when disabled."""
        iv = self.interval.get(name)
        return -1 if iv is None else int(round(iv * 1e6))

    def due(self, now: float) -> list[str]:
        t = now + DUE_TOLERANCE
        if t < self.earliest:
            return []
        out = []
        earliest = math.inf
        next_due = self.next_due
        for name, iv in self.interval.items():
            if iv is None:
                continue
            nd = next_due[name]
            if t >= nd:
                out.append(name)
                # next multiple of the interval after now: a slow loop skips, it does not burst
                nd = next_due[name] = (math.floor(t / iv) + 1) * iv
            if nd < earliest:
                earliest = nd
        self.earliest = earliest
        return out
