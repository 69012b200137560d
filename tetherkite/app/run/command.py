"""`tetherkite run [SCENARIO] [--out DIR] [--video/--no-video] [--transport memory|udp]`: one
scenario, end to end.

Flies the simulator (both vehicles' autopilots) and the ground client in lockstep, then judges
the run (summary.json), draws the plots and renders the video. ``--transport memory`` (the
default): both in this process, the same MAVLink frames through the same code in memory
(tetherkite.app.run.inprocess), proven to give the same files as UDP
(tests/harness/test_transport_memory.py).
``--transport udp``: `tetherkite sim` and `tetherkite mission` as two processes joined by UDP on
loopback, on ports chosen free by the OS so parallel runs never collide.

Exit code 0 if every criterion passed, 1 if not (or the sim or the client failed), 2 if an
option or the scenario is bad (checked before anything runs; nothing is written then), 3 if the
flight ran but its video could not be made (the flight's files, summary.json and report.html
are written, the summary says whether the criteria passed and why the video failed), 130 on
Ctrl-C.

A pipelined scenario (``[rates] client_latency_ticks = 1``) keeps ``memory`` as its default too:
it flies the same files either way (tests/harness/test_pipelined_lockstep.py), and only
``udp`` overlaps the two sides, which pays only with a second core free (bench/loop.py measures
both).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import subprocess
import sys
import time
from contextlib import ExitStack
from datetime import datetime
from pathlib import Path
from typing import Any

from tetherkite.app.run.criteria import format_value
from tetherkite.app.run.inprocess import RunFailed, run_in_process
from tetherkite.app.scenario import Scenario, ScenarioError, load_scenario
from tetherkite.app.video.command import add_video_options, one_line
from tetherkite.common import cli_options

__all__ = ["TRANSPORTS", "RunFailed", "execute", "free_udp_ports", "main", "run_processes"]

#: How the simulator and the client are joined; the first is the default.
TRANSPORTS = ("memory", "udp")

EXIT_CODES = (
    "exit codes: 0 every criterion passed; 1 one failed (or the sim or the client); 2 a bad "
    "option or scenario (nothing written); 3 the video failed (the flight's files, summary.json "
    "and report.html written); 130 Ctrl-C"
)

PROGRESS = re.compile(r"progress t=([-+0-9.eE]+) rtf=([-+0-9.eE]+|inf|nan)")


def free_udp_ports(n: int) -> list[int]:
    """``n`` distinct loopback UDP ports the OS reports free (bind to port 0, read, release).

    Held open together so the OS hands out distinct ones; a tiny race remains until the child
    binds, which loopback ephemeral ranges make negligible.
    """
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def default_run_dir(scenario: Scenario, root: Path = Path("runs")) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    path = root / f"{scenario.name}-{stamp}"
    k = 1
    while path.exists():  # two runs in the same second
        k += 1
        path = root / f"{scenario.name}-{stamp}-{k}"
    return path


def commands(scenario_file: Path, run_dir: Path, ports: list[int]) -> tuple[list[str], list[str]]:
    """The sim's and the mission's command lines (docs/interfaces.md, process command lines)."""
    drone_off, drone_gcs, rover_off, rover_gcs = ports
    py = [sys.executable, "-m", "tetherkite"]
    sim = py + [
        "sim", str(scenario_file), "--lockstep", "--progress",
        "--truth-out", str(run_dir / "truth.npz"),
        "--drone-ports", f"{drone_off},{drone_gcs}",
        "--rover-ports", f"{rover_off},{rover_gcs}",
    ]  # fmt: skip
    mission = py + [
        "mission", str(scenario_file), "--lockstep",
        "--drone", f"udpin:127.0.0.1:{drone_off}",
        "--rover", f"udpin:127.0.0.1:{rover_off}",
        "--log-dir", str(run_dir),
    ]  # fmt: skip
    return sim, mission


def run_processes(
    scenario: Scenario, run_dir: Path, *, progress: bool = True, timeout: float | None = None
) -> dict[str, Any]:
    """Start mission and sim, follow the sim's progress lines, wait for both; kill both on
    Ctrl-C or on a timeout. Returns exit codes and wall time."""
    scenario_file = run_dir / "scenario.toml"
    # No ground-station links: their ports would be random, so nobody could listen, and every
    # datagram to a closed port costs the simulator a send and the kernel an ICMP reply.
    drone_port, rover_port = free_udp_ports(2)
    sim_cmd, mission_cmd = commands(scenario_file, run_dir, [drone_port, 0, rover_port, 0])
    timeout = timeout if timeout is not None else 120.0 + 20.0 * scenario.duration
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    started = time.perf_counter()
    with ExitStack() as stack:
        mission_log = stack.enter_context(open(run_dir / "mission.stderr.txt", "w"))
        sim_log = stack.enter_context(open(run_dir / "sim.stderr.txt", "w"))
        # the client first: it binds the ports the sim sends to
        mission = subprocess.Popen(
            mission_cmd, stdout=mission_log, stderr=subprocess.STDOUT, env=env
        )
        sim = subprocess.Popen(
            sim_cmd, stdout=subprocess.PIPE, stderr=sim_log, text=True, bufsize=1, env=env
        )
        children = [sim, mission]
        bar = _Bar(progress, scenario.duration)
        try:
            assert sim.stdout is not None
            for line in sim.stdout:
                m = PROGRESS.search(line)
                if m:
                    bar.update(float(m.group(1)), float(m.group(2)))
                if time.perf_counter() - started > timeout:
                    raise RunFailed(f"timed out after {timeout:.0f} s of wall time")
            sim_rc = sim.wait(timeout=max(1.0, timeout - (time.perf_counter() - started)))
            mission_rc = mission.wait(timeout=30.0)
        except (KeyboardInterrupt, RunFailed, subprocess.TimeoutExpired):
            _stop(children)
            raise
        finally:
            bar.close()
            _stop(children)
    return {
        "sim_rc": sim_rc,
        "mission_rc": mission_rc,
        "wall_s": time.perf_counter() - started,
        "ports": [drone_port, rover_port],
    }


def _stop(children: list[subprocess.Popen]) -> None:
    """SIGINT first (both write their files on a clean stop), then SIGKILL."""
    for child in children:
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 5.0
    for child in children:
        try:
            child.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


class _Bar:
    """A rich progress bar over sim time, with the real-time factor."""

    def __init__(self, enabled: bool, duration: float):
        self.progress = None
        if not enabled:
            return
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.progress = Progress(
            TextColumn("sim"),
            BarColumn(),
            TextColumn("t = {task.completed:6.2f} / {task.total:g} s"),
            TextColumn("rtf {task.fields[rtf]}"),
            TimeElapsedColumn(),
            # redrawn at each update (twice a wall second): no refresh thread beside the run
            auto_refresh=False,
        )
        self.task = self.progress.add_task("sim", total=duration, rtf="-")
        self.progress.start()

    def update(self, t: float, rtf: float) -> None:
        if self.progress is not None:
            self.progress.update(self.task, completed=t, rtf=f"{rtf:.2f}x", refresh=True)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None


def execute(
    scenario: Scenario,
    run_dir: Path,
    *,
    video: bool = True,
    progress: bool = True,
    video_size: tuple[int, int] = (640, 480),
    video_fps: float = 25.0,
    workers: int | None = None,
    webm: bool = False,
    transport: str = TRANSPORTS[0],
) -> dict[str, Any]:
    """Run a loaded scenario into ``run_dir`` over ``transport`` (one of :data:`TRANSPORTS`);
    returns the summary (with timings added)."""
    from tetherkite.app.report import plots
    from tetherkite.app.run import criteria

    if transport not in TRANSPORTS:
        raise ValueError(f"transport: expected one of {', '.join(TRANSPORTS)}, got {transport!r}")
    run_dir.mkdir(parents=True, exist_ok=False)
    (run_dir / "scenario.toml").write_text(scenario.text, encoding="utf-8")
    if transport == "udp":
        info = run_processes(scenario, run_dir, progress=progress)
    else:
        bar = _Bar(progress, scenario.duration)
        try:
            info = run_in_process(scenario, run_dir, on_progress=bar.update)
        finally:
            bar.close()
    summary = criteria.summarize(scenario, run_dir)
    problems = []
    if info["sim_rc"] != 0:
        problems.append(f"sim exited {info['sim_rc']} (see sim.stderr.txt)")
    if info["mission_rc"] != 0:
        problems.append(f"mission exited {info['mission_rc']} (see mission.stderr.txt)")
    if (run_dir / "truth.npz").is_file():
        plots.make_all(scenario, run_dir)
        if video:
            from tetherkite.app.video.command import render_video

            try:
                rendered = render_video(
                    run_dir, width=video_size[0], height=video_size[1], fps=video_fps,
                    workers=workers, progress=progress, webm=webm,
                )  # fmt: skip
                summary["video_s"] = round(rendered.seconds, 2)
            except Exception as err:  # whatever broke the render, the flight's files stay
                summary["video_error"] = one_line(err)
    summary["processes"] = {k: info[k] for k in ("sim_rc", "mission_rc")}
    summary["transport"] = transport
    summary["problems"] = problems
    summary["wall_s"] = round(info["wall_s"], 2)
    if problems:
        summary["passed"] = False
    criteria.write_summary(run_dir, summary)
    from tetherkite.app.report.command import write_report

    write_report(run_dir)  # report.html: reads the summary, plots and video just written
    return summary


def print_summary(summary: dict[str, Any], run_dir: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{summary['scenario']}  ->  {run_dir}")
    # at 80 columns only the note wraps: a value broken over two lines misreads as two numbers
    for col in ("criterion", "value", "limit", "result"):
        table.add_column(col, no_wrap=True)
    notes, footnotes = _notes(summary["criteria"])
    if any(notes):
        table.add_column("note", overflow="fold", ratio=1, min_width=8)
    for c, note in zip(summary["criteria"], notes, strict=True):
        mark = "[green]pass[/]" if c["passed"] else "[red]FAIL[/]"
        value, limit = format_value(c["value"]), format_value(c["limit"])
        table.add_row(c["name"], value, limit, mark, *([note] if any(notes) else []))
    console = Console()
    console.print(table)
    for k, text in enumerate(footnotes, 1):
        console.print(f"[{k}] {text}", markup=False)
    for p in summary.get("problems", []):
        console.print(f"[red]problem:[/] {p}")
    if "video_error" in summary:
        console.print(f"[red]video failed:[/] {summary['video_error']}", highlight=False)
    verdict = "[green]PASSED[/]" if summary["passed"] else "[red]FAILED[/]"
    times = f"simulation {summary.get('wall_s', 0):.1f} s"
    if "video_s" in summary:
        times += f", video {summary['video_s']:.1f} s"
    console.print(f"{verdict} ({times} of wall time)")


def _notes(criteria: list[dict[str, Any]]) -> tuple[list[str], list[str]]:
    """Each criterion's note cell and the footnotes: a note that several criteria share is
    printed once below the table, its rows carrying its number ``[k]``."""
    texts = [c.get("note", "") for c in criteria]
    shared = [t for t in dict.fromkeys(texts) if t and texts.count(t) > 1]
    cells = [f"[{shared.index(t) + 1}]" if t in shared else t for t in texts]
    return cells, shared


def parser() -> argparse.ArgumentParser:
    ap = cli_options.parser(
        "tetherkite run",
        "One scenario, end to end: the simulator and the ground client in lockstep, then the "
        "criteria (summary.json), the plots, the video and report.html in a run folder.",
        epilog=EXIT_CODES,
    )
    ap.add_argument("scenario", nargs="?", default=None, help="a packaged name or a TOML file")
    ap.add_argument(
        "--out", type=cli_options.path, default=None,
        help="run folder, new or empty (default runs/<name>-<time>)",
    )  # fmt: skip
    ap.add_argument("--video", action=argparse.BooleanOptionalAction, default=True)
    add_video_options(ap, fps_flag="--video-fps")
    ap.add_argument("--webm", action="store_true", help="also write video.webm (VP9)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument(
        "--transport",
        choices=TRANSPORTS,
        default=TRANSPORTS[0],
        help="memory: simulator and client in this process (default); udp: two processes",
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as err:
        print(err, file=sys.stderr)
        return 2
    if not scenario.autopilot.start_airborne:
        # tetherkite's client takes over a drone already flying on its tether; a drone on the
        # ground waits for an external client (MAVSDK, QGroundControl) to take off
        print(
            f"{scenario.file}: autopilot.start_airborne: must be true for tetherkite run (the "
            "drone starts on the ground: fly it with `tetherkite sim` and your own client), "
            "got false",
            file=sys.stderr,
        )
        return 2
    run_dir = args.out if args.out is not None else default_run_dir(scenario)
    if run_dir.exists() and any(run_dir.iterdir()):
        print(
            f"{run_dir}: --out: expected a new or empty folder, got one with files", file=sys.stderr
        )
        return 2
    if run_dir.exists():
        run_dir.rmdir()
    try:
        summary = execute(
            scenario, run_dir, video=args.video, progress=not args.no_progress,
            video_size=args.video_size, video_fps=args.video_fps, workers=args.workers,
            webm=args.webm, transport=args.transport,
        )  # fmt: skip
    except KeyboardInterrupt:
        print("interrupted: the run stopped", file=sys.stderr)
        return 130
    except RunFailed as err:
        print(f"run failed: {err}", file=sys.stderr)
        return 1
    print_summary(summary, run_dir)
    if "video_error" in summary:
        return 3
    return 0 if summary["passed"] else 1
