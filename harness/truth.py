"""The ground truth of a run, streamed to disk: WorldState at each control tick -> truth.npz.

A sim left running for hours must not hold its truth in memory. :class:`TruthRecorder` keeps at
most ``chunk_ticks`` snapshots (a WorldState is immutable and owns its arrays, so a tick costs one
append); every ``chunk_ticks`` ticks each array's rows are appended, C order, to a raw file of
its own in a spool folder (beside the target when :meth:`TruthRecorder.spool_beside` names it).
:meth:`TruthRecorder.save` writes truth.npz from those files a block at a time, exactly as
``np.savez_compressed(path, **arrays)`` of the whole run would (same names, order, dtypes,
shapes and bytes), to a temporary file renamed over the target when complete: a crash leaves the
previous file or none, never half of one. When the run's tick count is known ahead
(:meth:`TruthRecorder.expect`: a lockstep run's), each member is compressed as its rows are
spooled, by the same compressor on the same bytes (a deflate stream does not depend on how its
input is split), and ``save`` only writes them out; where the recorder runs in a writer process
(``tetherkite.harness.truth_writer``) that compressing is on the other core, during the run.

Arrays: one per WorldState field, named as the field, in field order, then ``drone_mode``
(PX4 main mode) and ``armed``. A dataclass-valued field (``loadcell``: a LoadCellSample or None)
is flattened to ``<field>_<subfield>`` float64 arrays, NaN rows where the value is None. Such a
field that is None at every tick is not written at all (a scenario without that device keeps
the truth.npz it had), except those in :data:`ALWAYS_WRITTEN` (the load cell: always in
truth.npz, with the row shapes given there).
"""

from __future__ import annotations

import dataclasses
import io
import operator
import os
import shutil
import tempfile
import weakref
import zipfile
import zlib
from pathlib import Path

import numpy as np

#: Ticks kept in memory between two appends to the spool (2 s at 50 Hz: about 300 kB of
#: WorldStates for paper-fuzzy's 20-link tether)
CHUNK_TICKS = 100
#: Rows copied at a time when truth.npz is assembled (memory use of ``save``).
SAVE_BLOCK_ROWS = 4096
#: Dataclass-valued fields written even when None throughout: field -> subfield -> row shape.
ALWAYS_WRITTEN: dict[str, dict[str, tuple[int, ...]]] = {"loadcell": {"t": (), "force": (3,)}}
#: Columns after the WorldState fields
EXTRA = ("drone_mode", "armed")


class TruthError(ValueError):
    """A WorldState that cannot be recorded as arrays (the message names the field)."""


def _npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    """The .npy header ``np.savez`` writes for an array of ``dtype`` and ``shape``."""
    out = io.BytesIO()
    header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(out, header)
    return out.getvalue()


class _DeflateAhead:
    """A column's truth.npz member compressed as its rows come (for ``expected`` rows in all):
    the raw deflate stream zipfile makes of the member (its compressor, fed the same bytes: the
    stream does not depend on how they are split), kept in a file beside the column's."""

    def __init__(self, path: Path, dtype: np.dtype, row_shape: tuple[int, ...], expected: int):
        self.expected = expected
        self.path = path
        self.file = open(path, "wb")  # noqa: SIM115 - closed in close()
        # what zipfile compresses a ZIP_DEFLATED member with (its _get_compressor, no level)
        self._z = zlib.compressobj(zlib.Z_DEFAULT_COMPRESSION, zlib.DEFLATED, -15)
        self.feed(_npy_header(dtype, (expected, *row_shape)))

    def feed(self, data: bytes) -> None:
        self.file.write(self._z.compress(data))

    def finish(self) -> None:
        self.file.write(self._z.flush())
        self.file.close()

    def close(self) -> None:
        self.file.close()


class _Precompressed:
    """Stands in for a zipfile member's compressor: hands out the stream deflated ahead, as much
    at each write as the write's raw bytes (the stream is shorter), the rest at the end."""

    def __init__(self, path: Path):
        self._file = open(path, "rb")  # noqa: SIM115 - closed in flush()

    def compress(self, data) -> bytes:
        return self._file.read(len(data))

    def flush(self) -> bytes:
        rest = self._file.read()
        self._file.close()
        return rest


