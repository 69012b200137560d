"""truth.npz compressed during the run (TruthRecorder.expect_rows, autopilot/truth_deflate.py):
the same bytes as np.savez_compressed of the whole run, whether the announced row count holds,
is missed or a column widens on the way; the streams are used exactly when it holds."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from tetherkite.autopilot import truth_deflate
from tetherkite.autopilot.truth import TruthRecorder
from tetherkite.sim.loadcell import LoadCellSample


@dataclasses.dataclass(frozen=True)
class _State:
    t: float
    pos: np.ndarray
    points: np.ndarray
    count: object  # an int, or a float from `widen_at` on
    loadcell: LoadCellSample | None


def _states(n: int, seed: int = 3, widen_at: int | None = None):
    rng = np.random.default_rng(seed)
    for k in range(n):
        sample = None if k < 5 else LoadCellSample(k * 0.02, rng.normal(size=3))
        count = k if widen_at is None or k < widen_at else k + 0.5
        pts = rng.normal(size=(6, 3)).cumsum(axis=0)  # smooth-ish, like a tether
        yield _State(k * 0.02, rng.normal(size=3), pts, count, sample), k % 7, k % 3 == 0


def _record(tmp_path, name, n, expect=None, widen_at=None):
    rec = TruthRecorder(spool_dir=tmp_path / f"spool-{name}", chunk_ticks=9)
    if expect is not None:
        assert rec.expect_rows(expect)
    for state, mode, armed in _states(n, widen_at=widen_at):
        rec.add(state, mode, armed)
    out = tmp_path / f"{name}.npz"
    rec.save(out)
    arrays = rec.arrays()
    ahead = list(rec.saved_ahead)
    rec.close()
    return out.read_bytes(), arrays, ahead


def _reference(tmp_path, arrays) -> bytes:
    ref = tmp_path / "reference.npz"
    np.savez_compressed(ref, **arrays)
    return ref.read_bytes()


@pytest.fixture(autouse=True)
def _small_batches(monkeypatch):
    # several jobs per run, as a long run has
    monkeypatch.setattr(truth_deflate, "BATCH_BYTES", 4096)


def test_announced_count_gives_the_same_bytes_from_the_streams(tmp_path):
    n = 301
    plain, arrays, ahead_plain = _record(tmp_path, "plain", n)
    fast, _, ahead = _record(tmp_path, "ahead", n, expect=n)
    reference = _reference(tmp_path, arrays)
    assert hashlib.sha256(fast).digest() == hashlib.sha256(reference).digest()
    assert plain == reference and ahead_plain == []
    names = ["t", "pos", "points", "count", "loadcell_t", "loadcell_force", "drone_mode", "armed"]
    assert sorted(ahead) == sorted(names), "some member was compressed at the end after all"
    with np.load(tmp_path / "ahead.npz") as z:
        assert np.isnan(z["loadcell_force"][:5]).all() and z["points"].shape == (n, 6, 3)


@pytest.mark.parametrize("expect", [300, 302, 0])
def test_another_count_falls_back_to_compressing_at_the_end(tmp_path, expect):
    data, arrays, ahead = _record(tmp_path, f"miss{expect}", 301, expect=expect)
    assert data == _reference(tmp_path, arrays)
    assert ahead == []


def test_a_column_widened_during_the_run_is_compressed_at_the_end_alone(tmp_path):
    n = 120
    data, arrays, ahead = _record(tmp_path, "widened", n, expect=n, widen_at=50)
    assert arrays["count"].dtype == np.float64
    assert data == _reference(tmp_path, arrays)
    assert "count" not in ahead and "points" in ahead and "t" in ahead


def test_expect_rows_only_before_anything_is_spooled(tmp_path):
    rec = TruthRecorder(spool_dir=tmp_path, chunk_ticks=2)
    for state, mode, armed in _states(3):
        rec.add(state, mode, armed)
    assert not rec.expect_rows(3)
    rec.close()
    assert not TruthRecorder(spool_dir=tmp_path).expect_rows(-1)


def test_the_stand_in_compressor_hands_over_the_stream_in_pieces(tmp_path, monkeypatch):
    # any split of the finished stream is the same member: small reads, then the rest
    monkeypatch.setattr(truth_deflate, "READ_BYTES", 64)
    data, arrays, ahead = _record(tmp_path, "pieces", 200, expect=200)
    assert data == _reference(tmp_path, arrays) and ahead
