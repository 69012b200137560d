"""Closed-loop speed and CPU cost: the paper's fuzzy scenario in lockstep, both transports, beside
the bare world.

Measured in this one run, interleaved (udp, memory, udp pipelined, bare, and with ``--against``
the older checkout's memory run; ``--repeat`` times), on the same scenario's world:

- closed loop over UDP: `tetherkite sim --lockstep` and `tetherkite mission --lockstep` as two
  processes joined by MAVLink on loopback, timed from the moment the mission is up until the
  simulator has stepped through the whole scenario;
- closed loop over UDP, pipelined: the same two processes on a copy of the scenario with
  ``[rates] client_latency_ticks = 1`` (docs/interfaces.md, "Lockstep protocol"), so the
  simulator steps tick k+1's physics while the client computes tick k;
- closed loop in memory (the default of `tetherkite run`, `check` and sweeps): one process
  running both over the in-memory transport (tetherkite.app.run.inprocess), timed from the moment
  its modules are imported until the run has written its files;
- ``--against OLD_CHECKOUT``: the same in-memory run of an older checkout of tetherkite (its
  ``tetherkite/`` folder first on ``PYTHONPATH``; the CPU of any process it forks counted with
  it), run just before each memory run of this one, with the ratio new / old;
- bare physics: the same `tetherkite.sim.world.World` stepped for the same sim time with constant
  rotor speeds and no controllers, no MAVLink, no processes.

CPU: ``sim_s_per_cpu_s`` is the scenario's simulated seconds per CPU second (user + system)
summed over every process of the run, start-up and imports included (getrusage of the waited-for
children): what bounds a sweep on many cores.

    python bench/loop.py [SCENARIO] [--repeat N] [--no-compile] [--against OLD_CHECKOUT]

Bytecode: an installed package has its modules' bytecode compiled (pip compiles at install), but
an editable checkout under ``PYTHONDONTWRITEBYTECODE=1`` (as on this project's machine) compiles
every module it imports at each process start, ~90 ms of CPU for our ~70 modules. So that the
figures are an installed package's, the script first compiles the checkouts' bytecode
(``python -m compileall``, written to their ``__pycache__`` folders); ``--no-compile`` measures
them as they are.

Prints a table (best and range of N), then as its last line, for the default (memory) path,
`{"closed_loop_rtf": ..., "bare_physics_rtf": ..., "overhead_ratio": ..., "sim_s_per_cpu_s": ...,
"segments": ..., "pipelined_udp_rtf": ..., "pipelined_udp_sim_s_per_cpu_s": ...}` (best of N;
the first five for the memory path), with ``--against`` also ``"against_closed_loop_rtf"``,
``"against_sim_s_per_cpu_s"`` (the older checkout's) and ``"closed_loop_rtf_ratio"``,
``"sim_s_per_cpu_s_ratio"`` (this checkout's over the older one's).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tetherkite.app.run.command import free_udp_ports
from tetherkite.app.scenario import load_scenario, scenario_path

ROOT = Path(__file__).resolve().parents[1]  # this checkout

# The memory path's process: imports first, says so, then runs (run_dir holds scenario.toml).
# Either checkout's layout: the modules moved (tetherkite.app.run, tetherkite.harness).
MEMORY_DRIVER = """
import importlib
import sys
from pathlib import Path

def first(*names):
    for name in names:
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError:
            pass
    raise SystemExit(f"none of {names} in this checkout")

