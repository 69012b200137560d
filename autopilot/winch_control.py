"""The rover's winch controller: plain code on sim time, no protocol, no physics.

The winch pays out (+) or reels in (-) the tether at a line rate [m/s] that the physics world
clips to ``max_speed`` and slews at ``max_acceleration`` (``World.set_winch_rate``); this module
decides which rate to ask for, as the winch's own firmware would. One mode at a time
(:class:`WinchMode`):

- ``SCHEDULE`` (the boot mode when the scenario gives ``[[winch.schedule]]``): the target length
  is the schedule's piecewise-linear profile l*(t) through its waypoints (held before the first
  and after the last), averaged over a window of 2 h = 2 v_max / a_max centred on t, followed
  with that average's slope as feed-forward. The average rounds each corner of the profile into
  a parabola whose acceleration is the slope change over 2 h, at most a_max for slopes within
  +-v_max: the drum can follow it exactly, where a sharp corner would make it overshoot by
  v^2 / (2 a_max) (4.5 cm at 0.3 m/s);
- ``LENGTH`` (MAV_CMD_DO_WINCH, WINCH_RELATIVE_LENGTH_CONTROL): go to a fixed target length;
- ``RATE`` (WINCH_RATE_CONTROL): hold a commanded line rate until the length reaches
  ``min_length`` or ``max_length``, where the drum stops (the winch's end stops);
- ``RELAXED`` (WINCH_RELAXED): the motor freewheels (``World.set_winch_relaxed``);
- ``HOLD``: rate 0 (no schedule; after a rate command stopped at a limit; after the tether broke).

Length law (:func:`approach_rate`): the fastest approach that can still stop in time,
v = sign(e) min(v_max, sqrt(2 a_max |e|), k_l |e|), with e the length error, a_max the drum's
acceleration limit and a linear final approach of gain ``LENGTH_GAIN`` (the square root's slope
is infinite at e = 0, which would chatter). The firmware slews its own command by a_max per
step too, so what it asks is what the drum can do; the world's own slew then changes nothing.
A command from MAVLink takes control from the schedule for good (as a pilot's input ends an
automatic sequence); checks of a command against the limits are :meth:`WinchControl.check`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

#: 1/s: gain of the final, linear approach to a target length (time constant 0.25 s)
LENGTH_GAIN = 4.0
#: m: the length counts as "at a limit" within this (the drum stops on the limit itself)
LIMIT_TOLERANCE = 1e-3


class WinchMode(IntEnum):
    HOLD = 0
    SCHEDULE = 1
    LENGTH = 2
    RATE = 3
    RELAXED = 4


@dataclass(frozen=True)
class WinchLimits:
    """The drum's limits: line length [m], line speed [m/s], line acceleration [m/s^2]."""

    min_length: float
    max_length: float
    max_speed: float
    max_acceleration: float

    @classmethod
    def of(cls, winch) -> WinchLimits:
        """From a ``WinchParams`` (``tetherkite.sim.params``) or anything with those fields."""
        return cls(
            float(winch.min_length),
            float(winch.max_length),
            float(winch.max_speed),
            float(winch.max_acceleration),
        )


@dataclass(frozen=True)
class Schedule:
    """A length profile: waypoint times [s, sim time, increasing] and lengths [m]."""

    times: tuple[float, ...]
    lengths: tuple[float, ...]
    #: integral of l* from times[0] to each waypoint [m s]
    areas: tuple[float, ...] = ()

    @classmethod
    def of(cls, waypoints) -> Schedule | None:
        """From ``WinchWaypoint``s (``t``, ``length``); None when there are none."""
        pts = sorted((float(w.t), float(w.length)) for w in waypoints)
        if not pts:
            return None
        areas = [0.0]
        for (t0, l0), (t1, l1) in zip(pts, pts[1:], strict=False):
            areas.append(areas[-1] + 0.5 * (l0 + l1) * (t1 - t0))
        return cls(tuple(p[0] for p in pts), tuple(p[1] for p in pts), tuple(areas))

    def integral(self, t: float) -> float:
        """The integral of l* from times[0] to ``t`` [m s] (negative before times[0])."""
        ts, ls = self.times, self.lengths
        if t <= ts[0]:
            return (t - ts[0]) * ls[0]
        if t >= ts[-1]:
            return self.areas[-1] + (t - ts[-1]) * ls[-1]
        i = 1
        while ts[i] < t:
            i += 1
        here = self.at(t)[0]
        return self.areas[i - 1] + 0.5 * (ls[i - 1] + here) * (t - ts[i - 1])

    def smoothed(self, t: float, h: float) -> tuple[float, float]:
        """(target, slope): the mean of l* over [t - h, t + h] and its time derivative."""
        if h <= 0.0:
            return self.at(t)
        target = (self.integral(t + h) - self.integral(t - h)) / (2.0 * h)
        slope = (self.at(t + h)[0] - self.at(t - h)[0]) / (2.0 * h)
        return target, slope

    def at(self, t: float) -> tuple[float, float]:
        """(l*(t), dl*/dt): linear between waypoints, held outside them."""
        ts, ls = self.times, self.lengths
        if t <= ts[0]:
            return ls[0], 0.0
        if t >= ts[-1]:
            return ls[-1], 0.0
        i = 1
        while ts[i] < t:
            i += 1
        span = ts[i] - ts[i - 1]
        slope = (ls[i] - ls[i - 1]) / span if span > 0 else 0.0
        return ls[i - 1] + slope * (t - ts[i - 1]), slope


