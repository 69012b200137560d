"""Pass criteria of a run: the scenario's ``[expect]`` table judged on ``truth.npz`` and
``log.csv``, written as ``summary.json``.

Everything is judged on the simulator's truth (what really happened), except the wind estimate,
which only the mission's log holds. The paper's quantities:

- tension T = |F^m|, the force the tether exerts on the drone (``tension_drone``);
- tether angle alpha with the ground (Eqs. 4-5: horizontal T cos alpha, vertical T sin alpha),
  taken from the direction of F^m, or from the tether's chord while it is slack;
- the equilibrium offset of the drone from the rover: the tether stretched to l + T_eq / K
  leaning at alpha_eq (Eq. 4-6 with the elastic tether of §6.1); with a winch, l is the length
  out at each sample (truth ``winch_length``) and K = K(l) = K_ref l_ref / l.

With a winch or a rated load the truth carries ``winch_*`` arrays; ``tether_breaks`` judges
whether the tether parted (``winch_broken``), and the summary's ``tether_break`` says when
(sim time, s) and at which end, or is null.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tetherkite.app.scenario import Scenario, attachment_heights
from tetherkite.common.px4_modes import OFFBOARD


def format_value(v: Any) -> str:
    """A criterion's value or limit as the results table and the report show it (4 digits)."""
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    return "-" if v is None else str(v)


ROVER_MOVING_SPEED = 0.05  # m/s: above this the rover still drives (settling not started)


@dataclass(frozen=True)
class Criterion:
    """One judged criterion, as written into ``summary.json``."""

    name: str
    value: Any
    limit: Any
    passed: bool
    note: str = ""


def load_truth(path: str | Path) -> dict[str, np.ndarray]:
    """``truth.npz`` as a dict of arrays (the file is closed on return)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: np.asarray(data[k]) for k in data.files}


def load_log(path: str | Path) -> dict[str, np.ndarray]:
    """``log.csv`` as a dict of float columns (empty cells -> NaN, text -> NaN)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        out[name] = np.array([_float(r[j]) if j < len(r) else math.nan for r in body])
    return out


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        low = text.strip().lower()
        return 1.0 if low == "true" else 0.0 if low == "false" else math.nan


def tension(truth: dict[str, np.ndarray]) -> np.ndarray:
    """T(t) = |F^m| [N]."""
    return np.linalg.norm(truth["tension_drone"], axis=1)


def tether_angle(truth: dict[str, np.ndarray]) -> np.ndarray:
    """alpha(t) [rad]: angle of the tether with the ground at the drone (Eqs. 4-5).

    F^m points from the drone down to the rover, so alpha = atan2(-F_z, |F_xy|); while the
    tether is slack (no force) the chord from the rover's anchor to the drone is used instead.
    """
    f = np.asarray(truth["tension_drone"], dtype=float)
    by_force = np.arctan2(-f[:, 2], np.hypot(f[:, 0], f[:, 1]))
    if "tether_points" in truth and np.ndim(truth["tether_points"]) == 3:
        chord = truth["tether_points"][:, -1, :] - truth["tether_points"][:, 0, :]
    else:
        chord = truth["drone_pos"] - truth["rover_pos"]
    by_chord = np.arctan2(chord[:, 2], np.hypot(chord[:, 0], chord[:, 1]))
    return np.where(np.linalg.norm(f, axis=1) > 1e-3, by_force, by_chord)


def equilibrium_offset(scenario: Scenario) -> tuple[float, float]:
    """(horizontal distance, drone height) at equilibrium: (l + T_eq/K) cos, sin alpha_eq."""
    tether = scenario.world.tether
    ctrl = scenario.mission.controller
    reach = tether.length + ctrl.T_eq / tether.stiffness
    top, below = attachment_heights(scenario.world.drone.variant)
    return reach * math.cos(ctrl.alpha_eq), top + reach * math.sin(ctrl.alpha_eq) + below


