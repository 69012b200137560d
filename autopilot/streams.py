"""Telemetry streams on sim time: which message is due when, changeable by SET_MESSAGE_INTERVAL.

Intervals are vehicle-wide (PX4 keeps them per link; one set is enough for two links that want
the same data). Due times are multiples of the interval on sim time, so a lockstep run emits the
same messages at the same ticks however fast the machine.
"""

from __future__ import annotations

import math


class StreamScheduler:
    """Message name -> interval [s]; ``due(now)`` yields the names to send now."""

    def __init__(self, defaults_hz: dict[str, float]):
        self.defaults = {name: (1.0 / hz if hz > 0 else None) for name, hz in defaults_hz.items()}
        self.interval: dict[str, float | None] = dict(self.defaults)
        self.next_due: dict[str, float] = dict.fromkeys(self.defaults, 0.0)
        # earliest due time of any stream: due() runs at the physics rate (240 Hz) and most
        # steps have nothing due (the fastest default stream is 50 Hz), so that is one compare
        self._earliest = 0.0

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
        self._earliest = min(self._earliest, now)

    def interval_us(self, name: str) -> int:
        """MESSAGE_INTERVAL's value: -1 when disabled."""
        iv = self.interval.get(name)
        return -1 if iv is None else int(round(iv * 1e6))

    def due(self, now: float) -> list[str]:
        eps = 1e-9
        if now + eps < self._earliest:
            return []
        out = []
        earliest = math.inf
        next_due = self.next_due
        for name, iv in self.interval.items():
            if iv is None:
                continue
            nd = next_due[name]
            if now + eps >= nd:
                out.append(name)
                # next multiple of the interval after now: a slow loop skips, it does not burst
                nd = next_due[name] = (math.floor((now + eps) / iv) + 1) * iv
            earliest = min(earliest, nd)
        self._earliest = earliest
        return out