# the older layout's names first: this checkout's editable install would otherwise lend an older
# checkout the modules it lacks (tetherkite.harness), mixing the two trees in one run
first("tetherkite.autopilot.simulator", "tetherkite.harness.simulator")
first("tetherkite.mission.offboard")
run_in_process = first("tetherkite.app.inprocess", "tetherkite.app.run.inprocess").run_in_process
print("tree", Path(run_in_process.__code__.co_filename).parents[2], file=sys.stderr)
from tetherkite.app.scenario import load_scenario
run_dir = Path(sys.argv[1])
scenario = load_scenario(run_dir / "scenario.toml")
print("up", flush=True)
info = run_in_process(scenario, run_dir)
sys.exit(info["sim_rc"] or info["mission_rc"])
"""


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def udp_seconds(scenario: Path, folder: Path) -> tuple[float, float]:
    """(wall s from the mission up to the sim's end, CPU s of both processes)."""
    cpu0 = _children_cpu()
    a, c = free_udp_ports(2)  # no ground-station links, as `tetherkite run` has none
    sim = subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "sim", str(scenario), "--lockstep"]
        + ["--drone-ports", f"{a},0", "--rover-ports", f"{c},0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    mission = subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "mission", str(scenario), "--lockstep"]
        + ["--drone", f"udpin:127.0.0.1:{a}", "--rover", f"udpin:127.0.0.1:{c}"]
        + ["--log-dir", str(folder)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    mission.stdout.readline()  # "tetherkite mission: ..." once its links are open
    start = time.perf_counter()
    sim.wait(timeout=900)
    elapsed = time.perf_counter() - start
    mission.wait(timeout=60)
    if sim.returncode != 0:
        raise SystemExit(f"the simulator failed with exit code {sim.returncode}")
    return elapsed, _children_cpu() - cpu0


def pipelined_copy(scenario: Path, folder: Path) -> Path:
    """A copy of ``scenario`` in ``folder`` with ``[rates] client_latency_ticks = 1``."""
    lines = load_scenario(scenario).text.splitlines()
    if "[rates]" in (line.strip() for line in lines):
        at = [line.strip() for line in lines].index("[rates]")
        lines.insert(at + 1, "client_latency_ticks = 1")
    else:
        lines += ["", "[rates]", "client_latency_ticks = 1"]
    copy = folder / f"{scenario.stem}-pipelined.toml"
    copy.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return copy


def memory_seconds(
    scenario: Path, folder: Path, checkout: Path | None = None
) -> tuple[float, float]:
    """(wall s from the process's imports done to its end, CPU s of the process and of any it
    forked); ``checkout``: the run of that checkout of tetherkite instead of this one."""
    cpu0 = _children_cpu()
    env = dict(os.environ)
    if checkout is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(checkout), *filter(None, [env.get("PYTHONPATH")])])
    run_dir = folder / "run"
    run_dir.mkdir()
    if checkout is not None:  # its own copy of a packaged scenario, which its loader reads
        own = checkout / "tetherkite" / "scenarios" / scenario.name
        scenario = own if own.is_file() else scenario
    (run_dir / "scenario.toml").write_text(scenario.read_text(encoding="utf-8"), encoding="utf-8")
    proc = subprocess.Popen(
        [sys.executable, "-c", MEMORY_DRIVER, str(run_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    proc.stdout.readline()  # "up"
    start = time.perf_counter()
    proc.wait(timeout=900)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"the in-memory run failed with exit code {proc.returncode}")
    return elapsed, _children_cpu() - cpu0


def bare_seconds(scenario: Path) -> float:
    from tetherkite.sim.world import World

    scen = load_scenario(scenario)
    world = World(scen.world)
    try:
        hover = world.hover_speed()
        world.set_rotor_speeds([hover] * 4)
        world.set_rover_brake(True)
        steps = int(round(scen.duration * scen.world.physics_hz))
        start = time.perf_counter()
        for _ in range(steps):
            world.step()
        return time.perf_counter() - start
    finally:
        world.close()


PACKAGE_DIRS = ("autopilot", "common", "harness", "mission", "sim", "tetherkite")


def compile_bytecode(checkout: Path) -> None:
    """A checkout's bytecode, as an installed package has it (see the module doc)."""
    # the package folders themselves: compileall does not follow an older checkout's links
    dirs = [str(checkout / d) for d in PACKAGE_DIRS if (checkout / d).is_dir()]
    subprocess.run([sys.executable, "-m", "compileall", "-q", *dirs], check=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="paper-fuzzy")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument(
        "--no-compile", action="store_true", help="do not compile the checkouts' bytecode first"
    )
    ap.add_argument(
        "--against",
        type=Path,
        metavar="OLD_CHECKOUT",
        help="also time the in-memory run of this older checkout, interleaved with this one's",
    )
    args = ap.parse_args()
    against = None if args.against is None else args.against.resolve()
    if against is not None and not (against / "tetherkite" / "__init__.py").is_file():
        ap.error(f"--against: expected a tetherkite checkout, got {against}")
    if not args.no_compile:
        compile_bytecode(ROOT)
        if against is not None:
            compile_bytecode(against)
    scenario = scenario_path(args.scenario)
    scen = load_scenario(scenario)
    duration = scen.duration
    runs: dict[str, list[tuple[float, float]]] = {
        "udp": [],
        "against": [],
        "memory": [],
        "pipelined": [],
    }
    bare: list[float] = []
    for _ in range(max(1, args.repeat)):
        with tempfile.TemporaryDirectory(prefix="tk-loop-") as tmp:
            runs["udp"].append(udp_seconds(scenario, Path(tmp)))
        if against is not None:
            with tempfile.TemporaryDirectory(prefix="tk-loop-") as tmp:
                runs["against"].append(memory_seconds(scenario, Path(tmp), against))
        with tempfile.TemporaryDirectory(prefix="tk-loop-") as tmp:
            runs["memory"].append(memory_seconds(scenario, Path(tmp)))
        with tempfile.TemporaryDirectory(prefix="tk-loop-") as tmp:
            copy = pipelined_copy(scenario, Path(tmp))
            runs["pipelined"].append(udp_seconds(copy, Path(tmp)))
        bare.append(bare_seconds(scenario))
    bare_rtf = duration / min(bare)
    fig = {}
    print(f"scenario {scenario.stem}, {duration:g} s of sim time, {len(bare)} runs interleaved")
    bytecode = "as it was" if args.no_compile else "compiled first (python -m compileall)"
    print(f"bytecode: {bytecode}")
    if against is not None:
        print(f"old: {against}")
    print(f"{'':<26}{'wall s':>8}{'real-time x (range)':>22}{'sim s / CPU s (range)':>24}")
    cases = (
        ("udp", "closed loop, udp (2 proc)"),
        ("against", "closed loop, memory, old"),
        ("memory", "closed loop, memory"),
        ("pipelined", "udp pipelined (latency 1)"),
    )
    for name, label in cases:
        if not runs[name]:
            continue
        walls, cpus = [w for w, _ in runs[name]], [c for _, c in runs[name]]
        rtf = [duration / w for w in walls]
        eff = [duration / c for c in cpus]
        fig[name] = (max(rtf), max(eff))
        print(
            f"{label:<26}{min(walls):>8.2f}{max(rtf):>9.1f} ({min(rtf):.1f}-{max(rtf):.1f})"
            f"{max(eff):>13.1f} ({min(eff):.1f}-{max(eff):.1f})"
        )
    print(f"{'bare physics':<26}{min(bare):>8.2f}{bare_rtf:>9.1f}")
    closed_rtf, per_cpu = fig["memory"]
    out = {
        "closed_loop_rtf": round(closed_rtf, 2),
        "bare_physics_rtf": round(bare_rtf, 2),
        "overhead_ratio": round(bare_rtf / closed_rtf, 2),
        "sim_s_per_cpu_s": round(per_cpu, 2),
        "segments": scen.world.tether.segments,
        "pipelined_udp_rtf": round(fig["pipelined"][0], 2),
        "pipelined_udp_sim_s_per_cpu_s": round(fig["pipelined"][1], 2),
    }
    if against is not None:
        old_rtf, old_per_cpu = fig["against"]
        print(
            f"memory, new / old: real-time x {closed_rtf / old_rtf:.3f}, "
            f"sim s / CPU s {per_cpu / old_per_cpu:.3f}"
        )
        out |= {
            "against_closed_loop_rtf": round(old_rtf, 2),
            "against_sim_s_per_cpu_s": round(old_per_cpu, 2),
            "closed_loop_rtf_ratio": round(closed_rtf / old_rtf, 3),
            "sim_s_per_cpu_s_ratio": round(per_cpu / old_per_cpu, 3),
        }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
