"""`tetherkite sim`: the simulator process (physics and both vehicles' firmware) from a scenario.

    tetherkite sim [SCENARIO] [--lockstep] [--drone-ports 14540,14550] [--rover-ports ...]
                   [--bind ADDR] [--truth-out FILE] [--duration S] [--signing-key HEX]

The scenario is composed here, in the application layer (tetherkite.app.scenario), and handed to
tetherkite.harness.simulator.Simulator as the typed models each layer owns.

How long it runs: in real time until stopped (SIGINT / SIGTERM), whatever the scenario's
``duration``, as PX4 SITL does (a ground station must not see the vehicle vanish); ``--duration``
sets an end. In lockstep it ends at the scenario's ``duration`` (or ``--duration``): a lockstep
run is a batch run whose client flies that long. The ground truth is recorded only with
``--truth-out``: every control tick, streamed to a spool folder beside the file in chunks
(tetherkite.harness.truth), so memory stays flat however long it runs; truth.npz is written at
the end, atomically.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from tetherkite.app.scenario import MAX_DURATION_S, ScenarioError, load_scenario, scenario_path
from tetherkite.common import cli_options
from tetherkite.common.signing import parse_signing_key
from tetherkite.harness.simulator import Simulator


def build_parser() -> argparse.ArgumentParser:
    p = cli_options.parser(
        "tetherkite sim",
        "The simulator process (physics and both vehicles' firmware) from a scenario.",
    )
    p.add_argument("scenario", nargs="?", help="packaged scenario name or TOML file")
    p.add_argument("--lockstep", action="store_true", help="step only when setpoints arrive")
    for vehicle, default in (("drone", (14540, 14550)), ("rover", (14541, 14551))):
        p.add_argument(
            f"--{vehicle}-ports", type=cli_options.port_pair, default=default,
            help="OFFBOARD,GCS destination ports (GCS 0: none; default "
            f"{default[0]},{default[1]})",
        )  # fmt: skip
    p.add_argument(
        "--bind", type=cli_options.host, default="127.0.0.1",
        help="local address (loopback by default)",
    )  # fmt: skip
    p.add_argument(
        "--truth-out", type=cli_options.new_file,
        help="record the ground truth, write truth.npz here at the end",
    )  # fmt: skip
    p.add_argument(
        "--duration", type=cli_options.number(above=0.0, high=MAX_DURATION_S, unit="s"),
        help="sim seconds (default: real time runs until stopped, lockstep the scenario's)",
    )  # fmt: skip
    p.add_argument("--progress", action="store_true", help="print progress t=.. rtf=.. lines")
    p.add_argument(
        "--signing-key", type=cli_options.signing_key, help="MAVLink 2 signing key, 64 hex digits"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        path = scenario_path(args.scenario)
        scenario = load_scenario(path)
    except ScenarioError as err:
        print(f"tetherkite sim: {err}", file=sys.stderr)
        return 2
    key = parse_signing_key(args.signing_key)
    if args.duration is not None:
        duration: float | None = args.duration
    else:
        duration = scenario.duration if args.lockstep else None  # None: until stopped
    sim = Simulator(
        scenario.world,
        scenario.autopilot,
        control_hz=scenario.rates.control_hz,
        lockstep=args.lockstep,
        drone_ports=args.drone_ports,
        rover_ports=args.rover_ports,
        bind=args.bind,
        signing_key=key,
        record_truth=bool(args.truth_out),
        origin=scenario.origin,
    )
    if sim.truth is not None:
        sim.truth.spool_beside(args.truth_out)  # streamed next to the target, not in memory
    stop = threading.Event()

    def _stop(signum, _frame):
        stop.set()

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    clock = "lockstep" if args.lockstep else "real time"
    for kind, links in sim.listening().items():
        for host, port, dest in links:
            print(f"{kind}: udp {host}:{port} -> 127.0.0.1:{dest}", flush=True)
    length = "until stopped" if duration is None else f"{duration:g} s"
    print(f"sim: {Path(str(path)).stem}, {clock}, {length}", flush=True)
    try:
        sim.run(duration, stop, progress=args.progress)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        print(
            f"sim: stopped at t={sim.t:.3f} s, lockstep timeouts {sim.lockstep_timeouts}, "
            f"invalid setpoints {sum(m.invalid_setpoints for m in sim.mavlink)}",
            flush=True,
        )
        if not args.lockstep:
            # the real-time clock's account: schedule jumps (far behind) and the lag at the end
            print(
                f"sim: real time: rebased {getattr(sim, 'realtime_rebases', 0)} times "
                f"({getattr(sim, 'realtime_rebased_s', 0.0):.3f} s skipped), "
                f"wall drift {1000.0 * getattr(sim, 'realtime_drift_s', 0.0):.3f} ms, "
                f"bad datagrams {sum(lk.bad_data for m in sim.mavlink for lk in m.links)}",
                flush=True,
            )
        if args.truth_out and sim.truth is not None:
            try:
                sim.truth.save(args.truth_out)
            finally:
                sim.truth.close()
            print(f"sim: truth written to {args.truth_out}", flush=True)
        sim.close()
    return 0
