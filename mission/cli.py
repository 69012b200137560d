"""`tetherkite mission`: the ground-side offboard client as a process.

    tetherkite mission [SCENARIO] [--lockstep] [--drone URL] [--rover URL] [--log-dir DIR]
                       [--signing-key HEX]

Against PX4 SITL (which sends to 14540 itself) the defaults need no options:
`tetherkite mission scenarios/paper-fuzzy.toml`.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from tetherkite.common import cli_options


def _parser() -> argparse.ArgumentParser:
    p = cli_options.parser(
        "tetherkite mission", "Fly the tethered drone from the ground over MAVLink (PX4 offboard)."
    )
    p.add_argument("scenario", nargs="?", help="scenario name or TOML file (default paper-fuzzy)")
    p.add_argument("--lockstep", action="store_true", help="answer the simulator's tick markers")
    p.add_argument(
        "--drone", type=cli_options.link_url, help="drone link, default udpin:127.0.0.1:14540"
    )
    p.add_argument(
        "--rover", type=cli_options.link_url, help="rover link, default udpin:127.0.0.1:14541"
    )
    p.add_argument(
        "--log-dir", type=cli_options.path,
        help="write telemetry.tlog, log.csv, explain.jsonl here",
    )  # fmt: skip
    p.add_argument(
        "--signing-key", type=cli_options.signing_key,
        help="MAVLink 2 signing secret, 64 hex characters",
    )  # fmt: skip
    p.add_argument(
        "--list-modules",
        type=cli_options.new_file,
        metavar="FILE",
        help="debug: once both vehicles are heard, write the loaded Python modules to FILE",
    )
    return p


def _write_modules(path: Path) -> None:
    """Every module this process has loaded, one per line (written whole, then renamed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text("".join(f"{name}\n" for name in sorted(sys.modules)), encoding="utf-8")
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    # Imported here so `--help` answers at once; none of these loads simulator code.
    from tetherkite.common.config_errors import ScenarioError
    from tetherkite.common.endpoint import LinkError
    from tetherkite.common.signing import SigningKeyError
    from tetherkite.mission.offboard import MissionError, OffboardMission
    from tetherkite.mission.scenario_reader import load_mission_config

    try:
        cfg = load_mission_config(args.scenario)
        link = cfg.link.model_copy(
            update={
                k: v
                for k, v in (
                    ("drone", args.drone),
                    ("rover", args.rover),
                    ("signing_key", args.signing_key),
                )
                if v is not None
            }
        )
        cfg = cfg.model_copy(update={"link": link})
        mission = OffboardMission(cfg, lockstep=args.lockstep, log_dir=args.log_dir)
    except (ScenarioError, LinkError, SigningKeyError) as exc:
        print(f"tetherkite mission: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"tetherkite mission: cannot open the links: {exc}", file=sys.stderr)
        return 2

    def _stop(signum, _frame):
        mission.stop(f"signal {signal.Signals(signum).name}")

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    print(
        f"tetherkite mission: drone {cfg.link.drone}, rover {cfg.link.rover}, "
        f"{'lockstep' if args.lockstep else 'real time'} at {cfg.control_hz:g} Hz",
        flush=True,
    )
    try:
        hook = None if args.list_modules is None else lambda: _write_modules(args.list_modules)
        return mission.run(on_connected=hook)
    except MissionError as exc:
        print(f"tetherkite mission: {exc}", file=sys.stderr)
        return 1
