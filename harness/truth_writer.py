"""The ground truth recorded by a helper process, beside the simulation, not in it.

Recording a control tick's truth is ~36 us of a lockstep tick's ~1 ms of CPU
(bench/tick_parts.py): the full WorldState built for it (the tether's momentum walk, the
snapshot's arrays), then the recorder's stacking and spooling. A :class:`TruthProcess` is a child
forked with a lockstep simulator (``tetherkite.common.writer_process``: where and how) that
holds the :class:`tetherkite.harness.truth.TruthRecorder` and the world as it was at the fork (its
tether's constants, which the momentum walk needs; the child never calls pybullet). Every
``BATCH_TICKS`` ticks the simulator hands it the ticks' steps as plain data
(``World.portable``: the floats the step left, ~130 a tick, pickled); the child builds each
WorldState from them (``World.view_of``: the same function of the same numbers, so the same bits)
and records it, and writes truth.npz when asked (``save``): the same bytes as in one process.

Truth is what a run is judged on, so nothing is guessed when the child is gone: a child that
dies or fails (killed, out of memory, an exception, its traceback on stderr) makes the simulator
raise :class:`tetherkite.harness.truth.TruthError` at its next hand-over or at ``save``, and
the run is reported as failed (the simulator's exit code), never judged on part of its truth. A
simulator killed outright leaves the child to record what it was handed, then to remove its
spool and exit: as in one process, no truth.npz is written but by ``save``.
"""

from __future__ import annotations

import os
import tempfile
import weakref

import numpy as np

from tetherkite.common.writer_process import WriterProcess
from tetherkite.harness.truth import CHUNK_TICKS, TruthError, TruthRecorder

#: ticks handed to the child at a time (~35 kB of pickle: within the pipe's buffer)
BATCH_TICKS = 50


class TruthProcess:
    """:class:`TruthRecorder`'s interface (``add_view``, ``spool_beside``, ``save``,
    ``arrays``/``rows``, ``close``, ``ticks``) over a forked child that records the truth of
    ``world``'s steps."""

    def __init__(self, world, chunk_ticks: int = CHUNK_TICKS):
        self._world = world
        self._pending: list[tuple] = []
        self.ticks = 0
        self.saved_ahead = 0  # members of the last truth.npz compressed during the run
        self._closed = False
        self._lost: str | None = None  # why the child is gone, once it is
        recorder = TruthRecorder(chunk_ticks=chunk_ticks)

        def serve(message) -> int:
            op, arg = message
            if op == "ticks":
                view_of = world.view_of
                for portable, drone_mode, armed in arg:
                    recorder.add(view_of(portable).full(), drone_mode, armed)
                return recorder.ticks
            if op == "spool_beside":
                recorder.spool_beside(arg)
            elif op == "expect":
                recorder.expect(arg)
            elif op == "save":
                recorder.save(arg)
                return recorder.saved_ahead
            elif op == "arrays":
                np.savez(arg, **recorder.arrays())
            else:
                raise ValueError(f"truth writer: unknown request {op!r}")
            return 0

        self._proc = WriterProcess(serve, at_end=recorder.close)
        # a simulator dropped without close(): the child is ended when this is collected (or at
        # exit), not left waiting for its pipe to close
        self._finalizer = weakref.finalize(self, self._proc.finish)

    def add_view(self, view, drone_mode: int, armed: bool) -> None:
        """The truth of the step ``view`` shows (the simulator's current one)."""
        self._pending.append((self._world.portable(view), drone_mode, bool(armed)))
        self.ticks += 1
        if len(self._pending) >= BATCH_TICKS:
            self.flush()

    def flush(self) -> None:
        """Hand the ticks kept here to the child."""
        pending, self._pending = self._pending, []
        if pending:
            self._request("ticks", pending)

    def spool_beside(self, target: str | os.PathLike) -> None:
        self._request("spool_beside", target)

    def expect(self, ticks: int) -> None:
        """``TruthRecorder.expect``: the child then compresses truth.npz as the run goes, on
        its core, and ``save`` only writes it."""
        self._request("expect", int(ticks))

    def save(self, path: str | os.PathLike) -> None:
        """truth.npz at ``path`` (``TruthRecorder.save``), written by the child; returns once it
        is in place."""
        self.flush()
        self.saved_ahead = self._request("save", os.fspath(path), wait=True)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array recorded so far (``TruthRecorder.arrays``), from the child."""
        self.flush()
        fd, tmp = tempfile.mkstemp(prefix="truth-arrays-", suffix=".npz")
        os.close(fd)
        try:
            self._request("arrays", tmp, wait=True)
            with np.load(tmp) as data:
                return {name: data[name] for name in data.files}
        finally:
            os.unlink(tmp)

    @property
    def rows(self) -> dict[str, np.ndarray]:
        return self.arrays()

    def _request(self, op: str, arg, wait: bool = False) -> int | None:
        """Hand the child a request; with ``wait``, wait for it to be done: what it returned."""
        if self._lost is not None:
            raise TruthError(self._lost)
        if self._closed:
            raise TruthError(f"truth: {op} after close")
        try:
            seq = self._proc.send((op, arg))
        except OSError as err:  # BrokenPipeError: the child is gone
            self._failed(f"{type(err).__name__}: {err}")
        if not wait:
            return None
        value = self._proc.wait_for(seq)
        if value is None:
            self._failed("it ended before it was done")
        return value

    def _failed(self, why: str):
        self._closed = True
        self._finalizer.detach()
        _, status = self._proc.finish(kill=True)
        self._lost = (
            f"truth writer process stopped ({why}; {status}): the run's truth is lost "
            "(the process's stderr says why)"
        )
        raise TruthError(self._lost)

    def close(self) -> None:
        """The child removes its spool and exits (what was not saved is gone, as with
        ``TruthRecorder.close``)."""
        if self._closed:
            return
        self._closed = True
        self._pending = []
        self._finalizer.detach()
        _, status = self._proc.finish()
        if status != "exit status 0":
            raise TruthError(f"truth writer process: {status} (its stderr says why)")
