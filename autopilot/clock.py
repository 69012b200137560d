"""Sim time as an integer count of physics steps, and the MAVLink time fields from it, exactly.

The world's time is ``t = steps * dt`` with ``dt = 1 / physics_hz`` (tetherkite.sim.world
``World.t``): never a running sum, so it does not drift. The time fields the firmware sends —
``time_boot_ms`` (ATTITUDE, LOCAL_POSITION_NED, SYSTEM_TIME, ...), ``time_usec`` and TIMESYNC's
nanoseconds — are that time in whole units, rounded to the nearest (half to even), computed here
from the step count by integer arithmetic: exact and monotonic however long the sim runs (a float
product is right too, except at an exact half unit, where its last bit decides; a running float
sum would drift).

:meth:`SimClock.ms_at` and friends take a time in seconds as the firmware holds it: a time on the
step grid (``steps * dt``) is mapped back to its step count (exactly: ``round(t * hz)``), any other
(the lockstep tick times ``k / control_hz``) is rounded as a float.
"""

from __future__ import annotations

from fractions import Fraction

MS, US, NS = 1_000, 1_000_000, 1_000_000_000


class SimClock:
    """``steps`` physics steps at ``physics_hz`` (a positive number; a float is taken exactly)."""

    def __init__(self, physics_hz: float, steps: int = 0):
        hz = Fraction(physics_hz)
        if not hz > 0:
            raise ValueError(f"physics_hz: expected a positive rate, got {physics_hz}")
        self.physics_hz = float(physics_hz)
        self.dt = 1.0 / self.physics_hz  # as World.dt: t below is World.t bit for bit
        self._num, self._den = hz.numerator, hz.denominator  # hz = num / den
        self.steps = int(steps)

    def advance(self, n: int = 1) -> None:
        self.steps += int(n)

    @property
    def t(self) -> float:
        """Sim time [s] as the world computes it: ``steps * dt``."""
        return self.steps * self.dt

    def _units(self, steps: int, per_second: int) -> int:
        """round(steps / hz * per_second), half to even, in integers only."""
        q, r = divmod(steps * per_second * self._den, self._num)
        twice = 2 * r
        if twice > self._num or (twice == self._num and q & 1):
            q += 1
        return q

    @property
    def time_boot_ms(self) -> int:
        return self._units(self.steps, MS)

    @property
    def time_usec(self) -> int:
        return self._units(self.steps, US)

    @property
    def time_ns(self) -> int:
        return self._units(self.steps, NS)

    # -- a time in seconds, as the firmware holds it ----------------------------------------
    def steps_at(self, t: float) -> int | None:
        """The step count whose time is exactly ``t``, None when ``t`` is off the step grid."""
        steps = round(t * self.physics_hz)
        return steps if steps * self.dt == t else None

    def _at(self, t: float, per_second: int) -> int:
        steps = self.steps_at(t)
        if steps is None:
            return int(round(t * per_second))
        return self._units(steps, per_second)

    def ms_at(self, t: float) -> int:
        """``time_boot_ms`` of sim time ``t`` [s]."""
        return self._at(t, MS)

    def usec_at(self, t: float) -> int:
        """``time_usec`` of sim time ``t`` [s]."""
        return self._at(t, US)

    def ns_at(self, t: float) -> int:
        """Nanoseconds of sim time ``t`` [s] (TIMESYNC)."""
        return self._at(t, NS)
