"""The ground truth of a run, streamed to disk: WorldState at each control tick -> truth.npz.

A sim left running for hours must not hold its truth in memory. :class:`TruthRecorder` keeps at
most ``chunk_ticks`` snapshots; every ``chunk_ticks`` ticks each array's rows are appended, C
order, to a raw file of its own in a spool folder (beside the target when
:meth:`TruthRecorder.spool_beside` names it). :meth:`TruthRecorder.save` writes truth.npz with
``np.savez_compressed`` from those files, memory-mapped (numpy writes a member a block at a
time), to a temporary file renamed over the target when complete: a crash leaves the previous
file or none, never half of one.

Arrays: one per WorldState field, named as the field, in field order, then ``drone_mode``
(PX4 main mode) and ``armed``. A dataclass-valued field (``loadcell``: a LoadCellSample or None)
is flattened to ``<field>_<subfield>`` float64 arrays, NaN rows where the value is None. Such a
field that is None at every tick is not written at all (a scenario without that device keeps
the truth.npz it had), except those in :data:`ALWAYS_WRITTEN` (the load cell: always in
truth.npz, with the row shapes given there). A column whose values widen during the run (an
int, later a float) is stored as the wider type throughout, as ``np.asarray`` of the whole run
would.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
import weakref
from pathlib import Path

import numpy as np

#: Ticks kept in memory between two appends to the spool (2 s at 50 Hz: about 300 kB of
#: WorldStates for paper-fuzzy's 20-link tether)
CHUNK_TICKS = 100
#: Dataclass-valued fields written even when None throughout: field -> subfield -> row shape.
ALWAYS_WRITTEN: dict[str, dict[str, tuple[int, ...]]] = {"loadcell": {"t": (), "force": (3,)}}
#: Columns after the WorldState fields
EXTRA = ("drone_mode", "armed")


class TruthError(ValueError):
    """A WorldState that cannot be recorded as arrays (the message names the field)."""


class _Column:
    """One array of truth.npz being grown: its dtype, row shape, row count and spool file."""

    def __init__(self, path: Path, dtype: np.dtype, row_shape: tuple[int, ...]):
        self.path = path
        self.dtype = np.dtype(dtype)
        self.row_shape = tuple(row_shape)
        self.rows = 0
        self.file = open(path, "ab")  # noqa: SIM115 - open for the whole run, closed in close()

    def append(self, block: np.ndarray, name: str) -> None:
        if tuple(block.shape[1:]) != self.row_shape:
            raise TruthError(
                f"truth: field {name}: expected rows of shape {self.row_shape}, "
                f"got {tuple(block.shape[1:])}"
            )
        wider = np.result_type(self.dtype, block.dtype)
        if wider != self.dtype:
            self._promote(wider)
        self.file.write(np.ascontiguousarray(block, dtype=self.dtype).tobytes())
        self.rows += len(block)

    def _promote(self, dtype: np.dtype) -> None:
        """Rewrite the rows so far as ``dtype``."""
        old = np.array(self.mapped())
        self.file.close()
        self.path.write_bytes(old.astype(dtype).tobytes())
        self.dtype = np.dtype(dtype)
        self.file = open(self.path, "ab")  # noqa: SIM115

    def mapped(self) -> np.ndarray:
        """Every row so far, memory-mapped from the spool file."""
        self.file.flush()
        if self.rows == 0:
            return np.empty((0, *self.row_shape), self.dtype)
        return np.memmap(self.path, self.dtype, "r", shape=(self.rows, *self.row_shape))

    def close(self) -> None:
        self.file.close()


class TruthRecorder:
    """WorldState at each control tick, streamed to a spool folder, saved as truth.npz.

    ``add`` per tick; ``arrays()`` (also ``rows``) reads everything recorded so far back (for
    tests and short runs); ``save(path)`` writes truth.npz atomically; ``close()`` removes the
    spool (also done when the recorder is collected or the process exits)."""

    def __init__(self, spool_dir: str | os.PathLike | None = None, chunk_ticks: int = CHUNK_TICKS):
        if chunk_ticks < 1:
            raise ValueError(f"chunk_ticks: expected >= 1, got {chunk_ticks}")
        self.chunk_ticks = int(chunk_ticks)
        self._spool_parent = None if spool_dir is None else Path(spool_dir)
        self._dir: Path | None = None
        self._pending: list[tuple] = []
        self._columns: dict[str, _Column] = {}
        self._fields: tuple[str, ...] | None = None
        # dataclass-valued fields: field -> [(subfield, row shape)], once known
        self._subfields: dict[str, list[tuple[str, tuple[int, ...]]]] = {
            k: list(v.items()) for k, v in ALWAYS_WRITTEN.items()
        }
        self._leading_none: dict[str, int] = {}  # rows of None before the subfields were known
        self._plain: set[str] = set()
        self.ticks = 0
        self._finalizer = None

    # -- recording --------------------------------------------------------------------------
    def spool_beside(self, target: str | os.PathLike) -> None:
        """Spool in a hidden folder next to ``target`` (same disk: the final copy stays local).
        Takes effect if nothing has been spooled yet."""
        if self._dir is None:
            self._spool_parent = Path(target).resolve().parent

    def add(self, state, drone_mode: int, armed: bool) -> None:
        self._pending.append((state, drone_mode, bool(armed)))
        self.ticks += 1
        if len(self._pending) >= self.chunk_ticks:
            self.flush()

    def flush(self) -> None:
        """Append the ticks held in memory to the spool files."""
        pending, self._pending = self._pending, []
        if not pending:
            return
        states, modes, armed = zip(*pending, strict=True)
        if self._fields is None:
            self._fields = tuple(f.name for f in dataclasses.fields(states[0]))
        for name in self._fields:
            self._flush_field(name, [getattr(s, name) for s in states])
        self._append("drone_mode", np.asarray(modes))
        self._append("armed", np.asarray(armed))

    def _flush_field(self, name: str, values: list) -> None:
        if name not in self._plain and (
            name in self._subfields or any(v is None or dataclasses.is_dataclass(v) for v in values)
        ):
            self._flush_dataclass(name, values)
            return
        self._plain.add(name)
        self._append(name, np.asarray(values))

    def _flush_dataclass(self, name: str, values: list) -> None:
        subs = self._subfields.get(name)
        if subs is None:
            first = next((v for v in values if v is not None), None)
            if first is None:  # None so far: a count, no rows (maybe never written)
                self._leading_none[name] = self._leading_none.get(name, 0) + len(values)
                return
            if not dataclasses.is_dataclass(first):
                raise TruthError(
                    f"truth: field {name}: expected a dataclass or None, got {first!r}"
                )
            subs = self._subfields[name] = [
                (f.name, np.shape(getattr(first, f.name))) for f in dataclasses.fields(first)
            ]
        lead = self._leading_none.pop(name, 0)
        for sub, shape in subs:
            col = f"{name}_{sub}"
            if lead:  # NaN rows for the ticks before the first sample
                self._append(col, np.full((lead, *shape), np.nan))
            rows = []
            for v in values:
                if v is None:
                    rows.append(np.full(shape, np.nan))
                    continue
                try:
                    rows.append(np.asarray(getattr(v, sub), dtype=float))
                except (AttributeError, TypeError, ValueError) as err:
                    raise TruthError(f"truth: field {col}: expected numbers, got {err}") from None
            self._append(col, np.asarray(rows))

    def _append(self, name: str, block: np.ndarray) -> None:
        col = self._columns.get(name)
        if col is None:
            path = self._spool() / f"{len(self._columns):03d}.bin"
            col = self._columns[name] = _Column(path, block.dtype, block.shape[1:])
        col.append(block, name)

    def _spool(self) -> Path:
        if self._dir is None:
            parent = self._spool_parent
            if parent is not None:
                parent.mkdir(parents=True, exist_ok=True)
            self._dir = Path(tempfile.mkdtemp(prefix=".truth-spool-", dir=parent))
            self._finalizer = weakref.finalize(self, shutil.rmtree, self._dir, True)
        return self._dir

    # -- reading back -----------------------------------------------------------------------
    def names(self) -> list[str]:
        """The arrays truth.npz holds, in order (WorldState field order, then EXTRA)."""
        out = []
        for name in self._fields or ():
            if name in self._plain:
                out.append(name)
            else:
                out += [f"{name}_{s}" for s, _ in self._subfields.get(name, ())]
        return [n for n in out if n in self._columns] + [e for e in EXTRA if e in self._columns]

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array recorded so far, read back into memory."""
        self.flush()
        return {n: np.array(self._columns[n].mapped()) for n in self.names()}

    @property
    def rows(self) -> dict[str, np.ndarray]:
        """:meth:`arrays` (the name callers of the in-memory recorder used)."""
        return self.arrays()

    # -- truth.npz --------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """truth.npz at ``path``: ``np.savez_compressed`` of every array, renamed into place."""
        self.flush()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        try:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **{n: self._columns[n].mapped() for n in self.names()})
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def close(self) -> None:
        """Close the spool files and remove the spool folder."""
        for col in self._columns.values():
            col.close()
        if self._finalizer is not None:
            self._finalizer()
