"""The simulator process: the physics world plus both vehicles' firmware, on one of two clocks.

Real time (default): physics steps are paced to the wall clock; between steps the process waits
in ``select`` on every link, so a setpoint is read the moment it lands and used by the next
physics step (latency <= one step + the processing).

Lockstep: sim time advances one control tick at a time, as the client answers (the schedule,
its time-outs and its pipelined variant: tetherkite.harness.lockstep); commander timers run on
sim time, so the same seed gives the same run however fast the machine.
"""

from __future__ import annotations

import math
import select
import threading
import time

from tetherkite.autopilot.drone import DroneControl, DronePhysics
from tetherkite.autopilot.mavlink_drone import DroneMavlink
from tetherkite.autopilot.mavlink_rover import RoverMavlink
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.rover import RoverControl, RoverPhysics
from tetherkite.common.geodesy import GeodeticOrigin
from tetherkite.harness.lockstep import EPS, Lockstep, SocketWait
from tetherkite.harness.truth import TruthRecorder

# Real time: less far behind the wall clock [s] the steps due are caught up, farther the schedule
# is rebased (counted). A soak beside a CI run measured a 0.45 s stall of the whole process: with
# 0.25 s it cost the run 450 ms against the wall for good, caught up it costs ~0.1 s of CPU.
REALTIME_REBASE_S = 1.0


# Wheel speed limit of the drive [rad/s]: about 2 m/s on 33 mm wheels, above any speed the
# rover's laws ask for, so the motors' torque limit (in the sim) is what really bounds it.
MAX_WHEEL_SPEED = 60.0


def drone_physics(world_params) -> DronePhysics:
    """The airframe constants the firmware uses: the world's, URDF defaults where not set."""
    d = world_params.drone.resolved()
    return DronePhysics(
        mass=float(d["mass"]),
        k_f=float(d["k_f"]),
        max_rotor_speed=float(d["max_rotor_speed"]),
        gravity=float(world_params.gravity),
    )


def rover_physics(world_params) -> RoverPhysics:
    from tetherkite.sim.vehicles import rover_properties

    r = rover_properties()
    return RoverPhysics(float(r["wheel_radius"]), float(r["wheel_separation"]), MAX_WHEEL_SPEED)