def approach_rate(error: float, limits: WinchLimits, feed_forward: float = 0.0) -> float:
    """Line rate [m/s] towards a target ``error`` = target - length [m] away (+ pays out):
    feed_forward + sign(e) min(sqrt(2 a_max |e|), k_l |e|), clipped to +-v_max."""
    e = abs(error)
    v = min(math.sqrt(2.0 * limits.max_acceleration * e), LENGTH_GAIN * e)
    rate = feed_forward + math.copysign(v, error)
    return max(-limits.max_speed, min(limits.max_speed, rate))


def slew(rate: float, previous: float, max_acceleration: float, dt: float) -> float:
    """``rate`` moved from ``previous`` by at most a_max dt."""
    step = max_acceleration * dt
    return max(previous - step, min(previous + step, rate))


class WinchControl:
    """Mode, targets and the line-rate command of one winch (``limits``, ``schedule``).

    Typed state for the edge: ``mode``, ``rate`` (the last command, m/s, + pays out),
    ``relaxed``, ``target`` (the target length in LENGTH / SCHEDULE, m) and ``speed_cap``
    (LENGTH's speed limit, m/s), ``commanded_rate`` (RATE), ``at_limit`` ("min", "max" or ""
    when a rate was stopped at a limit)."""

    def __init__(self, limits: WinchLimits, schedule: Schedule | None = None):
        self.limits = limits
        self.schedule = schedule
        self.mode = WinchMode.SCHEDULE if schedule is not None else WinchMode.HOLD
        self.rate = 0.0
        self.relaxed = False
        self.target = math.nan
        self.commanded_rate = 0.0
        self.at_limit = ""
        self.speed_cap = limits.max_speed

    # -- commands (checked first by check()) ----------------------------------------------
    def check(self, length: float, action: WinchMode, value: float) -> str:
        """Why a command cannot be done ("" when it can): ``value`` is the relative length [m]
        of LENGTH or the rate [m/s] of RATE, at the present ``length``.

        A relative length whose end lies outside [min_length, max_length] is refused; so is a
        rate faster than max_speed, and a rate pointing past a limit the line already is at.
        A rate within the limits runs until the line reaches one, then stops there."""
        lim = self.limits
        if not math.isfinite(value):
            return f"Winch: {'length' if action == WinchMode.LENGTH else 'rate'} not a number"
        if action == WinchMode.LENGTH:
            end = length + value
            if end < lim.min_length - LIMIT_TOLERANCE:
                return f"Winch: {end:.2f} m below min length {lim.min_length:g} m"
            if end > lim.max_length + LIMIT_TOLERANCE:
                return f"Winch: {end:.2f} m above max length {lim.max_length:g} m"
        elif action == WinchMode.RATE:
            if abs(value) > lim.max_speed + 1e-9:
                return f"Winch: rate {value:g} m/s above max speed {lim.max_speed:g} m/s"
            if value > 0 and length >= lim.max_length - LIMIT_TOLERANCE:
                return f"Winch: at max length {lim.max_length:g} m"
            if value < 0 and length <= lim.min_length + LIMIT_TOLERANCE:
                return f"Winch: at min length {lim.min_length:g} m"
        return ""

    def relax(self) -> None:
        self.mode, self.relaxed, self.at_limit = WinchMode.RELAXED, True, ""

    def go_to(self, target: float, speed: float = 0.0) -> None:
        """LENGTH: a target length [m], clipped to the limits, at up to ``speed`` [m/s]
        (0 or more than max_speed: max_speed)."""
        lim = self.limits
        self.mode, self.relaxed, self.at_limit = WinchMode.LENGTH, False, ""
        self.target = max(lim.min_length, min(lim.max_length, float(target)))
        ok = math.isfinite(speed) and 0.0 < speed < lim.max_speed
        self.speed_cap = float(speed) if ok else lim.max_speed

    def run_at(self, rate: float) -> None:
        """RATE: a line rate [m/s] (+ pays out), clipped to max_speed."""
        v = self.limits.max_speed
        self.mode, self.relaxed, self.at_limit = WinchMode.RATE, False, ""
        self.commanded_rate = max(-v, min(v, float(rate)))

    def hold(self) -> None:
        self.mode, self.relaxed = WinchMode.HOLD, False

    # -- the law (per physics step) ---------------------------------------------------------
    def update(self, t: float, length: float, dt: float) -> float:
        """The line rate [m/s] to command for the next ``dt`` at sim time ``t``, ``length``."""
        lim = self.limits
        mode = self.mode
        if mode == WinchMode.RELAXED:
            self.rate = 0.0
            return 0.0
        if mode == WinchMode.SCHEDULE:
            self.target, ff = self.schedule.smoothed(t, lim.max_speed / lim.max_acceleration)
            want = approach_rate(self.target - length, lim, ff)
        elif mode == WinchMode.LENGTH:
            cap = self.speed_cap
            want = max(-cap, min(cap, approach_rate(self.target - length, lim)))
        elif mode == WinchMode.RATE:
            want = self.commanded_rate
            # end stops: brake so as to stop on the limit, then hold there
            if want > 0:
                room = lim.max_length - length
                want = min(want, approach_rate(room, lim))
                if room <= LIMIT_TOLERANCE and abs(self.rate) < 1e-3:
                    self.at_limit, self.mode = "max", WinchMode.HOLD
            elif want < 0:
                room = length - lim.min_length
                want = max(want, -approach_rate(room, lim))
                if room <= LIMIT_TOLERANCE and abs(self.rate) < 1e-3:
                    self.at_limit, self.mode = "min", WinchMode.HOLD
        else:
            want = 0.0
        self.rate = slew(want, self.rate, lim.max_acceleration, dt)
        return self.rate
