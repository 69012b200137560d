"""The winch and the rated tether end to end (issue 15, item 4): ``tetherkite run`` over UDP.

``winch-reel`` (the paper's fuzzy run while the winch pays out 4 m -> 7 m and reels in to 5 m) and
``tether-break`` (a gust parts a 7 N-rated tether; the drone lands by itself) pass their
``[expect]``, judged on the simulator's truth; the numbers are re-derived here from truth.npz so a
criterion that judged the wrong thing would not pass unnoticed.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from tests.helpers.scenarios import tetherkite_run
from tetherkite.app.run.criteria import load_truth, tension, tether_angle
from tetherkite.common.px4_modes import LAND, OFFBOARD

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


def _run(name: str, out) -> dict:
    proc = tetherkite_run(name, out, "--transport", "udp", timeout=150)
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == 0 and summary["passed"], (proc.stdout[-3000:], proc.stderr[-3000:])
    return summary


def _criteria(summary) -> dict:
    return {c["name"]: c for c in summary["criteria"]}


def test_winch_reel_passes_and_the_length_went_4_7_5(tmp_path):
    summary = _run("winch-reel", tmp_path)
    crit = _criteria(summary)
    names = ("tension_band", "tether_angle_band_deg", "ground_contacts", "rover_goal_error")
    for name in (*names, "drone_distance_rel_error", "drone_height_rel_error"):
        assert crit[name]["passed"], crit[name]
    truth = load_truth(tmp_path / "truth.npz")
    t, length = truth["t"], truth["winch_length"]
    assert length[0] == pytest.approx(4.0, abs=1e-6)
    assert length.max() == pytest.approx(7.0, abs=0.01)
    assert length[-1] == pytest.approx(5.0, abs=0.01)
    assert not truth["winch_broken"].any() and summary["tether_break"] is None
    # the drone rode the length: its height tracks (l + T/K(l)) sin(alpha_eq) through the reels
    during = (t >= 6.0) & (t <= 35.0)
    T, alpha = tension(truth)[during], np.degrees(tether_angle(truth))[during]
    print(
        f"\nwinch-reel 6-35 s: tension {T.min():.2f}..{T.max():.2f} N, "
        f"angle {alpha.min():.1f}..{alpha.max():.1f} deg; settled: "
        f"{crit['tension_band']['value']} N, {crit['tether_angle_band_deg']['value']} deg"
    )
    assert 3.5 <= T.min() and T.max() <= 5.0  # measured 3.70..4.53 N
    assert 65.0 <= alpha.min() and alpha.max() <= 75.0
    settled = t >= 35.0
    assert np.all(np.abs(tension(truth)[settled] - 4.0) <= 0.5)
    # the ground client heard the winch: its telemetry log holds the rover's WINCH_STATUS
    heard = _winch_status_in_tlog(tmp_path / "telemetry.tlog")
    assert len(heard) >= 0.9 * 10 * 45 and max(heard) == pytest.approx(7.0, abs=0.05)


def _winch_status_in_tlog(path) -> list[float]:
    """line_length of every WINCH_STATUS from the rover (sysid 2) in a .tlog."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path), dialect="common")
    out = []
    while (m := log.recv_match(type="WINCH_STATUS")) is not None:
        if m.get_srcSystem() == 2:
            out.append(m.line_length)
    log.close()
    return out


def test_tether_break_parts_and_the_drone_lands_gently(tmp_path):
    summary = _run("tether-break", tmp_path)
    crit = _criteria(summary)
    brk = summary["tether_break"]
    assert brk["end"] == "rover" and 20.0 < brk["t"] < 22.0, brk
    assert crit["tether_breaks"]["value"] == pytest.approx(brk["t"])
    truth = load_truth(tmp_path / "truth.npz")
    t = truth["t"]
    broken = truth["winch_broken"].astype(bool)
    i_break = int(np.argmax(broken))
    assert tension(truth)[i_break - 1] >= 7.0 * 0.95  # it parted at its rating (7 N)
    assert np.all(np.linalg.norm(truth["tension_rover"][broken], axis=1) < 1e-9)
    # the client handed the drone to AUTO.LAND within a few ticks of the break
    mode = truth["drone_mode"].astype(int)
    assert mode[i_break - 1] == OFFBOARD.main
    i_land = i_break + int(np.argmax(mode[i_break:] == LAND.main))
    assert mode[i_land] == LAND.main and t[i_land] - brk["t"] <= 0.1, t[i_land] - brk["t"]
    # ... and it landed: the first ground contact after the break, no faster than 1 m/s
    contact = truth["drone_contact_ground"].astype(bool)
    assert not contact[:i_break].any()
    i_touch = int(np.argmax(contact))
    vz = abs(truth["drone_vel"][max(0, i_touch - 2) : i_touch + 1, 2]).max()
    print(
        f"\ntether-break: parted at {brk['t']:.3f} s ({brk['end']} end), LAND at "
        f"{t[i_land]:.2f} s, touchdown at {t[i_touch]:.2f} s at {vz:.3f} m/s, climb after the "
        f"break {truth['drone_pos'][i_break:, 2].max() - truth['drone_pos'][i_break, 2]:.3f} m"
    )
    assert crit["touchdown_speed"]["value"] == pytest.approx(vz, rel=1e-3) and vz <= 1.0
    assert truth["drone_pos"][-1, 2] < 0.2 and not truth["armed"][-1]  # down and disarmed
