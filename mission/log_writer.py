"""The run log's rows formatted and written by a helper process, beside the flight, not in it.

Formatting log.csv's cells and explain.jsonl's explanations is ~90 us of a lockstep tick's ~1 ms
of CPU (bench/tick_parts.py), all of it after the tick's decisions. A :class:`LogWriterProcess`
is a child forked when the run log is opened (``tetherkite.common.writer_process``: where and
how): the client hands it each batch of kept values (``tetherkite.mission.runlog._BufferedLog``),
pickled; the child formats them with the very functions the client would run (so the files are
the same bytes) and writes and flushes the files on the other core while the client flies on.
Handing a batch over costs the client ~8 us a tick (pickling), against the ~90 us of formatting
it no longer does.

Messages: ``(kind, payload)``, ``kind`` "csv" or "jsonl" and a batch of that log's items (rows of
cells; ``(t, explanation)`` pairs), or its text when an item would not pickle (then formatted by
the client, in order), acknowledged with the file's size once written and flushed; and
``("fuzzy", (key, system))``, a compiled fuzzy system (``CompiledFuzzy``) the first time an
explanation refers to it: an explanation (``TickExplanation``) goes as its numbers and its
systems' keys.

Faults, no row lost:

- A client killed outright (SIGKILL) leaves every batch it had handed over written, so the files
  lose what they would in one process (the rows of at most the last ``FLUSH_EVERY_S``, not yet
  handed over).
- The client keeps each batch until it is acknowledged. A child that dies or fails (killed,
  out of memory, an exception: its traceback is on stderr) is noticed at the next hand-over or at
  ``close``: the client cuts each file back to the size of its last acknowledged batch (a half-
  written row goes), writes the unacknowledged batches itself, says so on stderr and formats the
  logs itself from then on.

Where no child may be forked (a Dask worker's threads, Windows, ``TETHERKITE_WRITERS=inline``) the
client formats the logs itself, as it always could; in runs that fill every core that is also the
cheaper choice in CPU.
"""

from __future__ import annotations

import collections
import os
import pickle
import sys

from tetherkite.common.writer_process import WriterProcess
from tetherkite.mission.explain import TickExplanation


