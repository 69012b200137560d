"""`tetherkite scenarios [--json]`: the packaged scenarios, each with its one-line description.

What is listed is what the loader reads (tetherkite.app.scenario): each file is loaded and
validated, so a listed scenario is one that `tetherkite run NAME` accepts (or, for one whose
drone starts on the ground, `tetherkite sim NAME`).
"""

from __future__ import annotations

import json
import sys
from typing import Any

from tetherkite.app.scenario import ScenarioError, load_scenario, packaged_scenarios
from tetherkite.common import cli_options


def catalog() -> list[dict[str, Any]]:
    """One dict per packaged scenario, sorted by name."""
    out = []
    for ref in packaged_scenarios():
        s = load_scenario(ref)
        out.append(
            {
                "name": s.name,
                "description": s.description,
                "duration": s.duration,
                "seed": s.seed,
                "path": s.mission.path.kind,
                "start_airborne": s.autopilot.start_airborne,
                "file": str(s.file),
            }
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = cli_options.parser(
        "tetherkite scenarios", "The packaged scenarios, each with its one-line description."
    )
    ap.add_argument("--json", action="store_true", help="a JSON list of {name, description, ...}")
    args = ap.parse_args(argv)
    try:
        rows = catalog()
    except ScenarioError as err:  # a packaged file the loader refuses: a bug of the package
        print(f"tetherkite scenarios: {err}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(box=None, pad_edge=False)
    table.add_column("scenario", no_wrap=True)
    table.add_column("duration", justify="right", no_wrap=True)
    table.add_column("description", overflow="fold")
    for r in rows:
        ground = "" if r["start_airborne"] else " (starts landed: `tetherkite sim` only)"
        table.add_row(r["name"], f"{r['duration']:g} s", r["description"] + ground)
    Console().print(table)
    return 0
