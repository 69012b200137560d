"""The tick and time fields stay exact after 10^7 physics steps (about 11.6 h at 240 Hz).

tetherkite.autopilot.clock.SimClock counts steps as an integer and derives time_boot_ms,
time_usec and TIMESYNC's nanoseconds by integer arithmetic; the firmware's MAVLink edge
(tetherkite.autopilot.vehicle) builds its time fields with it. Checked against exact rational
arithmetic (fractions.Fraction, round half to even), with a running float sum as the foil that
would drift.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from tetherkite.autopilot.clock import SimClock
from tetherkite.harness.simulator import Simulator
from tetherkite.sim.params import WorldParams

BIG = 10**7


def exact(steps: int, hz, per_second: int) -> int:
    return round(Fraction(steps * per_second) / Fraction(hz))  # round(): half to even


@pytest.mark.parametrize("hz", [240, 250, 400, 333.0])
def test_fields_exact_and_monotonic_around_ten_million_steps(hz):
    clock = SimClock(hz)
    clock.advance(BIG - 3000)
    last = (-1, -1, -1)
    for _ in range(6000):
        s = clock.steps
        fields = (clock.time_boot_ms, clock.time_usec, clock.time_ns)
        assert fields == tuple(exact(s, hz, u) for u in (10**3, 10**6, 10**9)), s
        assert all(a >= b for a, b in zip(fields, last, strict=True)), s  # monotonic
        assert clock.t == s * (1.0 / hz)  # World.t, bit for bit
        # the firmware holds t as a float: the step count is recovered exactly from it
        assert clock.steps_at(clock.t) == s
        assert clock.ms_at(clock.t) == fields[0] and clock.usec_at(clock.t) == fields[1]
        last = fields
        clock.advance()
    assert clock.steps == BIG + 3000


def test_at_ten_million_steps_values():
    clock = SimClock(240.0, BIG)
    assert clock.time_boot_ms == 41_666_667  # 10^10 / 240 = 41 666 666.67 ms
    assert clock.time_usec == 41_666_666_667
    assert clock.time_ns == 41_666_666_666_667
    # half a millisecond exactly (step 3: 12.5 ms) rounds half to even, whatever the float says
    assert SimClock(240.0, 3).time_boot_ms == 12 and SimClock(240.0, 9).time_boot_ms == 38


def test_a_running_float_sum_would_drift():
    """The foil: t += dt for 10^7 steps is tens of microseconds off, the step count is not."""
    dt = 1.0 / 240.0
    summed = float(np.cumsum(np.full(BIG, dt))[-1])  # sequential float additions
    clock = SimClock(240.0, BIG)
    drift_us = abs(round(summed * 1e6) - clock.time_usec)
    assert drift_us > 1, drift_us  # a running sum is off by more than a unit of time_usec
    assert clock.usec_at(BIG * dt) == exact(BIG, 240, 10**6)


def test_step_count_recovered_from_float_time_for_every_step():
    """All 10^7 + 1 step times at 240 Hz map back to their count (vectorised round(t * hz))."""
    steps = np.arange(BIG + 1, dtype=np.int64)
    t = steps * (1.0 / 240.0)
    assert np.array_equal(np.round(t * 240.0).astype(np.int64), steps)
    ms = (steps * 1000) // 240
    r = (steps * 1000) % 240
    ms += (2 * r > 240) | ((2 * r == 240) & (ms % 2 == 1))
    assert np.all(np.diff(ms) >= 0) and np.all(np.diff(ms) <= 5)


def test_firmware_time_fields_after_ten_million_steps():
    """The vehicle's SYSTEM_TIME and TIMESYNC reply, built at sim time 10^7 / 240 s."""
    sim = Simulator(WorldParams(), drone_ports=(14540, 0), rover_ports=(14541, 0))
    try:
        m = sim.drone_mavlink
        m.now = BIG * sim.dt
        msg = m.build("SYSTEM_TIME")
        assert msg.time_boot_ms == exact(BIG, 240, 1000)
        assert msg.time_unix_usec == m._unix_base_us + exact(BIG, 240, 10**6)
        # off the step grid (a lockstep tick time k / 50 s): the nearest ms all the same
        m.now = 8_333_333 / 50.0
        assert m.build("SYSTEM_TIME").time_boot_ms == 166_666_660
    finally:
        sim.close()
