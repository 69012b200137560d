"""One scenario's simulator and ground client in this one process, over MAVLink in memory.

``tetherkite run --transport memory`` (the default of ``run``, ``check`` and sweeps): the same
:class:`tetherkite.harness.simulator.Simulator` and
:class:`tetherkite.mission.offboard.OffboardMission` that ``tetherkite sim --lockstep`` and
``tetherkite mission --lockstep`` run as two processes, joined by a
:class:`tetherkite.common.transport.MemoryNetwork` instead of loopback UDP. Every byte is the same
MAVLink 2 frame (batched into the same datagrams) through the same endpoint, parser and handlers;
only the kernel, the two processes' wake-ups and the ``select`` calls go.

One thread runs the simulator's lockstep schedule (tetherkite.harness.lockstep, the one the
simulator process runs over UDP) and gives the client its turn each time a tick's telemetry has
left: the client folds it in and runs tick k (commands, then one setpoint per vehicle); the
schedule then reads them and steps on. Nothing waits: a vehicle whose tick setpoint is missing
after the client's turn (a client stopped by ``faults.mission_stop_at``) is timed out at once,
where over UDP the simulator waits ``lockstep_timeout`` wall seconds first. Pipelined lockstep
(``[rates] client_latency_ticks = 1``) keeps its order too, so the run is the one two processes
fly (the same truth.npz, log.csv, explain.jsonl), only not faster: in one thread nothing
overlaps. The run folder gets the files the two processes write: truth.npz, log.csv,
explain.jsonl, telemetry.tlog, sim.stderr.txt and mission.stderr.txt.

The ground client still reads its own tables of the scenario file
(:func:`tetherkite.mission.scenario_reader.load_mission_config`), as ``tetherkite mission`` does;
``tetherkite mission`` itself stays a process free of simulator code.
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tetherkite.common.transport import MemoryNetwork

# The client's addresses on the memory network: PX4 SITL's offboard ports, as over UDP
DRONE_PORT, ROVER_PORT = 14540, 14541
PROGRESS_EVERY_S = 0.5  # wall seconds between progress reports


class RunFailed(RuntimeError):
    """A run that could not finish (timed out)."""


def run_in_process(
    scenario,
    run_dir: Path,
    *,
    on_progress: Callable[[float, float], None] | None = None,
    timeout: float | None = None,
) -> dict[str, Any]:
    """Fly ``scenario`` (its file already at ``run_dir``/scenario.toml) into ``run_dir``.

    Returns what :func:`tetherkite.app.run.command.run_processes` returns: ``sim_rc`` and
    ``mission_rc`` (0, or 1 when that side raised: its traceback is in its stderr file),
    ``wall_s``; and ``lockstep_timeouts``. ``on_progress(t, rtf)`` is called about twice a
    second of wall time; past ``timeout`` wall seconds :class:`RunFailed` is raised."""
    from tetherkite.harness.simulator import Simulator
    from tetherkite.mission.offboard import OffboardMission
    from tetherkite.mission.scenario_reader import load_mission_config

    run_dir = Path(run_dir)
    timeout = timeout if timeout is not None else 120.0 + 20.0 * scenario.duration
    started = time.perf_counter()
    network = MemoryNetwork()
    cfg = load_mission_config(run_dir / "scenario.toml")  # the client's own reading, as over UDP
    link = cfg.link.model_copy(
        update={"drone": f"udpin:127.0.0.1:{DRONE_PORT}", "rover": f"udpin:127.0.0.1:{ROVER_PORT}"}
    )
    cfg = cfg.model_copy(update={"link": link})
    sim_rc = mission_rc = 0
    with contextlib.ExitStack() as stack:
        mission_log = stack.enter_context(open(run_dir / "mission.stderr.txt", "w"))
        sim_log = stack.enter_context(open(run_dir / "sim.stderr.txt", "w"))
        # the client first: it holds the addresses the simulator sends to
        mission = OffboardMission(cfg, lockstep=True, log_dir=run_dir, network=network)
        sim = Simulator(
            scenario.world,
            scenario.autopilot,
            control_hz=scenario.rates.control_hz,
            lockstep=True,
            drone_ports=(DRONE_PORT, 0),
            rover_ports=(ROVER_PORT, 0),
            record_truth=True,
            origin=scenario.origin,
            network=network,
        )
        client: OffboardMission | None = mission

        def client_failed() -> None:
            nonlocal mission_rc
            mission_rc = 1
            mission_log.write(traceback.format_exc())
            stop_client()

        def stop_client() -> None:
            nonlocal client
            if client is not None:
                with contextlib.redirect_stderr(mission_log):
                    client.close()
                client = None

        schedule = sim.schedule
        wall0 = last = time.monotonic()
        try:
            try:
                # the client's turn as each tick leaves; what it did not send is timed out
                for _ in schedule.ticks(float(scenario.duration), wait=schedule.settle):
                    if client is not None:
                        try:
                            client.vehicles.pump(0.0)
                            client.lockstep_tick()
                            if client.phase == "done":
                                stop_client()  # its links close, as a client process exits
                        except Exception:  # noqa: BLE001 - a dead client: the sim flies on
                            client_failed()
                    now = time.monotonic()
                    if now - last >= PROGRESS_EVERY_S:
                        last = now
                        if on_progress is not None:
                            on_progress(sim.t, sim.t / max(now - wall0, 1e-9))
                        if time.perf_counter() - started > timeout:
                            raise RunFailed(f"timed out after {timeout:.0f} s of wall time")
            except (KeyboardInterrupt, RunFailed):
                raise
            except Exception:  # noqa: BLE001 - reported as the sim's exit code, as a process's
                sim_rc = 1
                sim_log.write(traceback.format_exc())
        finally:
            stop_client()
            sim_log.write(
                f"sim: stopped at t={sim.t:.3f} s, lockstep timeouts {sim.lockstep_timeouts}, "
                f"invalid setpoints {sum(m.invalid_setpoints for m in sim.mavlink)}\n"
            )
            try:
                sim.truth.save(run_dir / "truth.npz")
            except Exception:  # noqa: BLE001 - no truth: the sim failed
                sim_rc = 1
                sim_log.write(traceback.format_exc())
            finally:
                try:
                    sim.close()
                except Exception:  # noqa: BLE001 - as a process's exit code says it
                    sim_rc = 1
                    sim_log.write(traceback.format_exc())
    return {
        "sim_rc": sim_rc,
        "mission_rc": mission_rc,
        "wall_s": time.perf_counter() - started,
        "lockstep_timeouts": sim.lockstep_timeouts,
    }
