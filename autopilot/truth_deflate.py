"""truth.npz's compression done during the run, on another core, when its length is known.

Writing truth.npz is mostly deflate: about 40 ms for a 40 s paper-fuzzy run, every one of them
on the wall clock after the last tick. But a lockstep run knows how many ticks it will record,
and an ``.npy`` member of the archive is its header (which holds the row count) followed by the
rows in order: so each member's deflate stream can be built while the run goes, as the rows
reach the spool. zlib releases the GIL while it compresses, so a worker thread does it on the
second core while the run's one thread flies on.

:class:`DeflateAhead` keeps one raw deflate stream per column, with zipfile's settings for
``ZIP_DEFLATED`` (``zlib.compressobj(Z_DEFAULT_COMPRESSION, DEFLATED, -15)``), its output spooled
to a file beside the column's rows. Rows are handed over in batches (a compress call each, so
that the worker rarely waits for the GIL), in order, to a single worker. deflate's output does
not depend on how its input is split into calls (without flushes), so a finished stream is the
bytes zipfile would have produced from the same header and rows; :class:`Precompressed` then
stands in for zipfile's compressor while the member is written (zipfile still computes the CRC
and sizes from the rows passed through it).

A stream is given up, and that member compressed at save as before, when anything differs from
what was announced: another row count, a dtype widened during the run, a failed write.
"""

from __future__ import annotations

import io
import zlib
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

#: Bytes of rows (all columns) gathered before they go to the worker in one job: a job is a
#: compress call per column, and each call ends with the worker waiting for the GIL, up to the
#: interpreter's switch interval (5 ms) while the run's thread computes: few, large jobs
BATCH_BYTES = 256 * 1024
#: Over the last share of the announced rows every flush is a job, so that what is left to
#: compress when the run ends (with the run's thread waiting, the worker alone) is small
FINAL_SHARE = 0.1
#: Bytes of a stream's output kept in memory before they are written to its file (each write
#: is a wait for the GIL in the worker: few and large)
SPILL_BYTES = 4 << 20
#: Bytes of the finished stream handed to zipfile per compressor call (memory of ``save``)
READ_BYTES = 1 << 20


def npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    """The ``.npy`` header ``np.lib.format.write_array_header_1_0`` writes for a C-order array."""
    buf = io.BytesIO()
    header = {
        "descr": np.lib.format.dtype_to_descr(np.dtype(dtype)),
        "fortran_order": False,
        "shape": tuple(shape),
    }
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue()


class _Stream:
    """One member's deflate stream: its compressor, its output file, what it was built for."""

    def __init__(self, path: Path, dtype: np.dtype, rows: int, row_shape: tuple[int, ...]):
        self.path = path
        self.dtype = np.dtype(dtype)
        self.header = npy_header(self.dtype, (rows, *row_shape))
        self.compressor = zlib.compressobj(zlib.Z_DEFAULT_COMPRESSION, zlib.DEFLATED, -15)
        self.file = open(path, "wb")  # noqa: SIM115 - written by the worker until finish()
        self.pending: list[bytes] = [self.header]
        self._out: list[bytes] = []
        self._out_bytes = 0
        self.valid = True
        self.finished = False

    def feed(self, chunks: list[bytes]) -> None:
        """Worker side: compress ``chunks`` (in order) onto the stream's file."""
        if not self.valid:
            return
        try:
            out = self.compressor.compress(b"".join(chunks))
            self._out.append(out)
            self._out_bytes += len(out)
            if self._out_bytes >= SPILL_BYTES:
                self._spill()
        except (OSError, ValueError, zlib.error):
            self.valid = False

    def _spill(self) -> None:
        self.file.write(b"".join(self._out))
        self._out.clear()
        self._out_bytes = 0

    def finish(self) -> None:
        """Worker side: the stream's end (deflate's final block) and the file closed."""
        try:
            if self.valid:
                self._out.append(self.compressor.flush())
                self._spill()
        except (OSError, ValueError, zlib.error):
            self.valid = False
        finally:
            self.file.close()
            self.finished = True


class DeflateAhead:
    """Deflate streams of truth.npz's members built during the run (see the module doc)."""

    def __init__(self, rows: int):
        self.rows = int(rows)
        self._streams: dict[str, _Stream] = {}
        self._pending_bytes = 0
        self._jobs: list[Future] = []
        self._pool: ThreadPoolExecutor | None = None

    def open_column(self, name: str, path: Path, dtype: np.dtype, row_shape) -> None:
        """A new column: its stream starts with the header for ``rows`` rows."""
        self._streams[name] = _Stream(path, dtype, self.rows, tuple(row_shape))

    def give_up(self, name: str) -> None:
        """The column changed from what its stream was built for (its dtype widened)."""
        stream = self._streams.get(name)
        if stream is not None:
            stream.valid = False

    def add(self, name: str, data: bytes) -> None:
        """A column's next rows (C-order bytes, as written to its spool file)."""
        stream = self._streams.get(name)
        if stream is None or not stream.valid:
            return
        stream.pending.append(data)
        self._pending_bytes += len(data)

    def flushed(self, rows: int) -> None:
        """The recorder's flush is done, ``rows`` rows recorded so far: maybe a job."""
        if self._pending_bytes >= BATCH_BYTES or rows >= self.rows * (1.0 - FINAL_SHARE):
            self._submit(finish=False)

    def _submit(self, finish: bool) -> None:
        batch = []
        for stream in self._streams.values():
            if stream.pending:
                batch.append((stream, stream.pending))
                stream.pending = []
        self._pending_bytes = 0
        if not batch and not finish:
            return
        streams = list(self._streams.values()) if finish else []
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="truth-deflate")
        self._jobs.append(self._pool.submit(_run_job, batch, streams))

    def finished(self, name: str, rows: int, dtype: np.dtype) -> Path | None:
        """The finished stream's file for a member of ``rows`` rows of ``dtype``, or None when
        that member must be compressed as usual. Call :meth:`finish` first."""
        stream = self._streams.get(name)
        if stream is None or not (stream.valid and stream.finished):
            return None
        if rows != self.rows or np.dtype(dtype) != stream.dtype:
            return None
        return stream.path

    def finish(self) -> None:
        """Hand over the last rows, end every stream, wait for the worker."""
        self._submit(finish=True)
        for job in self._jobs:
            job.result()
        self._jobs.clear()

    def close(self) -> None:
        """Stop the worker (waiting for a job in progress) and close the streams' files."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for stream in self._streams.values():
            if not stream.file.closed:
                stream.file.close()


def _run_job(batch: list[tuple[_Stream, list[bytes]]], to_finish: list[_Stream]) -> None:
    for stream, chunks in batch:
        stream.feed(chunks)
    for stream in to_finish:
        stream.finish()


class Precompressed:
    """Stands in for zipfile's compressor of one member whose deflate stream is on disk.

    zipfile writes what ``compress`` and ``flush`` return, in order, as the member's data: any
    split of the finished stream gives the same bytes, so each call returns the next piece (at
    most ``READ_BYTES``, or as many bytes as it was handed), the rest at ``flush``."""

    def __init__(self, path: Path):
        self._file = open(path, "rb")  # noqa: SIM115 - closed at flush()

    def compress(self, data) -> bytes:
        return self._file.read(min(len(data), READ_BYTES))

    def flush(self) -> bytes:
        try:
            return self._file.read()
        finally:
            self._file.close()
