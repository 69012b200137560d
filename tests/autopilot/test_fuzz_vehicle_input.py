"""100,000 fuzzed inputs into the running simulator's MAVLink sockets (issue 7, "must show").

The simulator is driven in this process (`poll` + `physics_step`, no thread), so every datagram
sent is known to have been read before the next burst and the vehicles' state can be checked
directly. Inputs come from tests/common/test_fuzz_frames.py: a derandomised hypothesis campaign of
structure-aware frames, then a seeded numpy bulk (80 % structure-aware, 20 % random bytes).

Asserted: nothing escapes; the sim keeps stepping and sending heartbeats; without a valid order
neither vehicle arms, changes mode or parameters, or moves; memory is flat (tracemalloc, after a
warm-up); afterwards a PARAM_REQUEST_READ is answered and a real arm command works.
"""

from __future__ import annotations

import gc
import resource
import sys
import threading
import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from pymavlink.dialects.v20 import common as mavlink2

from tests.common.test_fuzz_frames import bulk_inputs, frames
from tests.helpers.probe import Probe
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.harness.simulator import Simulator

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

BURST = 200  # datagrams between reads: well inside a default 208 kB socket buffer
HYPOTHESIS_EXAMPLES = 1500
TOTAL = 100_000
SIGNED_TOTAL = 20_000
TRACED = 20_000  # tracemalloc triples the cost of a datagram: trace a part, not all
KEY = bytes(range(32))


class FuzzRig:
    """A Simulator with probes on all four destination ports, fed datagrams in bursts."""

    def __init__(self, sim_rig, signing_key: bytes | None = None):
        from tetherkite.sim.params import WorldParams

        self.probes = [sim_rig.probe() for _ in range(4)]
        p = self.probes
        self.sim = sim_rig.simulator(
            WorldParams(seed=7),
            AutopilotParams(),
            control_hz=50,
            drone_ports=(p[0].port, p[1].port),
            rover_ports=(p[2].port, p[3].port),
            signing_key=signing_key,
            record_truth=False,
        )
        self.links = [lk for m in self.sim.mavlink for lk in m.links]
        self.sent = 0
        self.heartbeats = [0] * 4
        self._pending: list[bytes] = []
        self._k = 0

    def feed(self, data: bytes) -> None:
        self._pending.append(data)
        if len(self._pending) >= BURST:
            self.flush()

    def flush(self) -> None:
        """Send the pending datagrams round-robin to the four links, from the probe that link
        talks to (so the links keep answering the probes), read them all, step physics."""
        for data in self._pending:
            i = self._k % 4
            self._k += 1
            self.probes[i].sock.sendto(data, self.links[i].local_address)
        self.sent += len(self._pending)
        self._pending.clear()
        for _ in range(1000):
            self.sim.poll()
            if self.read() >= self.sent:
                break
        assert self.read() == self.sent, "datagrams lost before the sim read them"
        for _ in range(2):
            self.sim.physics_step()
        self.listen()
        self.check()

    def check(self) -> None:
        """After every burst: nobody armed, no rotor turning, the rover where it was."""
        s = self.sim.state
        assert not any(v.commander.armed for v in self.sim.vehicles), f"armed at {self.sent}"
        assert s.rotor_speeds == (0.0, 0.0, 0.0, 0.0), f"rotors turn after {self.sent} inputs"
        assert np.linalg.norm(s.rover_pos[:2]) < 0.02, f"rover moved after {self.sent} inputs"

    def read(self) -> int:
        return sum(lk.datagrams for lk in self.links)

    def listen(self) -> None:
        """Count heartbeats reaching each probe (and keep their buffers from filling: a recv(0)
        returns about one datagram, the links send several per burst, so drain them)."""
        for i, probe in enumerate(self.probes):
            while got := probe.recv(0.0):
                for m in got:
                    if m.get_type() == "HEARTBEAT" and m.get_srcSystem() in (1, 2):
                        self.heartbeats[i] += 1


def _vehicle_state(sim: Simulator):
    s = sim.world.state()
    return {
        "armed": [v.commander.armed for v in sim.vehicles],
        "mode": [v.commander.mode for v in sim.vehicles],
        "params": [v.params for v in sim.vehicles],
        "drone_pos": np.asarray(s.drone_pos).copy(),
        "rover_pos": np.asarray(s.rover_pos).copy(),
        "rotors": np.asarray(s.rotor_speeds).copy(),
    }


def _assert_untouched(before, after):
    assert after["armed"] == [False, False], after["armed"]
    assert after["mode"] == before["mode"], (before["mode"], after["mode"])
    assert after["params"] == before["params"]
    assert np.all(after["rotors"] == 0.0)
    # the drone rests on the tether at its start; nothing commanded may move either vehicle
    assert np.linalg.norm(after["rover_pos"][:2] - before["rover_pos"][:2]) < 0.02
    assert np.linalg.norm(after["drone_pos"][:2] - before["drone_pos"][:2]) < 0.5


