"""The real Simulator under test with plain pymavlink probes on its ports, torn down in order.

A test builds what it needs through a :class:`SimRig` (the ``sim_rig`` fixture of
tests/conftest.py); after the test each running simulator is stopped and its thread joined, every
simulator is closed, and only then are the probes (and other clients) closed, so no simulator
sends to a closed port.
"""

from __future__ import annotations

import threading

from tests.helpers.probe import Probe
from tetherkite.harness.simulator import Simulator


class SimRig:
    """The simulators and probes of one test, each released by :meth:`close`."""

    def __init__(self) -> None:
        self._clients: list = []  # probes and other clients: anything with a close()
        self._sims: list[Simulator] = []
        self._threads: list[tuple[threading.Event, threading.Thread]] = []

    def probe(self, **kwargs) -> Probe:
        """A :class:`Probe` on a free loopback port (``signing_key=`` to sign what it sends)."""
        return self.client(Probe(**kwargs))

    def client(self, client):
        """``client`` (anything with a ``close()``: a pymavlink connection, a socket) closed
        with the probes, after the simulators."""
        self._clients.append(client)
        return client

    def simulator(self, world_params, autopilot_params=None, **kwargs) -> Simulator:
        """A :class:`Simulator` built with these arguments, not running (stepped by hand)."""
        sim = Simulator(world_params, autopilot_params, **kwargs)
        self._sims.append(sim)
        return sim

    def with_probes(
        self, world_params, autopilot_params=None, *, signing_key=None, **kwargs
    ) -> tuple[Simulator, list[Probe]]:
        """A simulator whose four destinations are probes: the drone's offboard and
        ground-station ports, then the rover's; the probes sign with ``signing_key`` as the
        simulator does. Not running: :meth:`start` it for real time."""
        probes = [self.probe(signing_key=signing_key) for _ in range(4)]
        sim = self.simulator(
            world_params,
            autopilot_params,
            drone_ports=(probes[0].port, probes[1].port),
            rover_ports=(probes[2].port, probes[3].port),
            signing_key=signing_key,
            **kwargs,
        )
        return sim, probes

    def start(self, sim: Simulator) -> Simulator:
        """Run ``sim`` in real time in a daemon thread until the rig closes."""
        stop = threading.Event()
        thread = threading.Thread(target=sim.run, kwargs=dict(stop=stop), daemon=True)
        thread.start()
        self._threads.append((stop, thread))
        return sim

    def close(self) -> None:
        try:
            for stop, _ in self._threads:
                stop.set()
            for _, thread in self._threads:
                thread.join(5)
            for sim in self._sims:
                sim.close()
        finally:
            for c in self._clients:
                c.close()
