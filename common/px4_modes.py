"""PX4's flight modes as MAVLink carries them, for the firmware and the ground client alike.

PX4 (src/modules/commander/px4_custom_mode.h) puts the main mode in bits 16-23 of
HEARTBEAT.custom_mode and SET_MODE.custom_mode and the sub mode (AUTO's only, here) in bits 24-31:
OFFBOARD is 6 << 16 = 0x00060000, AUTO.LOITER (4 << 16) | (3 << 24). MAV_CMD_DO_SET_MODE carries
the plain numbers instead: param1 MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 main, param3 sub.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class MainMode(IntEnum):
    """PX4 main modes (px4_custom_mode.h, PX4_CUSTOM_MAIN_MODE_*)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7
    RATTITUDE = 8


class AutoSubMode(IntEnum):
    """PX4 AUTO sub modes (px4_custom_mode.h, PX4_CUSTOM_SUB_MODE_AUTO_*)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


@dataclass(frozen=True)
class Mode:
    """A (main, sub) PX4 mode; ``sub`` is 0 except for AUTO."""

    main: int
    sub: int = 0

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> Mode:
        """The mode a HEARTBEAT's or SET_MODE's ``custom_mode`` carries."""
        return cls((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)

    @property
    def custom_mode(self) -> int:
        return (self.main << 16) | (self.sub << 24)

    @property
    def name(self) -> str:
        """'OFFBOARD', 'AUTO.LOITER'; a number PX4 does not define reads 'MODE9' or 'AUTO.9'."""
        main = _name(MainMode, self.main, f"MODE{self.main}")
        if self.main != MainMode.AUTO:
            return main
        return f"{main}.{_name(AutoSubMode, self.sub, str(self.sub))}"


def _name(enum: type[IntEnum], value: int, unknown: str) -> str:
    try:
        return enum(value).name
    except ValueError:
        return unknown


STABILIZED = Mode(MainMode.STABILIZED)
OFFBOARD = Mode(MainMode.OFFBOARD)
LAND = Mode(MainMode.AUTO, AutoSubMode.LAND)
LOITER = Mode(MainMode.AUTO, AutoSubMode.LOITER)
