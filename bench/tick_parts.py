"""Where a control tick's CPU goes: paper-fuzzy flown in memory (``tetherkite run``'s path) with
a process-time counter around each entry point of the loop, nested parts subtracted from their
callers, as µs of CPU per 20 ms tick.

    python bench/tick_parts.py [SCENARIO]

The counters cost about half a microsecond a call (a few percent of the total). Prints the table,
then as its last line one JSON object: ``{"us_per_tick": {part: us, ...}, "total_us_per_tick":
...}``.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from tetherkite.app.run.inprocess import run_in_process
from tetherkite.app.scenario import load_scenario, scenario_path
from tetherkite.autopilot import mavlink_rover, vehicle
from tetherkite.harness import simulator
from tetherkite.mission import control_step, offboard, runlog, vehicles
from tetherkite.sim import world

spent: dict[str, float] = defaultdict(float)
_inner: list[float] = []


def _count(cls, name: str, part: str) -> None:
    """Replace ``cls.name`` by itself counted under ``part`` (its callees' parts excluded)."""
    f = getattr(cls, name)
    clock = time.process_time

    def counted(*args, **kwargs):
        t0 = clock()
        _inner.append(0.0)
        try:
            return f(*args, **kwargs)
        finally:
            dt = clock() - t0
            spent[part] += dt - _inner.pop()
            if _inner:
                _inner[-1] += dt

    setattr(cls, name, counted)


PARTS = [
    (world.World, "step", "physics: World.step (PyBullet, the tether's and rotors' Python)"),
    (world.World, "state", "physics: World.state (the per-step snapshot)"),
    (vehicle.MavlinkVehicle, "publish_due", "sim: telemetry building and packing"),
    (mavlink_rover.RoverMavlink, "publish_due", "sim: telemetry building and packing"),
    (simulator.Simulator, "physics_step", "sim: firmware (the rest of a physics step)"),
    (simulator.Simulator, "poll", "sim: setpoints received and parsed"),
    (simulator.Simulator, "send_tick", "sim: tick markers, datagrams flushed"),
    (simulator.Simulator, "_record_tick", "sim: truth recorder"),
    (vehicles.Vehicles, "pump", "client: telemetry received, parsed, folded in"),
    (control_step.ControlStep, "absorb", "client: Kalman filter"),
    (control_step.ControlStep, "step", "client: controllers (both fuzzy systems) and setpoints"),
    (runlog.RunLog, "write", "client: run log and explanations"),
    (offboard.OffboardMission, "tick", "client: the rest of its tick (sends, phases)"),
]


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "paper-fuzzy"
    for cls, attr, part in PARTS:
        _count(cls, attr, part)
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp)
        shutil.copy(scenario_path(name), run_dir / "scenario.toml")
        scenario = load_scenario(run_dir / "scenario.toml")
        t0 = time.process_time()
        info = run_in_process(scenario, run_dir)
        total = time.process_time() - t0
    if info["sim_rc"] or info["mission_rc"]:
        sys.exit(f"the run failed: {info}")
    ticks = round(scenario.duration * scenario.rates.control_hz)
    parts = {k: v / ticks * 1e6 for k, v in sorted(spent.items(), key=lambda kv: -kv[1])}
    parts["other: the lockstep loop, start, truth file, close"] = (
        (total - sum(spent.values())) / ticks * 1e6
    )
    print(f"{name}: {ticks} ticks, µs of CPU per tick")
    for part, us in parts.items():
        print(f"  {part:74s} {us:6.0f}")
    print(f"  {'total':74s} {total / ticks * 1e6:6.0f}")
    print(
        json.dumps(
            {
                "us_per_tick": {k: round(v, 1) for k, v in parts.items()},
                "total_us_per_tick": round(total / ticks * 1e6, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