class _Column:
    """One array of truth.npz being grown: its dtype, row shape, rows and spool file (and, with
    ``expected`` rows, its member deflated ahead)."""

    def __init__(
        self,
        path: Path,
        dtype: np.dtype,
        row_shape: tuple[int, ...],
        expected: int | None = None,
    ):
        self.path = path
        self.dtype = np.dtype(dtype)
        self.row_shape = tuple(row_shape)
        self.rows = 0
        self.file = open(path, "ab")  # noqa: SIM115 - open for the whole run, closed in close()
        self.ahead: _DeflateAhead | None = None
        if expected is not None:
            self.ahead = _DeflateAhead(path.with_suffix(".z"), self.dtype, self.row_shape, expected)

    def append(self, block: np.ndarray, name: str) -> None:
        if tuple(block.shape[1:]) != self.row_shape:
            raise TruthError(
                f"truth: field {name}: expected rows of shape {self.row_shape}, "
                f"got {tuple(block.shape[1:])}"
            )
        if block.dtype != self.dtype:
            wider = np.result_type(self.dtype, block.dtype)
            if wider != self.dtype:
                self._promote(wider)
            block = block.astype(self.dtype)
        data = np.ascontiguousarray(block).tobytes()
        self.file.write(data)
        self.rows += len(block)
        if self.ahead is not None:
            if self.rows > self.ahead.expected:  # more rows than foreseen: deflated at save
                self._drop_ahead()
            else:
                self.ahead.feed(data)

    def _drop_ahead(self) -> None:
        if self.ahead is not None:
            self.ahead.close()
            self.ahead.path.unlink(missing_ok=True)
            self.ahead = None

    def precompressed(self) -> _Precompressed | None:
        """The member's stream deflated ahead, if it holds every row (else None)."""
        ahead = self.ahead
        if ahead is None or self.rows != ahead.expected:
            return None
        ahead.finish()
        self.ahead = None
        return _Precompressed(ahead.path)

    def _promote(self, dtype: np.dtype) -> None:
        """Rewrite the rows so far as ``dtype`` (np.asarray of all rows would have promoted)."""
        self._drop_ahead()  # its header and bytes were of the narrower type
        old, new = self.read(), self.path.with_suffix(".promoted")  # read() flushes: still open
        self.file.close()
        new.write_bytes(old.astype(dtype).tobytes())
        os.replace(new, self.path)
        self.dtype = np.dtype(dtype)
        self.file = open(self.path, "ab")  # noqa: SIM115

    def read(self, start: int = 0, count: int | None = None) -> np.ndarray:
        self.file.flush()
        per_row = int(np.prod(self.row_shape, dtype=np.int64)) * self.dtype.itemsize
        count = self.rows - start if count is None else count
        with open(self.path, "rb") as f:
            f.seek(start * per_row)
            data = np.fromfile(f, dtype=self.dtype, count=count * (per_row // self.dtype.itemsize))
        return data.reshape((count, *self.row_shape))

    def close(self) -> None:
        self.file.close()
        if self.ahead is not None:
            self.ahead.close()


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
        self._getter = None  # attrgetter of self._fields
        # dataclass-valued fields: field -> [(subfield, row shape)], once known
        self._subfields: dict[str, list[tuple[str, tuple[int, ...]]]] = {
            k: list(v.items()) for k, v in ALWAYS_WRITTEN.items()
        }
        self._leading_none: dict[str, int] = {}  # rows of None before the subfields were known
        self._plain: set[str] = set()
        self.ticks = 0
        self._expected: int | None = None
        #: members the last ``save`` wrote from their streams compressed during the run
        self.saved_ahead = 0
        self._finalizer = None

    # -- recording --------------------------------------------------------------------------
    def spool_beside(self, target: str | os.PathLike) -> None:
        """Spool in a hidden folder next to ``target`` (same disk: the final copy stays local).
        Takes effect if nothing has been spooled yet."""
        if self._dir is None:
            self._spool_parent = Path(target).resolve().parent

    def expect(self, ticks: int) -> None:
        """The run will record ``ticks`` ticks (a lockstep run's count, known ahead): each array
        is then compressed as its rows come, and ``save`` only writes the file (if the count
        was right; else it compresses as it would have). Takes effect before the first spool."""
        if not self._columns and ticks > 0:
            self._expected = int(ticks)

    def add_view(self, view, drone_mode: int, armed: bool) -> None:
        """The truth of the step ``view`` (a ``StepView``) shows: its full WorldState."""
        self.add(view.full(), drone_mode, armed)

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
        if self._fields is None:
            self._fields = tuple(f.name for f in dataclasses.fields(pending[0][0]))
            self._getter = operator.attrgetter(*self._fields)
        states, modes, armed = zip(*pending, strict=True)
        getter = self._getter
        if len(self._fields) == 1:  # attrgetter of one name gives the value, not a 1-tuple
            columns = [list(map(getter, states))]
        else:
            # one C call per tick for all fields, transposed in C: not a getattr per field and
            # tick in Python
            columns = zip(*map(getter, states), strict=True)
        for name, values in zip(self._fields, columns, strict=True):
            self._flush_field(name, list(values))
        self._append("drone_mode", np.asarray(modes))
        self._append("armed", np.asarray(armed))

    def _flush_field(self, name: str, values: list) -> None:
        if name not in self._plain and (
            name in self._subfields or any(v is None or dataclasses.is_dataclass(v) for v in values)
        ):
            self._flush_dataclass(name, values)
            return
        self._plain.add(name)
        # one conversion of the list: numpy stacks the tick's arrays (or numbers) as it would
        # their np.asarray each (same dtype, shape and values)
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
            for start in range(0, lead, SAVE_BLOCK_ROWS):
                # NaN rows for the ticks before the first sample, a block at a time
                self._append(col, np.full((min(SAVE_BLOCK_ROWS, lead - start), *shape), np.nan))
            rows = []
            nan_row = np.full(shape, np.nan)  # one for every None tick: np.asarray copies it
            for v in values:
                if v is None:
                    rows.append(nan_row)
                    continue
                try:
                    rows.append(np.asarray(getattr(v, sub), dtype=float))
                except (AttributeError, TypeError, ValueError) as err:
                    raise TruthError(f"truth: field {col}: expected numbers, got {err}") from None
            self._append(col, np.asarray(rows))

    def _append(self, name: str, block: np.ndarray) -> None:
        col = self._columns.get(name)
        if col is None:
            col = self._columns[name] = _Column(
                self._spool() / f"{len(self._columns):03d}.bin",
                block.dtype,
                block.shape[1:],
                self._expected,
            )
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
        return {n: self._columns[n].read() for n in self.names()}

    @property
    def rows(self) -> dict[str, np.ndarray]:
        """:meth:`arrays` (the name callers of the in-memory recorder used)."""
        return self.arrays()

    # -- truth.npz --------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """truth.npz at ``path``: the bytes ``np.savez_compressed(path, **self.arrays())`` would
        write, assembled a block of rows at a time, then renamed into place."""
        self.flush()
        self.saved_ahead = 0
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as raw:
                # np.savez_compressed's own settings (numpy/lib/_npyio_impl.py, _savez)
                with zipfile.ZipFile(raw, "w", zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
                    for name in self.names():
                        self._write_member(zf, name)
                raw.flush()
                os.fsync(raw.fileno())
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # as a plain open() would (mkstemp makes it 0600)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def _write_member(self, zf: zipfile.ZipFile, name: str) -> None:
        col = self._columns[name]
        col.file.flush()
        ahead = col.precompressed()
        with zf.open(name + ".npy", "w", force_zip64=True) as fid:
            if ahead is not None and hasattr(fid, "_compressor"):
                # the member's stream compressed during the run: zipfile still reads every byte
                # (its CRC, its size) and writes its headers, only the compressing is done
                fid._compressor = ahead
                self.saved_ahead += 1
            elif ahead is not None:
                ahead.flush()  # a zipfile without that hook: compressed as always
            fid.write(_npy_header(col.dtype, (col.rows, *col.row_shape)))
            for start in range(0, col.rows, SAVE_BLOCK_ROWS):
                n = min(SAVE_BLOCK_ROWS, col.rows - start)
                fid.write(col.read(start, n).tobytes())

    def close(self) -> None:
        """Close the spool files and remove the spool folder."""
        for col in self._columns.values():
            col.close()
        if self._finalizer is not None:
            self._finalizer()