def _serve_valid_traffic(rig: FuzzRig, key: bytes | None):
    """After the fuzz: a parameter read is answered and a real arm command arms the drone."""
    sim = rig.sim
    client = Probe(signing_key=key)
    drone_link = sim.drone_mavlink.links[0]
    stop = threading.Event()
    th = threading.Thread(target=sim.run, kwargs=dict(stop=stop), daemon=True)
    th.start()
    try:
        # the client speaks first from a new address, as a restarted ground station would
        client.peer = drone_link.local_address
        client.send(mavlink2.MAVLink_param_request_read_message(1, 1, b"", 0))
        pv = client.wait("PARAM_VALUE", 3.0)
        assert pv is not None and pv.param_index == 0
        ack = client.command(1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
        assert sim.drone.commander.armed
    finally:
        stop.set()
        th.join(5)
        client.close()


def _peak_rss_kib() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform == "darwin" else float(peak)  # bytes on macOS


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signing-on"])
def test_fuzzed_inputs_change_nothing_and_valid_traffic_is_still_served(sim_rig, signed):
    key = KEY if signed else None
    # with signing on nothing is re-addressed: no unsigned frame may act, however well formed
    safe = not signed
    total, examples = (TOTAL, HYPOTHESIS_EXAMPLES) if not signed else (SIGNED_TOTAL, 500)
    rig = FuzzRig(sim_rig, signing_key=key)
    for _ in range(3):
        rig.sim.physics_step()
    before = _vehicle_state(rig.sim)
    t0 = time.perf_counter()

    @settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(frames(safe=safe))
    def structure_aware(data):
        rig.feed(data)

    structure_aware()
    rig.flush()
    t_hyp = time.perf_counter() - t0
    rng = np.random.default_rng(2026)
    bulk = total - rig.sent
    traced = min(TRACED, bulk // 2)
    untraced = bulk - traced
    warm = untraced // 5
    for part, n in (("warm-up", warm), ("bulk", untraced - warm), ("traced", traced)):
        if part == "bulk":
            gc.collect()
            rss0, objects0 = _peak_rss_kib(), len(gc.get_objects())
        if part == "traced":
            tracemalloc.start()
            gc.collect()  # live heap only: garbage awaiting collection is not a leak
            mem0, _ = tracemalloc.get_traced_memory()
        for data in bulk_inputs(rng, n, safe=safe):
            rig.feed(data)
        rig.flush()
    gc.collect()
    mem1, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1, objects1 = _peak_rss_kib(), len(gc.get_objects())
    elapsed = time.perf_counter() - t0
    after = _vehicle_state(rig.sim)
    bad = sum(lk.bad_data for lk in rig.links)
    rejected = sum(lk.rejected_unsigned for lk in rig.links)
    print(
        f"\nfuzz {'signed' if signed else 'unsigned'}: {rig.sent} inputs in {elapsed:.1f} s "
        f"(hypothesis {examples} in {t_hyp:.1f} s), sim t={rig.sim.t:.2f} s, "
        f"bad_data {bad}, rejected unsigned {rejected}, "
        f"invalid setpoints {sum(m.invalid_setpoints for m in rig.sim.mavlink)}, "
        f"heartbeats {rig.heartbeats}; over the last {untraced - warm + traced} inputs: "
        f"peak RSS {rss0 / 1024:.1f} -> {rss1 / 1024:.1f} MiB, gc objects {objects0} -> "
        f"{objects1}; traced heap growth over {traced}: {(mem1 - mem0) / 1024:.1f} KiB"
    )
    assert rig.sent >= total
    _assert_untouched(before, after)
    assert bad > 0.3 * rig.sent  # the mutations really reached the parser as bad data
    if signed:
        assert rejected > 0
    # the clock went on: 1 Hz heartbeats on every link during the sim time that passed
    expected = int(rig.sim.t) - 1
    assert min(rig.heartbeats) >= expected, rig.heartbeats
    _serve_valid_traffic(rig, key)
    # positive control: the comparison that found nothing changed sees the valid arm
    with pytest.raises(AssertionError, match=r"\[True, False\]"):
        _assert_untouched(before, _vehicle_state(rig.sim))
    assert objects1 - objects0 < 1000, (objects0, objects1)
    # flat: < 8 bytes of live Python heap per input while traced, no object build-up, and
    # the process's peak RSS grew by less than 4 MiB over the second part of the run
    assert mem1 - mem0 < 8 * traced, f"heap grew {(mem1 - mem0) / 1024:.0f} KiB"
    assert rss1 - rss0 < 4 * 1024, (rss0, rss1)
