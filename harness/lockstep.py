"""The lockstep tick schedule (docs/interfaces.md, "Lockstep protocol"), one for both transports.

Control tick k has time t_k = k / R. The simulator steps physics until t >= t_k, sends every
telemetry message due and, last, each vehicle's tick marker (SYSTEM_TIME, time_boot_ms =
round(1000 t_k)); then it waits for both vehicles' tick-k setpoints (time_boot_ms = the tick's)
before it steps on. :meth:`Lockstep.ticks` is that order; what waiting means is the
transport's, a ``wait(tick_ms)`` handed in:

- over UDP (:class:`SocketWait`, the simulator process): ``select`` on the links until the
  setpoints are in or ``lockstep_timeout`` wall seconds have passed; before any client has
  answered, tick 0 is held and its telemetry re-sent every ``TICK0_RESEND_S``;
- in memory (tetherkite.app.run.inprocess): the client has had its turn when the wait comes, so
  nothing else can arrive; a missing setpoint is timed out at once.

A vehicle whose setpoint timed out is absent: not waited for again until it sends a setpoint
(any, even one for an earlier tick: a restarted client, or one catching up), so a client that
died costs one time-out, not one per tick.

Pipelined (``client_latency_ticks = 1``): once tick k has left, the simulator steps [t_k, t_k+1]
with the setpoints it has while the client computes tick k, then waits for tick k's setpoints
and sends tick k+1; tick k's setpoint acts from t_k+1. Tick 0 is the handshake of the
unpipelined protocol (waited for before any step), so tick 0's setpoint acts from t_0 to t_2.
"""

from __future__ import annotations

import select
import threading
import time
from collections.abc import Callable, Iterator

# Wall seconds between re-sends of tick 0's telemetry while no client has answered
TICK0_RESEND_S = 0.2
# Longest ``select`` of a wait [s]: how late a stop request is seen
POLL_S = 0.05
EPS = 1e-9


class Lockstep:
    """The lockstep schedule of one :class:`tetherkite.harness.simulator.Simulator`: its ticks,
    the vehicles (0 drone, 1 rover) still waited for, and the time-outs (``timeouts``)."""

    def __init__(self, sim):
        self.sim = sim
        self.timeouts = 0
        #: a vehicle's setpoint has matched its tick at least once (tick 0's handshake is over)
        self.answered = False
        # absent vehicles -> their last setpoint's time_boot_ms when they timed out
        self._absent: dict[int, int | None] = {}

    def ticks(
        self,
        end: float,
        wait: Callable[[int], None],
        stop: threading.Event | None = None,
    ) -> Iterator[int]:
        """Run the schedule up to sim time ``end`` (or until ``stop`` is set); yields each
        tick's time_boot_ms once its telemetry has left. ``wait(tick_ms)`` returns once the
        tick's setpoints are in or timed out (or ``stop`` is set)."""
        sim = self.sim
        stop = stop or threading.Event()
        pipelined = bool(sim.client_latency_ticks)
        sim.start_lockstep()
        tick_ms = sim.advance_tick()
        yield tick_ms
        if pipelined and sim.t < end - EPS:
            wait(tick_ms)  # tick 0: the handshake, as unpipelined
        while sim.t < end - EPS and not stop.is_set():
            if pipelined:
                sim.step_ahead()  # tick k+1's physics while the client computes tick k
                wait(tick_ms)
                if stop.is_set():
                    return
                tick_ms = sim.send_tick()
            else:
                wait(tick_ms)
                if stop.is_set():
                    return
                sim.tick += 1
                tick_ms = sim.advance_tick()
            yield tick_ms

    def waiting_for(self, tick_ms: int) -> set[int]:
        """The present vehicles still without their setpoint for ``tick_ms``. An absent one that
        has sent any setpoint since it timed out is present again, waited for from this tick on,
        which brings it back into step (waiting only for this tick's setpoint would leave a
        client one tick behind a simulator that no longer waits, for good)."""
        got = set()
        for i, m in enumerate(self.sim.mavlink):
            sp = m.last_setpoint_ms
            if sp == tick_ms:
                got.add(i)
                self.answered = True
            if i in self._absent and sp != self._absent[i]:
                del self._absent[i]
        return {0, 1} - got - self._absent.keys()

    def time_out(self, tick_ms: int, waiting: set[int]) -> None:
        """The vehicles in ``waiting`` sent no setpoint for ``tick_ms``: counted, told by a
        STATUSTEXT, and absent until they send one."""
        self.timeouts += 1
        for i in waiting:
            self._absent[i] = self.sim.mavlink[i].last_setpoint_ms
        for i in waiting:
            self.sim.mavlink[i].statustext(f"Lockstep: tick {tick_ms} ms timed out", 4)

    def settle(self, tick_ms: int) -> None:
        """Read what has arrived and time out the vehicles still missing (nothing else is
        coming: the in-memory client has had its turn)."""
        self.sim.poll()
        waiting = self.waiting_for(tick_ms)
        if waiting:
            self.time_out(tick_ms, waiting)


class SocketWait:
    """Waiting over UDP: ``select`` on the simulator's sockets until every present vehicle's
    tick setpoint is in, or ``lockstep_timeout`` wall seconds (then they are timed out), or
    ``stop`` is set. Only the sockets ``select`` reports readable are read."""

    def __init__(self, lockstep: Lockstep, stop: threading.Event):
        self.lockstep = lockstep
        self.stop = stop
        self.fds = lockstep.sim.sockets

    def __call__(self, tick_ms: int) -> None:
        ls, sim = self.lockstep, self.lockstep.sim
        timeout = sim.params.lockstep_timeout
        started = time.monotonic()
        resend = started + TICK0_RESEND_S
        ready = select.select(self.fds, [], [], 0.0)[0]
        while not self.stop.is_set():
            if ready:
                sim.poll(ready)
            waiting = ls.waiting_for(tick_ms)
            if not waiting:
                return
            now = time.monotonic()
            if not ls.answered:
                # nobody has spoken yet: hold tick 0 and keep announcing it
                if now >= resend:
                    self._announce()
                    resend = now + TICK0_RESEND_S
                ready = select.select(self.fds, [], [], max(0.0, min(resend - now, POLL_S)))[0]
                continue
            if now - started >= timeout:
                ls.time_out(tick_ms, waiting)
                return
            ready = select.select(self.fds, [], [], min(timeout - (now - started), POLL_S))[0]

    def _announce(self) -> None:
        """Tick 0's telemetry again, each vehicle's marker last."""
        for m in self.lockstep.sim.mavlink:
            for name in m.streamed:
                msg = m.build(name)
                if msg is not None and name != "SYSTEM_TIME":
                    m.send(msg)
            m.tick_marker(m.now)
