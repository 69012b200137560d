"""The truth recorder's truth.npz holds every tick it was given, spooled in chunks: a load-cell
field None at first (NaN rows), a column widened during the run (int, then float), the names in
field order; a save replaces the file whole, and close leaves no spool behind."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tetherkite.harness.truth import TruthError, TruthRecorder
from tetherkite.sim.loadcell import LoadCellSample


@dataclasses.dataclass(frozen=True)
class _State:
    t: float
    pos: np.ndarray
    points: np.ndarray
    count: object  # an int, or a float from `widen_at` on
    loadcell: LoadCellSample | None


def _states(n: int, widen_at: int | None = None) -> list[tuple[_State, int, bool]]:
    rng = np.random.default_rng(3)
    out = []
    for k in range(n):
        sample = None if k < 5 else LoadCellSample(k * 0.02, rng.normal(size=3))
        count = k if widen_at is None or k < widen_at else k + 0.5
        pts = rng.normal(size=(6, 3)).cumsum(axis=0)
        out.append((_State(k * 0.02, rng.normal(size=3), pts, count, sample), k % 7, k % 3 == 0))
    return out


def _record(tmp_path, ticks) -> dict[str, np.ndarray]:
    spool = tmp_path / "spool"
    rec = TruthRecorder(spool_dir=spool, chunk_ticks=9)
    for state, mode, armed in ticks:
        rec.add(state, mode, armed)
    rec.save(tmp_path / "truth.npz")
    assert rec.ticks == len(ticks)
    rec.close()
    assert not spool.exists() or not any(spool.iterdir())
    with np.load(tmp_path / "truth.npz") as z:
        return {name: z[name] for name in z.files}


def test_truth_npz_holds_every_tick_in_field_order(tmp_path):
    ticks = _states(301)
    got = _record(tmp_path, ticks)
    names = ["t", "pos", "points", "count", "loadcell_t", "loadcell_force", "drone_mode", "armed"]
    assert list(got) == names
    states = [s for s, _, _ in ticks]
    assert np.array_equal(got["t"], [s.t for s in states])
    assert np.array_equal(got["pos"], np.stack([s.pos for s in states]))
    assert np.array_equal(got["points"], np.stack([s.points for s in states]))
    assert got["points"].shape == (301, 6, 3)
    assert got["count"].tolist() == list(range(301))
    assert np.array_equal(got["drone_mode"], [m for _, m, _ in ticks])
    assert got["armed"].dtype == bool and got["armed"].tolist() == [a for _, _, a in ticks]
    # the load cell: NaN rows before its first sample, then the samples
    assert np.isnan(got["loadcell_force"][:5]).all() and np.isnan(got["loadcell_t"][:5]).all()
    assert np.array_equal(
        got["loadcell_force"][5:], np.stack([s.loadcell.force for s in states[5:]])
    )
    assert np.array_equal(got["loadcell_t"][5:], [s.loadcell.t for s in states[5:]])


def test_a_column_widened_during_the_run_keeps_every_row(tmp_path):
    # np.asarray of the whole run would have made the column float64: so must the spool
    got = _record(tmp_path, _states(120, widen_at=50))
    assert got["count"].dtype == np.float64
    assert got["count"][:50].tolist() == list(range(50))
    assert got["count"][50:].tolist() == [k + 0.5 for k in range(50, 120)]


def test_arrays_mid_run_and_a_second_save_replaces_the_file(tmp_path):
    rec = TruthRecorder(spool_dir=tmp_path / "spool", chunk_ticks=9)
    ticks = _states(40)
    try:
        for state, mode, armed in ticks[:20]:
            rec.add(state, mode, armed)
        assert len(rec.arrays()["t"]) == 20  # the ticks still in memory included
        rec.save(tmp_path / "truth.npz")
        for state, mode, armed in ticks[20:]:
            rec.add(state, mode, armed)
        rec.save(tmp_path / "truth.npz")
    finally:
        rec.close()
    with np.load(tmp_path / "truth.npz") as z:
        assert len(z["t"]) == 40
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spool", "truth.npz"]  # no temporary


def test_a_row_of_the_wrong_shape_names_its_field(tmp_path):
    rec = TruthRecorder(spool_dir=tmp_path / "spool", chunk_ticks=1)
    try:
        state = _states(1)[0][0]
        rec.add(state, 0, False)
        with pytest.raises(TruthError, match="field pos"):
            rec.add(dataclasses.replace(state, pos=np.zeros(4)), 0, False)
    finally:
        rec.close()
