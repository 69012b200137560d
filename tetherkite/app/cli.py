"""The `tetherkite` command: one sub-command per job, each owned by the module that does it.

Each sub-command's module is imported only when that sub-command runs, so `tetherkite mission`
loads nothing of the simulator (no tetherkite.sim, tetherkite.autopilot or pybullet: a test
asks the running process) and `tetherkite explain` starts quickly. The imports are plain
statements, not strings, so import-linter sees every edge.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

Main = Callable[[list[str]], int]


def _run() -> Main:
    from tetherkite.app.run.command import main

    return main


def _check() -> Main:
    from tetherkite.app.run.check import main

    return main


def _sweep() -> Main:
    from tetherkite.app.sweep.command import main

    return main


def _sim() -> Main:
    from tetherkite.app.sim_cli import main

    return main


def _mission() -> Main:
    from tetherkite.mission.cli import main

    return main


def _explain() -> Main:
    from tetherkite.mission.explain import main

    return main


def _video() -> Main:
    from tetherkite.app.video.command import main

    return main


def _report() -> Main:
    from tetherkite.app.report.command import main

    return main


def _proxy() -> Main:
    from tetherkite.app.proxy import main

    return main


def _scenarios() -> Main:
    from tetherkite.app.scenarios_cli import main

    return main


# sub-command -> (its main, one-line help); each main(argv) returns the exit code
COMMANDS: dict[str, tuple[Callable[[], Main], str]] = {
    "run": (_run, "run a scenario: sim + mission in lockstep, write a run folder"),
    "check": (_check, "run many scenarios in parallel and print a pass/fail table"),
    "sweep": (_sweep, "run a scenario over axes of its fields on Dask: results table and maps"),
    "sim": (_sim, "the simulator with both vehicles' MAVLink autopilots"),
    "mission": (_mission, "the ground-side offboard MAVLink client"),
    "explain": (_explain, "explain the fuzzy controller's decision for given inputs"),
    "video": (_video, "render a recorded run folder to an H.264 MP4 (WebM on request), headless"),
    "report": (_report, "rebuild a run folder's report.html (criteria, plots, video, rules)"),
    "proxy": (_proxy, "a UDP impairment proxy: loss, delay, jitter, duplication"),
    "scenarios": (_scenarios, "list the packaged scenarios with their descriptions (--json)"),
}


def _usage() -> str:
    lines = ["usage: tetherkite [--version] COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "`tetherkite COMMAND --help` tells more."]
    return "\n".join(lines)


def version() -> str:
    """The installed distribution's version (its metadata, as pip sees it)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("tetherkite")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    if argv[0] in ("-V", "--version"):
        print(f"tetherkite {version()}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        known = ", ".join(COMMANDS)
        print(f"tetherkite: command: expected one of {known}, got {name!r}", file=sys.stderr)
        return 2
    command = COMMANDS[name][0]()
    return int(command(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