class LogWriterProcess:
    """The child that formats and writes the logs in ``logs`` (kind -> ``_BufferedLog``).

    Fork it once the logs' files are open with their headers written; then :meth:`send` each
    batch and :meth:`close` at the end. The client's file objects stay open and are not written
    again by the client, unless the child fails (``failed`` then says why)."""

    def __init__(self, logs: dict):
        self.logs = logs
        self.failed: str | None = None
        self._fuzzy: dict[int, int] = {}  # id of a compiled system -> its key
        self._held: list = []  # the systems sent, kept alive so that their ids stay theirs
        self._unacked: collections.deque = collections.deque()  # (seq, kind, items)
        self._size: dict[str, int] = {}  # each file's size as last acknowledged
        for kind, log in logs.items():
            log._file.flush()
            self._size[kind] = os.lseek(log._file.fileno(), 0, os.SEEK_CUR)
        fuzzy: dict[int, object] = {}  # the child's: key -> compiled system

        def serve(message) -> int | None:
            kind, payload = message
            if kind == "fuzzy":
                key, compiled = payload
                fuzzy[key] = compiled
                return None
            log = logs[kind]
            if type(payload) is not str:
                if kind == "jsonl":
                    payload = [(t, _rebuilt(e, fuzzy)) for t, e in payload]
                payload = log._text(payload)
            log._file.write(payload)
            log._file.flush()
            return os.lseek(log._file.fileno(), 0, os.SEEK_CUR)

        def at_end() -> None:
            for log in logs.values():
                log._file.close()

        keep = [log._file.fileno() for log in logs.values()]
        self._proc = WriterProcess(serve, keep, at_end)

    @property
    def pid(self) -> int:
        return self._proc.pid

    # -- the client's side -------------------------------------------------------------------
    def send(self, kind: str, items: list) -> None:
        """Hand a batch of ``kind``'s items to the child (or, once it has failed, format it
        here)."""
        if self.failed is not None:
            self.logs[kind]._format(items)
            return
        self._take(self._proc.acks()[0])
        try:
            try:
                payload = [(t, self._wire(e)) for t, e in items] if kind == "jsonl" else items
                seq = self._proc.send((kind, payload))
            except (pickle.PicklingError, TypeError, AttributeError):
                # a value that does not pickle (an explanation of some other kind): its text,
                # formatted here, keeps the file's order
                seq = self._proc.send((kind, self.logs[kind]._text(items)))
            self._unacked.append((seq, kind, items))
        except OSError as err:  # BrokenPipeError: the child is gone
            self._unacked.append((None, kind, items))
            acks, status = self._proc.finish(kill=True)
            self._take(acks)  # what it acknowledged before it went
            self._recover(f"{type(err).__name__}: {err}", status)

    def _wire(self, expl):
        """An explanation as the pipe carries it: a TickExplanation's numbers and its systems'
        keys (each system sent once, before the first batch that refers to it)."""
        if type(expl) is not TickExplanation:
            return expl
        axes = {}
        for name, axis in expl._axes.items():
            compiled = axis[0]
            key = self._fuzzy.get(id(compiled))
            if key is None:
                key = len(self._held)
                self._proc.send(("fuzzy", (key, compiled)), acknowledged=False)
                self._fuzzy[id(compiled)] = key
                self._held.append(compiled)
            axes[name] = (key, *axis[1:])
        return _WireExplanation(axes, expl.top)

    def _take(self, acks: list[tuple[int, int]]) -> None:
        """Forget the batches acknowledged, keep each file's size as of its last one."""
        unacked, size = self._unacked, self._size
        for seq, end in acks:
            while unacked and unacked[0][0] is not None and unacked[0][0] <= seq:
                done = unacked.popleft()
                if done[0] == seq:
                    size[done[1]] = end

    def _recover(self, why: str, status: str) -> None:
        """The child is gone (``status``: how it ended): its unacknowledged batches written here,
        the logs formatted here from now on."""
        self.failed = f"{why} ({status})"
        rows = 0
        for kind, log in self.logs.items():
            log._file.flush()
            os.ftruncate(log._file.fileno(), self._size[kind])  # a half-written row goes
            log._file.seek(self._size[kind])
        while self._unacked:
            _, kind, items = self._unacked.popleft()
            self.logs[kind]._format(items)
            rows += len(items) if kind == "csv" else 0
        for log in self.logs.values():
            log._file.flush()
        print(
            f"mission: the log writer process stopped ({self.failed}); the client wrote the "
            f"{rows} log.csv rows it had not confirmed and writes log.csv and explain.jsonl "
            "itself from here",
            file=sys.stderr,
        )

    def close(self) -> None:
        """End of the logs: the child writes what it has and exits (what it could not write, the
        client writes); the logs are formatted in this process from then on."""
        if self.failed is None:
            acks, status = self._proc.finish()
            self._take(acks)
            if status != "exit status 0" or self._unacked:
                self._recover("at close", status)
            else:
                self.failed = "closed"
        for log in self.logs.values():
            log.hand_to(None)


class _WireExplanation:
    """A TickExplanation on its way through the pipe: its axes with keys for their systems."""

    __slots__ = ("axes", "top")

    def __init__(self, axes: dict, top):
        self.axes, self.top = axes, top

    def __reduce__(self):
        return (_WireExplanation, (self.axes, self.top))


def _rebuilt(expl, fuzzy: dict):
    if type(expl) is not _WireExplanation:
        return expl
    axes = {name: (fuzzy[axis[0]], *axis[1:]) for name, axis in expl.axes.items()}
    return TickExplanation(axes, expl.top)
