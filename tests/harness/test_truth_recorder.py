"""The truth recorder's truth.npz is np.savez_compressed's of the whole run, byte for byte: spooled
in chunks, a load-cell field None at first, a column widened during the run (int, then float)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tetherkite.harness.truth import TruthRecorder
from tetherkite.sim.loadcell import LoadCellSample


@dataclasses.dataclass(frozen=True)
class _State:
    t: float
    pos: np.ndarray
    points: np.ndarray
    count: object  # an int, or a float from `widen_at` on
    loadcell: LoadCellSample | None


def _record(tmp_path, n: int, widen_at: int | None = None, expect: int | None = None):
    rng = np.random.default_rng(3)
    rec = TruthRecorder(spool_dir=tmp_path / "spool", chunk_ticks=9)
    if expect is not None:
        rec.expect(expect)
    for k in range(n):
        sample = None if k < 5 else LoadCellSample(k * 0.02, rng.normal(size=3))
        count = k if widen_at is None or k < widen_at else k + 0.5
        pts = rng.normal(size=(6, 3)).cumsum(axis=0)
        rec.add(_State(k * 0.02, rng.normal(size=3), pts, count, sample), k % 7, k % 3 == 0)
    out = tmp_path / "truth.npz"
    rec.save(out)
    arrays = rec.arrays()
    ahead = rec.saved_ahead
    rec.close()
    assert not (tmp_path / "spool").exists() or not any((tmp_path / "spool").iterdir())
    return out.read_bytes(), arrays, ahead


def _reference(tmp_path, arrays) -> bytes:
    ref = tmp_path / "reference.npz"
    np.savez_compressed(ref, **arrays)
    return ref.read_bytes()


def test_truth_npz_is_savez_compressed_of_the_whole_run(tmp_path):
    data, arrays, ahead = _record(tmp_path, 301)
    assert ahead == 0  # no count foreseen: compressed at save
    assert data == _reference(tmp_path, arrays)
    names = ["t", "pos", "points", "count", "loadcell_t", "loadcell_force", "drone_mode", "armed"]
    assert list(arrays) == names
    with np.load(tmp_path / "truth.npz") as z:
        assert np.isnan(z["loadcell_force"][:5]).all() and z["points"].shape == (301, 6, 3)


def test_a_column_widened_during_the_run_keeps_every_row(tmp_path):
    # np.asarray of the whole run would have made the column float64: so must the spool
    data, arrays, ahead = _record(tmp_path, 120, widen_at=50)
    assert arrays["count"].dtype == np.float64
    assert arrays["count"][:50].tolist() == list(range(50))
    assert arrays["count"][50:].tolist() == [k + 0.5 for k in range(50, 120)]
    assert data == _reference(tmp_path, arrays)


def test_compressed_as_the_rows_come_when_their_count_is_known(tmp_path):
    # expect(): every member deflated during the run, save only writes: the same bytes
    data, arrays, ahead = _record(tmp_path, 301, expect=301)
    assert ahead == len(arrays) == 8
    assert data == _reference(tmp_path, arrays)


@pytest.mark.parametrize("expect", [300, 302, 1])
def test_a_wrong_count_is_compressed_at_save_as_without_it(tmp_path, expect):
    data, arrays, ahead = _record(tmp_path, 301, expect=expect)
    assert ahead == 0
    assert data == _reference(tmp_path, arrays)


def test_a_column_widened_is_compressed_at_save_the_rest_ahead(tmp_path):
    data, arrays, ahead = _record(tmp_path, 120, widen_at=50, expect=120)
    assert ahead == len(arrays) - 1  # all but the widened column
    assert data == _reference(tmp_path, arrays)