class Simulator:
    """World + drone firmware (sysid 1) + rover firmware (sysid 2) + a clock.

    Each vehicle's firmware is its control side (``drone``, ``rover``: commander, control law,
    actuators) and its MAVLink edge (``drone_mavlink``, ``rover_mavlink``: links, telemetry,
    commands, parameters); ``vehicles`` and ``mavlink`` list them in that order.

    Built directly from WorldParams and AutopilotParams so tests and the benchmark need no
    scenario file. ``trace_setpoints`` records (setpoint time_boot_ms, wall time of the physics
    step that first used it) for the latency benchmark. ``origin`` is the geodetic point of
    the world's (0, 0, 0) (PX4 SITL's home by default), for both vehicles' global positions.
    ``network``: a :class:`tetherkite.common.transport.MemoryNetwork` puts every link in memory,
    for a driver in the same process (tetherkite.app.run.inprocess) that runs ``schedule``
    (:class:`tetherkite.harness.lockstep.Lockstep`) itself.
    """

    def __init__(
        self,
        world_params,
        autopilot_params: AutopilotParams | None = None,
        control_hz: float = 50.0,
        lockstep: bool = False,
        drone_ports=(14540, 14550),
        rover_ports=(14541, 14551),
        bind: str = "127.0.0.1",
        signing_key: bytes | None = None,
        record_truth: bool = True,
        trace_setpoints: bool = False,
        origin: GeodeticOrigin | None = None,
        network=None,
    ):
        from tetherkite.sim.world import World

        if not control_hz > 0:
            raise ValueError(f"control_hz: expected a positive rate, got {control_hz}")
        self.params = autopilot_params or AutopilotParams()
        self.control_hz = float(control_hz)
        self.lockstep = bool(lockstep)
        # 1: pipelined lockstep (the module's docstring); read once, a PARAM_SET cannot change it
        self.client_latency_ticks = int(self.params.client_latency_ticks)
        self.world = World(world_params)
        self.dt = 1.0 / float(world_params.physics_hz)
        base = 0.0 if lockstep else None
        self.drone = DroneControl(drone_physics(world_params), self.params)
        self.rover = RoverControl(rover_physics(world_params), self.params, world_params.winch)
        self.vehicles = (self.drone, self.rover)
        # both vehicles' positions are LOCAL_NED about one geodetic origin ([world] origin)
        self.origin = origin or GeodeticOrigin()
        edge = dict(
            bind=bind,
            signing_key=signing_key,
            unix_time_base=base,
            lockstep_markers=self.lockstep,
            origin=self.origin,
            network=network,
            physics_hz=float(world_params.physics_hz),
        )
        self.drone_mavlink = DroneMavlink(self.drone, drone_ports, **edge)
        self.rover_mavlink = RoverMavlink(self.rover, rover_ports, **edge)
        self.mavlink = (self.drone_mavlink, self.rover_mavlink)
        self.truth = TruthRecorder() if record_truth else None
        self.tick = 0
        self.schedule = Lockstep(self)
        self.steps = 0
        self.trace: list[tuple[int, float]] | None = [] if trace_setpoints else None
        self._traced_sp = None
        state = self.world.state()
        for v in self.vehicles:
            v.observe(state)
        #: the world after the last physics step (a WorldState)
        self.state = state
        #: the sockets to wait on (none on a memory network: its driver never waits)
        self.sockets = [lk.sock for m in self.mavlink for lk in m.links if lk.sock is not None]

    # -- addresses ----------------------------------------------------------------------
    def listening(self) -> dict[str, list[tuple[str, int, int]]]:
        """vehicle -> [(local host, local port, destination port)] per link."""
        return {
            m.control.kind: [(*lk.local_address, lk.dest[1]) for lk in m.links]
            for m in self.mavlink
        }

    @property
    def t(self) -> float:
        return float(self.world.t)

    @property
    def lockstep_timeouts(self) -> int:
        """Ticks whose setpoints timed out (tetherkite.harness.lockstep)."""
        return self.schedule.timeouts

    # -- one physics step -----------------------------------------------------------------
    def poll(self, ready=None) -> int:
        """Handle what waits on the links (only the sockets in ``ready``, when given)."""
        now = self.t
        return sum(m.poll(now, ready) for m in self.mavlink)

    def physics_step(self) -> None:
        now = self.t
        for v in self.vehicles:
            v.update(now)
        rotors = self.drone.control(self.dt)
        if self.trace is not None and self.drone.setpoint is not self._traced_sp:
            self._traced_sp = self.drone.setpoint
            if self._traced_sp is not None and self.drone.commander.armed:
                self.trace.append((self._traced_sp.time_boot_ms, time.monotonic()))
        world = self.world
        world.set_rotor_speeds(rotors)
        left, right = self.rover.control(self.dt)
        world.set_rover_brake(self.rover.braking)  # what control() just decided
        world.set_wheel_speeds(float(left), float(right))
        self.rover.actuate_winch(world, self.dt)
        world.step()
        self.steps += 1
        state = world.state()
        self.state = state
        t = float(state.t)
        self.drone.observe(state)
        self.drone_mavlink.publish_due(t)
        self.rover.observe(state)
        self.rover_mavlink.publish_due(t)

    def _tick_time(self, k: int) -> float:
        return k / self.control_hz

    def _record_tick(self) -> None:
        if self.truth is not None:
            c = self.drone.commander
            self.truth.add(self.state, int(c.mode.main), c.armed)

    # -- clocks -------------------------------------------------------------------------
    def run(
        self,
        duration: float | None = None,
        stop: threading.Event | None = None,
        progress: bool = False,
    ) -> None:
        """Run until ``duration`` of sim time (None = until ``stop`` is set)."""
        stop = stop or threading.Event()
        end = math.inf if duration is None else float(duration)
        if self.lockstep:
            self._run_lockstep(end, stop, progress)
        else:
            self._run_realtime(end, stop, progress)

    def _progress(self, wall0: float, t0: float, last: list[float]) -> None:
        now = time.monotonic()
        if now - last[0] >= 0.5:
            rtf = (self.t - t0) / max(now - wall0, 1e-9)
            print(f"progress t={self.t:.2f} rtf={rtf:.2f}", flush=True)
            last[0] = now

    def _run_realtime(self, end: float, stop: threading.Event, progress: bool) -> None:
        """Physics paced to the wall clock: step n of the run is due at ``wall0 + n * dt``, n an
        integer (a product, not a running sum: no float error builds up over hours).

        Behind by up to REALTIME_REBASE_S (the process descheduled for a while) the steps due run
        back to back, the links read between them, until the schedule is met again: the physics
        stays locked to the wall clock. Farther behind (a machine that cannot keep up, a suspend)
        the schedule is moved to now instead; each such jump is counted in ``realtime_rebases``
        and its wall time summed in ``realtime_rebased_s``, so a run that lost time says so.
        ``realtime_drift_s``: wall time minus sim time run, at the end."""
        wall0, t0 = time.monotonic(), self.t
        start, last = wall0, [wall0]
        n = 0
        self.realtime_rebases = 0
        self.realtime_rebased_s = 0.0
        self.realtime_drift_s = 0.0
        while not stop.is_set() and self.t < end - EPS:
            deadline = wall0 + n * self.dt
            while True:
                wait = deadline - time.monotonic()
                if wait <= 0:
                    break
                ready, _, _ = select.select(self.sockets, [], [], wait)
                if ready:
                    self.poll()
            self.poll()
            k_before = int(math.floor(self.t * self.control_hz + EPS))
            self.physics_step()
            n += 1
            if int(math.floor(self.t * self.control_hz + EPS)) > k_before:
                self._record_tick()
            lag = time.monotonic() - (wall0 + n * self.dt)
            if lag > REALTIME_REBASE_S:
                # far behind: rebase (counted) instead of bursting steps to catch up
                self.realtime_rebases += 1
                self.realtime_rebased_s += lag
                wall0, n = time.monotonic(), 0
            if progress:
                self._progress(start, t0, last)  # rtf over the whole run, rebases and all
        self.realtime_drift_s = time.monotonic() - start - (self.t - t0)

    # -- lockstep: the parts tetherkite.harness.lockstep's schedule orders ------------------
    def start_lockstep(self) -> None:
        """What the vehicles say before tick 0: every stream due at t = 0."""
        for m in self.mavlink:
            m.publish_due(self.t)

    def advance_tick(self) -> int:
        """Step physics to tick ``self.tick``'s time t_k, send that tick's telemetry with the
        markers last, record the truth; returns the tick's time_boot_ms."""
        self._step_to_tick()
        tick_ms = self.send_tick()
        self._record_tick()  # the client computes meanwhile, in its own process
        return tick_ms

    def step_ahead(self) -> None:
        """Pipelined lockstep: on to tick k+1, step [t_k, t_k+1] with the setpoints in force and
        record its truth, holding its telemetry (:meth:`send_tick`, once tick k's setpoints are
        read). Recorded before those are read, as :meth:`advance_tick` records before the wait:
        a command among them may change the mode the truth notes."""
        self.tick += 1
        self._step_to_tick()
        self._record_tick()

    def send_tick(self) -> int:
        """Send tick ``self.tick``'s batch, each vehicle's marker last; returns its
        time_boot_ms."""
        t_k = self._tick_time(self.tick)
        for m in self.mavlink:
            m.tick_marker(t_k)
            m.flush()
        return int(round(1000.0 * t_k))

    def _step_to_tick(self) -> None:
        """Open tick ``self.tick``'s batch and step physics to its time t_k."""
        t_k = self._tick_time(self.tick)
        for m in self.mavlink:
            m.begin_batch()  # the tick's telemetry leaves in one go, marker last
        while self.t < t_k - EPS:
            self.physics_step()

    def _run_lockstep(self, end: float, stop: threading.Event, progress: bool) -> None:
        wall0, t0 = time.monotonic(), self.t
        last = [wall0]
        for _ in self.schedule.ticks(end, SocketWait(self.schedule, stop), stop):
            if progress:
                self._progress(wall0, t0, last)

    def close(self) -> None:
        """The links, the world and the truth recorder (what was not saved is gone)."""
        try:
            for m in self.mavlink:
                m.close()
            self.world.close()
        finally:
            if self.truth is not None:
                self.truth.close()