def equilibrium_offsets(
    scenario: Scenario, truth: dict[str, np.ndarray]
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """:func:`equilibrium_offset` at each sample's length out when the run had a winch
    (``winch_length`` in the truth), else the fixed tether's (floats)."""
    if scenario.world.winch is None or "winch_length" not in truth:
        return equilibrium_offset(scenario)
    tether = scenario.world.tether
    ctrl = scenario.mission.controller
    length = np.asarray(truth["winch_length"], dtype=float)
    reach = length + ctrl.T_eq * length / (tether.stiffness * tether.length)  # T / K(l)
    top, below = attachment_heights(scenario.world.drone.variant)
    return reach * math.cos(ctrl.alpha_eq), top + reach * math.sin(ctrl.alpha_eq) + below


BREAK_ENDS = {1: "rover", 2: "drone"}


def tether_break(truth: dict[str, np.ndarray]) -> dict[str, Any] | None:
    """{"t": sim time [s], "end": "rover" | "drone"} of the tether's break, or None."""
    broken = np.asarray(truth.get("winch_broken", []), dtype=bool)
    hits = np.nonzero(broken)[0]
    if not hits.size:
        return None
    i = int(hits[0])
    t_break = float(np.asarray(truth["winch_break_t"], dtype=float)[i])
    end = BREAK_ENDS.get(int(np.asarray(truth["winch_break_end"])[i]), "unknown")
    return {"t": round(t_break, 4), "end": end}


def settle_start(scenario: Scenario, truth: dict[str, np.ndarray]) -> tuple[float, str]:
    """When the "settled" window starts, and how it was decided."""
    expect = scenario.expect
    if expect.settle_time is not None:
        return expect.settle_time, f"from settle_time = {expect.settle_time:g} s"
    t = truth["t"]
    speed = np.hypot(truth["rover_vel"][:, 0], truth["rover_vel"][:, 1])
    moving = np.nonzero(speed > ROVER_MOVING_SPEED)[0]
    t_stop = float(t[moving[-1]]) if moving.size else float(t[0])
    start = t_stop + expect.settle_margin
    return start, f"from {start:.2f} s ({expect.settle_margin:g} s after the rover stopped)"


def flight_end(scenario: Scenario, truth: dict[str, np.ndarray]) -> float:
    """End of "flight": the run's end, or the moment the client is made to stop."""
    stop = scenario.faults.mission_stop_at
    return float(truth["t"][-1]) if stop is None else float(stop)


def evaluate(
    scenario: Scenario, truth: dict[str, np.ndarray], log: dict[str, np.ndarray] | None = None
) -> list[Criterion]:
    """Judge every criterion of ``scenario.expect`` (plus that the run reached its end)."""
    e = scenario.expect
    t = np.asarray(truth["t"], dtype=float)
    out: list[Criterion] = []
    dt = 1.0 / scenario.rates.control_hz
    end = float(t[-1]) if t.size else 0.0
    out.append(
        Criterion("completed", round(end, 3), scenario.duration, end >= scenario.duration - 2 * dt)
    )
    if not t.size:
        return out

    t_settle, settle_note = settle_start(scenario, truth)
    settled = t >= t_settle
    flight = t <= flight_end(scenario, truth)
    T = tension(truth)
    alpha = np.degrees(tether_angle(truth))

    def window_empty(name: str, limit: Any) -> Criterion:
        return Criterion(name, None, limit, False, f"no samples {settle_note}")

    if e.rover_goal_error_max is not None:
        goal = scenario.mission.path.goal
        err = float(np.hypot(*(truth["rover_pos"][-1, :2] - np.asarray(goal, dtype=float))))
        out.append(
            Criterion(
                "rover_goal_error", _r(err), e.rover_goal_error_max, err <= e.rover_goal_error_max
            )
        )
    d_eq, h_eq = equilibrium_offsets(scenario, truth)
    if np.ndim(d_eq):
        d_eq, h_eq = d_eq[settled], h_eq[settled]  # the length out at each settled sample
    rel = truth["drone_pos"] - truth["rover_pos"]
    if e.drone_distance_rel_error_max is not None:
        name, lim = "drone_distance_rel_error", e.drone_distance_rel_error_max
        if settled.any():
            dist = np.hypot(rel[settled, 0], rel[settled, 1])
            err = float(np.max(np.abs(dist - d_eq) / d_eq))
            out.append(Criterion(name, _r(err), lim, err <= lim, settle_note))
        else:
            out.append(window_empty(name, lim))
    if e.drone_height_rel_error_max is not None:
        name, lim = "drone_height_rel_error", e.drone_height_rel_error_max
        if settled.any():
            err = float(np.max(np.abs(truth["drone_pos"][settled, 2] - h_eq) / h_eq))
            out.append(Criterion(name, _r(err), lim, err <= lim, settle_note))
        else:
            out.append(window_empty(name, lim))
    for name, band, series in (
        ("tension_band", e.tension_band, T),
        ("tether_angle_band_deg", e.tether_angle_band_deg, alpha),
    ):
        if band is None:
            continue
        if not settled.any():
            out.append(window_empty(name, list(band)))
            continue
        lo, hi = float(series[settled].min()), float(series[settled].max())
        ok = band[0] <= lo and hi <= band[1]
        out.append(Criterion(name, [_r(lo), _r(hi)], list(band), ok, settle_note))
    if e.tension_max is not None:
        worst = float(T.max())
        out.append(Criterion("tension_max", _r(worst), e.tension_max, worst <= e.tension_max))
    if e.drone_min_height is not None:
        low = float(truth["drone_pos"][flight, 2].min())
        out.append(
            Criterion("drone_min_height", _r(low), e.drone_min_height, low >= e.drone_min_height)
        )
    if e.no_ground_contact is not None and "drone_contact_ground" in truth:
        hits = int(np.count_nonzero(np.asarray(truth["drone_contact_ground"])[flight]))
        out.append(Criterion("ground_contacts", hits, 0, (hits == 0) == e.no_ground_contact))
    if e.follow_distance_max is not None:
        name, lim = "follow_distance", e.follow_distance_max
        if settled.any():
            far = float(np.hypot(rel[settled, 0], rel[settled, 1]).max())
            out.append(Criterion(name, _r(far), lim, far <= lim, settle_note))
        else:
            out.append(window_empty(name, lim))
    if e.wind_estimate_error_max is not None:
        out.append(_wind_estimate(scenario, truth, log))
    if e.failsafe_within is not None:
        out.append(_failsafe(scenario, truth))
    if e.touchdown_speed_max is not None:
        out.append(_touchdown(scenario, truth))
    if e.tether_breaks is not None:
        out.append(_tether_breaks(scenario, truth))
    return out


def _tether_breaks(scenario: Scenario, truth: dict[str, np.ndarray]) -> Criterion:
    """Whether the tether parted (truth ``winch_broken``), as ``tether_breaks`` expects."""
    want = scenario.expect.tether_breaks
    if "winch_broken" not in truth:
        note = "no breaking_load or winch: the tether cannot part"
        return Criterion("tether_breaks", None, want, not want, note)
    brk = tether_break(truth)
    if brk is None:
        return Criterion("tether_breaks", None, want, not want, "the tether held")
    note = f"at the {brk['end']} end"
    return Criterion("tether_breaks", brk["t"], want, bool(want), note)


def _wind_estimate(
    scenario: Scenario, truth: dict[str, np.ndarray], log: dict[str, np.ndarray] | None
) -> Criterion:
    """max |F_w_hat - F_w| over the window, in the X_W Y_W plane (the paper's wind is lateral)."""
    e = scenario.expect
    name, lim = "wind_estimate_error", e.wind_estimate_error_max
    a, b = e.wind_estimate_window
    if not log or "wind_est_x" not in log:
        return Criterion(name, None, lim, False, "log.csv has no wind_est columns")
    lt = log["t"]
    inside = (lt >= a) & (lt <= b) & np.isfinite(log["wind_est_x"])
    if not inside.any():
        return Criterion(name, None, lim, False, f"no wind estimates in [{a:g}, {b:g}] s")
    true_x = np.interp(lt[inside], truth["t"], truth["wind_force"][:, 0])
    true_y = np.interp(lt[inside], truth["t"], truth["wind_force"][:, 1])
    err = np.hypot(log["wind_est_x"][inside] - true_x, log["wind_est_y"][inside] - true_y)
    worst = float(err.max())
    return Criterion(name, _r(worst), lim, worst <= lim, f"in [{a:g}, {b:g}] s")


def _failsafe(scenario: Scenario, truth: dict[str, np.ndarray]) -> Criterion:
    """Seconds from the client's stop until the drone leaves OFFBOARD (PX4: COM_OF_LOSS_T)."""
    lim = scenario.expect.failsafe_within
    stop = scenario.faults.mission_stop_at
    if stop is None:
        return Criterion("failsafe_delay", None, lim, False, "faults.mission_stop_at not set")
    if "drone_mode" not in truth:
        return Criterion("failsafe_delay", None, lim, False, "truth.npz has no drone_mode")
    t, mode = truth["t"], np.asarray(truth["drone_mode"]).astype(int)
    before = (t <= stop) & (mode == OFFBOARD.main)
    if not before.any():
        return Criterion("failsafe_delay", None, lim, False, "drone was never in OFFBOARD")
    left = np.nonzero((t > stop) & (mode != OFFBOARD.main))[0]
    if not left.size:
        return Criterion("failsafe_delay", None, lim, False, "drone stayed in OFFBOARD")
    delay = float(t[left[0]] - stop)
    return Criterion("failsafe_delay", _r(delay), lim, delay <= lim, f"mode {mode[left[0]]}")


def _touchdown(scenario: Scenario, truth: dict[str, np.ndarray]) -> Criterion:
    """Vertical speed of the drone as it touches the ground (worst of the last samples before)."""
    lim = scenario.expect.touchdown_speed_max
    contact = np.asarray(truth.get("drone_contact_ground", []), dtype=bool)
    hits = np.nonzero(contact)[0]
    if not hits.size:
        return Criterion("touchdown_speed", None, lim, False, "the drone never touched down")
    i = int(hits[0])
    vz = np.abs(truth["drone_vel"][max(0, i - 2) : i + 1, 2])
    speed = float(vz.max())
    return Criterion(
        "touchdown_speed", _r(speed), lim, speed <= lim, f"at t = {truth['t'][i]:.2f} s"
    )


def _r(x: float) -> float:
    return float(f"{x:.4g}")


def summarize(scenario: Scenario, run_dir: str | Path) -> dict[str, Any]:
    """Judge the run folder's ``truth.npz`` (+ ``log.csv``) and write ``summary.json``."""
    run_dir = Path(run_dir)
    truth_file, log_file = run_dir / "truth.npz", run_dir / "log.csv"
    if truth_file.is_file():
        truth = load_truth(truth_file)
        log = load_log(log_file) if log_file.is_file() else None
        criteria = evaluate(scenario, truth, log)
    else:
        criteria = [Criterion("completed", None, scenario.duration, False, "no truth.npz")]
    summary = {
        "scenario": scenario.name,
        "passed": all(c.passed for c in criteria),
        "criteria": [asdict(c) for c in criteria],
    }
    if truth_file.is_file() and "winch_broken" in truth:
        summary["tether_break"] = tether_break(truth)  # {"t", "end"} or None: it held
    write_summary(run_dir, summary)
    return summary


def write_summary(run_dir: str | Path, summary: dict[str, Any]) -> Path:
    path = Path(run_dir) / "summary.json"
    path.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return path
