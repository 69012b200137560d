"""Tether convergence in its segment count N: the paper's two §6.1 cases at N = 5, 10, 20, 40.

Each case is flown end to end (simulator and ground client in one process over the in-memory
MAVLink transport, tetherkite.app.run.inprocess) from a copy of its packaged scenario with
``[tether] segments = N``, and judged on the simulator's truth:

- settled tension T and tether angle alpha (means over the criteria's settled window, which
  starts ``settle_margin`` after the rover stopped: tetherkite.app.run.criteria.settle_start);
- the drone's settled position (mean over the same window);
- the worst tension of the transient (the maximum of T before the window).

N is converged, as issue 12 defines it, at the smallest N whose figures in both cases are within
1 % of N = 40's and whose positions are within 2 cm: ``converged_segments``, the default of
``tether.segments``. A stricter reading (that N and every larger one within) is reported too,
``monotone_from_segments``: where a larger N misses while a smaller one lands within, the figures
are not resolved to the tolerance (the settled figures' spread, std over the window, is recorded:
a mean over a window in which the drone still swings by more than the tolerance resolves less).
The table goes to stdout and the figures to ``bench/convergence.json``, which
``bench/physics.py`` reads for its ``converged_segments``.

    python bench/convergence.py [--segments 5,10,20,40] [--cases paper-fuzzy,paper-wind]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tetherkite.app.run import criteria
from tetherkite.app.run.inprocess import run_in_process
from tetherkite.app.scenario import load_scenario, scenario_path

OUT = Path(__file__).with_name("convergence.json")
SEGMENTS = (5, 10, 20, 40)
CASES = ("paper-fuzzy", "paper-wind")
REL_TOL = 0.01  # 1 % on tension, angle and worst tension
POS_TOL = 0.02  # m on the drone's settled position


def with_segments(text: str, n: int) -> str:
    """The scenario text with ``segments = n`` in its [tether] table (added or replaced)."""
    if re.search(r"^segments\s*=", text, flags=re.M):
        return re.sub(r"^segments\s*=.*$", f"segments = {n}", text, count=1, flags=re.M)
    new, k = re.subn(r"^\[tether\]\s*$", f"[tether]\nsegments = {n}", text, count=1, flags=re.M)
    if k != 1:
        raise SystemExit("scenario: expected a [tether] table to put segments in")
    return new


def fly(case: str, n: int, folder: Path) -> dict:
    """One run of ``case`` at N = n; its figures."""
    run_dir = folder / f"{case}-{n}"
    run_dir.mkdir(parents=True)
    file = run_dir / "scenario.toml"
    file.write_text(with_segments(scenario_path(case).read_text(), n), encoding="utf-8")
    scenario = load_scenario(file)
    assert scenario.world.tether.segments == n
    started = time.perf_counter()
    info = run_in_process(scenario, run_dir)
    wall = time.perf_counter() - started
    if info["sim_rc"] or info["mission_rc"]:
        raise SystemExit(f"{case} N={n}: the run failed ({info}, see {run_dir})")
    truth = criteria.load_truth(run_dir / "truth.npz")
    t_settle, _ = criteria.settle_start(scenario, truth)
    settled = truth["t"] >= t_settle
    tension = criteria.tension(truth)
    alpha = np.degrees(criteria.tether_angle(truth))
    pos = truth["drone_pos"][settled]
    return {
        "tension": float(tension[settled].mean()),
        "angle_deg": float(alpha[settled].mean()),
        "drone_pos": [float(v) for v in pos.mean(axis=0)],
        "worst_tension": float(tension[~settled].max()),
        # how much the settled state still moves: what a mean over the window can resolve
        "tension_std": float(tension[settled].std()),
        "angle_std_deg": float(alpha[settled].std()),
        "drone_pos_std_m": float(np.linalg.norm(pos.std(axis=0))),
        "settle_from_s": round(float(t_settle), 3),
        "wall_s": round(wall, 2),
    }


def compare(fig: dict, ref: dict) -> dict:
    """Relative differences to the reference (N = 40) and the position distance [m]."""
    rel = {k: abs(fig[k] - ref[k]) / abs(ref[k]) for k in ("tension", "angle_deg", "worst_tension")}
    dist = math.dist(fig["drone_pos"], ref["drone_pos"])
    ok = all(v <= REL_TOL for v in rel.values()) and dist <= POS_TOL
    return {**{f"{k}_rel": round(v, 5) for k, v in rel.items()}, "pos_m": round(dist, 4), "ok": ok}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--segments", default=",".join(map(str, SEGMENTS)))
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args(argv)
    segments = sorted(int(s) for s in args.segments.split(","))
    cases = args.cases.split(",")
    ref_n = max(segments)
    results: dict[str, dict[str, dict]] = {}
    with tempfile.TemporaryDirectory(prefix="tk-conv-") as tmp:
        for case in cases:
            results[case] = {}
            for n in segments:
                results[case][str(n)] = fly(case, n, Path(tmp))
                print(f"{case} N={n}: {results[case][str(n)]}", file=sys.stderr, flush=True)
    head = f"{'case':<12}{'N':>4}{'T [N]':>9}{'alpha [deg]':>12}{'drone x, y, z [m]':>26}"
    print(head + f"{'T max [N]':>11}{'dT':>8}{'da':>8}{'dTmax':>8}{'dpos cm':>9}  ok")
    converged_in: dict[str, int | None] = {}
    first_within: dict[str, int | None] = {}
    for case in cases:
        ref = results[case][str(ref_n)]
        ok_from = None
        for n in segments:
            fig = results[case][str(n)]
            c = fig["vs_ref"] = compare(fig, ref)
            x, y, z = fig["drone_pos"]
            print(
                f"{case:<12}{n:>4}{fig['tension']:>9.3f}{fig['angle_deg']:>12.2f}"
                f"{f'{x:.3f}, {y:.3f}, {z:.3f}':>26}{fig['worst_tension']:>11.3f}"
                f"{c['tension_rel']:>8.2%}{c['angle_deg_rel']:>8.2%}{c['worst_tension_rel']:>8.2%}"
                f"{c['pos_m'] * 100:>9.2f}  {'yes' if c['ok'] else 'no'}"
            )
        # the smallest N from which every larger N is within tolerance too
        for n in segments:
            if all(results[case][str(m)]["vs_ref"]["ok"] for m in segments if m >= n):
                ok_from = n
                break
        converged_in[case] = ok_from
        first_within[case] = next(
            (n for n in segments if results[case][str(n)]["vs_ref"]["ok"]), None
        )
    found = [v for v in converged_in.values() if v is not None]
    monotone = max(found) if len(found) == len(cases) else None
    firsts = [v for v in first_within.values() if v is not None]
    converged = max(firsts) if len(firsts) == len(cases) else None
    summary = {
        "converged_segments": converged,
        "monotone_from_segments": monotone,
        "first_within_by_case": first_within,
        "reference_segments": ref_n,
        "tolerance": {"relative": REL_TOL, "position_m": POS_TOL},
        "monotone_from_by_case": converged_in,
        "cases": results,
    }
    OUT.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    print(
        json.dumps(
            {
                "converged_segments": converged,
                "first_within_by_case": first_within,
                "monotone_from_segments": monotone,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
