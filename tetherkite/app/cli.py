"""The `tetherkite` command: one sub-command per job, each owned by the module that does it.

Sub-commands are imported lazily so that `tetherkite mission` never loads pybullet and
`tetherkite explain` starts quickly.
"""

from __future__ import annotations

import importlib
import sys

# sub-command -> (module, one-line help); each module exposes main(argv) -> int
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("tetherkite.app.run", "run a scenario: sim + mission in lockstep, write a run folder"),
    "check": ("tetherkite.app.check", "run many scenarios in parallel and print a pass/fail table"),
    "sim": ("tetherkite.autopilot.simulator", "the simulator with both vehicles' MAVLink autopilots"),
    "mission": ("tetherkite.mission.cli", "the ground-side offboard MAVLink client"),
    "explain": ("tetherkite.mission.explain", "explain the fuzzy controller's decision for given inputs"),
    "video": ("tetherkite.app.video", "render a recorded run folder to MP4 and WebM, headless"),
    "proxy": ("tetherkite.app.proxy", "a UDP impairment proxy: loss, delay, jitter, duplication"),
}


def _usage() -> str:
    lines = ["usage: tetherkite COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<9} {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "`tetherkite COMMAND --help` tells more."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"tetherkite: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
