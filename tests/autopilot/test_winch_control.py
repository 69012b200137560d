"""The winch's law without physics (tetherkite.autopilot.winch_control), and the ground client's
reading of the winch (tetherkite.mission: WINCH_STATUS in kg, the break, Eq. 4-8 at length l).

The firmware's rate never exceeds max_speed nor changes faster than max_acceleration, reaches a
target length without overshoot, follows a schedule's slope, stops a rate command at the length
limits and refuses what it cannot do with a reason naming the limit.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.winch_control import (
    Schedule,
    WinchControl,
    WinchLimits,
    WinchMode,
    approach_rate,
)
from tetherkite.mission.controllers import tether_equilibrium
from tetherkite.mission.vehicles import G0, MAV_WINCH_STATUS_ABANDON_LINE, WinchTelemetry

LIM = WinchLimits(min_length=2.0, max_length=8.0, max_speed=0.5, max_acceleration=1.0)
DT = 1.0 / 240.0


class Waypoint:
    def __init__(self, t, length):
        self.t, self.length = t, length


def _integrate(w: WinchControl, length: float, seconds: float, t0: float = 0.0):
    """Ideal drum: the length moves at the commanded rate. (times, lengths, rates)."""
    ts, ls, rs = [], [], []
    t = t0
    for _ in range(int(round(seconds / DT))):
        r = w.update(t, length, DT)
        length += r * DT
        t += DT
        ts.append(t)
        ls.append(length)
        rs.append(r)
    return ts, ls, rs


def _check_limits(rates):
    assert max(abs(r) for r in rates) <= LIM.max_speed + 1e-12
    steps = [abs(b - a) for a, b in zip([0.0, *rates], rates, strict=False)]
    assert max(steps) <= LIM.max_acceleration * DT + 1e-12


@pytest.mark.parametrize("target", [7.5, 2.5, 5.05])
def test_a_target_length_is_reached_within_the_limits_without_overshoot(target):
    w = WinchControl(LIM)
    w.go_to(target)
    _, lengths, rates = _integrate(w, 5.0, 15.0)
    _check_limits(rates)
    assert lengths[-1] == pytest.approx(target, abs=1e-4)
    lo, hi = min(5.0, target), max(5.0, target)
    assert lo - 1e-3 <= min(lengths) and max(lengths) <= hi + 1e-3  # no overshoot
    if abs(target - 5.0) > 1.0:
        assert max(abs(r) for r in rates) == pytest.approx(LIM.max_speed)  # used the speed


def test_the_approach_is_the_fastest_that_can_still_stop():
    # far: max speed; near: sqrt(2 a e) (stops exactly in e at a_max); very near: linear
    slow = WinchLimits(2.0, 8.0, 0.5, 0.2)  # a_max 0.2 m/s^2: sqrt(2 a e) from 2.5 cm to 62.5 cm
    assert approach_rate(3.0, slow) == slow.max_speed
    assert approach_rate(-0.3, slow) == pytest.approx(-math.sqrt(2 * 0.2 * 0.3))
    assert approach_rate(0.01, slow) == pytest.approx(0.04)
    assert approach_rate(0.0, slow) == 0.0
    assert approach_rate(0.05, slow, feed_forward=0.48) == slow.max_speed  # clipped


def test_a_schedule_is_followed_with_its_slope_as_feed_forward():
    sched = Schedule.of([Waypoint(10.0, 7.0), Waypoint(2.0, 4.0), Waypoint(15.0, 7.0)])
    assert sched.times == (2.0, 10.0, 15.0)  # sorted
    assert sched.at(0.0) == (4.0, 0.0) and sched.at(20.0) == (7.0, 0.0)
    assert sched.at(6.0) == pytest.approx((5.5, 3.0 / 8.0))
    w = WinchControl(LIM, sched)
    assert w.mode == WinchMode.SCHEDULE
    ts, lengths, rates = _integrate(w, 4.0, 16.0)
    _check_limits(rates)
    h = LIM.max_speed / LIM.max_acceleration  # the corners are rounded over +-h
    on_ramp = [
        abs(length - sched.at(t)[0])
        for t, length in zip(ts, lengths, strict=True)
        if 2 + h < t < 10 - h
    ]
    assert max(on_ramp) < 0.01  # the slope (0.375 m/s) is fed forward: no lag on the ramp
    assert max(lengths) <= 7.0 + 1e-3  # the corner at 10 s is rounded: no overshoot
    assert lengths[-1] == pytest.approx(7.0, abs=1e-3)
    assert Schedule.of([]) is None and WinchControl(LIM).mode == WinchMode.HOLD


def test_the_smoothed_schedule_is_the_profiles_moving_average_and_its_slope():
    sched = Schedule.of([Waypoint(5.0, 4.0), Waypoint(15.0, 7.0), Waypoint(20.0, 7.0)])
    for t in (4.0, 5.2, 9.0, 14.8, 15.0, 15.3, 30.0):
        grid = [t - 0.5 + i / 1000.0 for i in range(1001)]
        mean = sum(sched.at(x)[0] for x in grid) / len(grid)
        target, slope = sched.smoothed(t, 0.5)
        assert target == pytest.approx(mean, abs=1e-4), t
        d = 1e-4
        up, down = sched.smoothed(t + d, 0.5)[0], sched.smoothed(t - d, 0.5)[0]
        assert slope == pytest.approx((up - down) / (2 * d), abs=1e-6), t


def test_a_rate_runs_to_a_limit_and_stops_there():
    w = WinchControl(LIM)
    w.run_at(0.5)
    _, lengths, rates = _integrate(w, 7.0, 5.0)
    _check_limits(rates)
    assert max(lengths) <= LIM.max_length + 1e-3
    assert lengths[-1] == pytest.approx(LIM.max_length, abs=1e-3)
    assert w.mode == WinchMode.HOLD and w.at_limit == "max" and w.rate == 0.0
    w.run_at(-0.5)
    _, lengths, _ = _integrate(w, lengths[-1], 15.0)
    assert lengths[-1] == pytest.approx(LIM.min_length, abs=1e-3) and w.at_limit == "min"


@pytest.mark.parametrize(
    ("length", "action", "value", "words"),
    [
        (5.0, WinchMode.LENGTH, 3.5, "above max length 8"),
        (5.0, WinchMode.LENGTH, -3.5, "below min length 2"),
        (5.0, WinchMode.RATE, 0.6, "above max speed 0.5"),
        (8.0, WinchMode.RATE, 0.1, "at max length 8"),
        (2.0, WinchMode.RATE, -0.1, "at min length 2"),
        (5.0, WinchMode.RATE, math.nan, "not a number"),
    ],
)
def test_check_refuses_what_runs_past_a_limit_and_names_it(length, action, value, words):
    w = WinchControl(LIM)
    assert words in w.check(length, action, value)


@pytest.mark.parametrize(
    ("length", "action", "value"),
    [(5.0, WinchMode.LENGTH, 3.0), (5.0, WinchMode.LENGTH, -3.0), (8.0, WinchMode.RATE, -0.5),
     (2.0, WinchMode.RATE, 0.5), (5.0, WinchMode.RATE, 0.0)],
)  # fmt: skip
def test_check_accepts_what_stays_within_the_limits(length, action, value):
    assert WinchControl(LIM).check(length, action, value) == ""


def test_relaxed_commands_no_rate_and_a_command_ends_the_schedule():
    w = WinchControl(LIM, Schedule.of([Waypoint(0.0, 4.0), Waypoint(10.0, 8.0)]))
    w.relax()
    assert w.relaxed and w.update(5.0, 5.0, DT) == 0.0
    w.run_at(-0.2)
    assert not w.relaxed and w.mode == WinchMode.RATE
    _, _, rates = _integrate(w, 5.0, 1.0, t0=5.0)
    assert rates[-1] == pytest.approx(-0.2)  # not the schedule's +0.4 m/s


# -- the ground client's side -----------------------------------------------------------------


class _Msg:
    def __init__(self, kind, **fields):
        self._kind = kind
        self.__dict__.update(fields)

    def get_type(self):
        return self._kind


def _status(t, length, tension_kg, flags):
    return _Msg(
        "WINCH_STATUS", time_usec=int(t * 1e6), line_length=length, speed=0.1,
        tension=tension_kg, status=flags,
    )  # fmt: skip


def test_the_client_reads_winch_status_in_kg_and_sees_the_break():
    w = WinchTelemetry()
    w.handle(_status(1.0, 5.5, 0.5, mavlink2.MAV_WINCH_STATUS_HEALTHY), 1.0)
    assert (w.length, w.tension) == (5.5, pytest.approx(0.5 * G0)) and not w.parted
    w.handle(_status(0.9, 9.0, 0.0, 0), 1.0)  # older: dropped
    assert w.length == 5.5
    w.handle(_status(1.1, 5.5, 0.0, MAV_WINCH_STATUS_ABANDON_LINE), 1.1)
    assert w.parted and w.parted_at == pytest.approx(1.1)
    # without a winch (a rated tether only) the rover's STATUSTEXT says it
    w2 = WinchTelemetry()
    w2.handle(_Msg("STATUSTEXT", text="Lockstep: tick 20 ms timed out"), 2.0)
    assert not w2.parted
    w2.handle(_Msg("STATUSTEXT", text="Tether parted at the rover end at t=20.84 s"), 20.86)
    assert w2.parted and w2.parted_at == 20.86 and "rover end" in w2.parted_text


def test_the_equilibrium_geometry_follows_the_length_out():
    """Eq. 4-8 on a rope: K(l) = K_ref l_ref / l, reach l + T_eq / K(l) at alpha_eq."""
    a = math.radians(70.0)
    e5 = tether_equilibrium(5.0, 4.0, a, 20.0, 5.0)
    assert (e5.stiffness, e5.reach) == (20.0, pytest.approx(5.2))
    e7 = tether_equilibrium(7.0, 4.0, a, 20.0, 5.0)
    assert e7.stiffness == pytest.approx(100.0 / 7.0)
    assert e7.reach == pytest.approx(7.0 + 4.0 * 7.0 / 100.0)
    assert (e7.horizontal, e7.vertical) == pytest.approx(
        (e7.reach * math.cos(a), e7.reach * math.sin(a))
    )
    with pytest.raises(ValueError, match="positive"):
        tether_equilibrium(0.0, 4.0, a, 20.0, 5.0)
