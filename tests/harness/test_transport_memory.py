"""The in-memory transport (tetherkite.app.run.inprocess) flies exactly what two UDP processes fly.

Both are lockstep and deterministic, so the simulator's truth, the client's log and its
explanations must be equal byte for byte: the memory network carries the same MAVLink 2 frames
through the same endpoint, parser and handlers, and only the kernel is gone. The telemetry log
is not compared byte for byte: it stamps each frame with the wall clock, and over UDP the
simulator may re-send tick 0's telemetry while the client is still starting (a wall-clock
matter, which shifts the drone's sequence numbers), so its frames are compared by content.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.scenarios import COMPARED, scenario_variant
from tests.helpers.scenarios import fly as _fly
from tetherkite.app.scenario import scenario_path

pytestmark = pytest.mark.slow


def _frame_types(tlog: Path) -> list[int]:
    """Message ids of the frames of a .tlog (8-byte stamp, then one MAVLink 2 frame each)."""
    data, i, ids = tlog.read_bytes(), 0, []
    while i < len(data):
        i += 8
        assert data[i] == 0xFD, f"{tlog}: not a MAVLink 2 frame at byte {i}"
        length = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        ids.append(int.from_bytes(data[i + 7 : i + 10], "little"))
        i += length
    return ids


def _same_files(a: Path, b: Path) -> None:
    for name in COMPARED:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_paper_fuzzy_over_memory_is_bit_for_bit_the_udp_run(tmp_path):
    scen = scenario_path("paper-fuzzy")
    udp, mem = tmp_path / "udp", tmp_path / "memory"
    _fly(scen, udp, "udp")
    info = _fly(scen, mem, "memory")
    assert info["lockstep_timeouts"] == 0
    _same_files(udp, mem)
    truth = np.load(mem / "truth.npz")
    assert len(truth["t"]) == 2001 and truth["t"][-1] == 40.0
    rows = (mem / "log.csv").read_text().splitlines()
    assert len(rows) == 1 + 2000  # header, then one row per tick before the end
    # the telemetry log holds the same traffic both ways (UDP maybe one tick-0 re-send more)
    udp_ids, mem_ids = _frame_types(udp / "telemetry.tlog"), _frame_types(mem / "telemetry.tlog")
    assert len(mem_ids) > 20000
    assert 0 <= len(udp_ids) - len(mem_ids) <= 60
    assert set(udp_ids) == set(mem_ids)


def test_a_client_that_stops_is_timed_out_the_same_way(tmp_path):
    """offboard-loss, shortened: the client stops at 4 s, the simulator flies on alone (over
    UDP after one 2 s lockstep timeout, in memory at once) and the failsafe lands the drone."""
    scen = scenario_variant(
        tmp_path,
        "offboard-loss-short",
        {
            r"^duration = 30.0": "duration = 9.0",
            r"^mission_stop_at = 10.0": "mission_stop_at = 4.0",
        },
        base="offboard-loss",
    )
    udp, mem = tmp_path / "udp", tmp_path / "memory"
    _fly(scen, udp, "udp")
    info = _fly(scen, mem, "memory")
    assert info["lockstep_timeouts"] == 1
    _same_files(udp, mem)
    truth = np.load(mem / "truth.npz")
    offboard, after = truth["drone_mode"][truth["t"] == 3.0][0], truth["drone_mode"][-1]
    assert offboard == 6 and after != 6  # PX4 main mode OFFBOARD, then the failsafe's
    assert "mission_stop_at" in (mem / "mission.stderr.txt").read_text()


def test_memory_runs_in_one_process_leave_nothing_behind(tmp_path):
    """Two runs in one process (a check or sweep worker runs many) are identical, and no
    child process is started."""
    scen = scenario_path("smoke")
    children_before = _children()
    _fly(scen, tmp_path / "a", "memory")
    _fly(scen, tmp_path / "b", "memory")
    assert _children() == children_before
    _same_files(tmp_path / "a", tmp_path / "b")
    # positive control: the runs are separate, and the byte comparison sees a difference where
    # there is one (the telemetry log stamps frames with the wall clock)
    tlogs = [(tmp_path / r / "telemetry.tlog").read_bytes() for r in "ab"]
    assert tlogs[0] and tlogs[0] != tlogs[1]


def _children() -> set[int]:
    """Process ids whose parent is this process."""
    me, out = os.getpid(), set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == me:
                out.add(int(entry))
    return out
