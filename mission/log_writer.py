"""The run log's rows formatted and written by a helper process, beside the flight, not in it.

Formatting log.csv's cells and explain.jsonl's explanations is ~90 us of a lockstep tick's ~1 ms
of CPU (bench/tick_parts.py), all of it after the tick's decisions. A :class:`LogWriterProcess`
is a child forked when the run log is opened: the client hands it each batch of kept values
(``tetherkite.mission.runlog._BufferedLog``), pickled, through a pipe; the child formats them with
the very functions the client would run (so the files are the same bytes) and writes and flushes
the files on the other core while the client flies on. Handing a batch over costs the client
~8 us a tick (pickling), against the ~90 us of formatting it no longer does.

The pipe carries ``(seq, kind, payload)``: ``kind`` "csv" or "jsonl" and a batch of that log's
items (rows of cells; ``(t, explanation)`` pairs), or its text when an item would not pickle
(then formatted by the client, in order); or ``(None, "fuzzy", (key, system))``, a compiled fuzzy
system (``CompiledFuzzy``) the first time an explanation refers to it: an explanation
(``TickExplanation``) goes as its numbers and its systems' keys. After writing and flushing a
batch the child acknowledges it on a second pipe with the batch's ``seq`` and the file's size.

Faults, no row lost:

- The child ignores SIGINT and SIGTERM (the client handles them and closes its logs, which ends
  the child) and drains the pipe to its end: a client killed outright (SIGKILL) leaves every
  batch it had handed over written, so the files lose what they would in one process (the rows
  of at most the last ``FLUSH_EVERY_S``, not yet handed over).
- The client keeps each batch until it is acknowledged. A child that dies or fails (killed,
  out of memory, an exception: its traceback is on stderr) is noticed at the next hand-over or at
  ``close``: the client cuts each file back to the size of its last acknowledged batch (a half-
  written row goes), writes the unacknowledged batches itself, says so on stderr and formats the
  logs itself from then on.

The child is forked only where that is safe: POSIX with ``os.fork``, and no Python thread but the
calling one (a forked child of a multi-threaded process may find a lock held forever). Elsewhere
(a Dask worker's threads, Windows) and with ``TETHERKITE_LOG_WRITER=inline`` the client formats
the logs itself, as it always could; in a sweep that fills every core that is also the cheaper
choice in CPU.
"""

from __future__ import annotations

import collections
import gc
import os
import pickle
import signal
import struct
import sys
import threading
import time
import traceback

from tetherkite.mission.explain import TickExplanation

#: environment variable: "inline" formats the run log in the client's own process
ENV = "TETHERKITE_LOG_WRITER"
#: bytes asked for the pipe's buffer (Linux's F_SETPIPE_SZ; an unprivileged process may ask for
#: up to /proc/sys/fs/pipe-max-size, 1 MiB by default): the client rarely waits for the child
PIPE_BYTES = 1 << 20
_PROTOCOL = pickle.HIGHEST_PROTOCOL
#: wall seconds a failing child has to finish its report before it is killed
REPORT_S = 2.0
_ACK = struct.Struct("<qq")  # (seq, the file's size once the batch is written)


def can_fork() -> bool:
    """True where a log writer process may be forked (see the module's docstring)."""
    if os.environ.get(ENV, "").strip().lower() == "inline":
        return False
    return hasattr(os, "fork") and threading.active_count() == 1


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
        self._seq = 0
        self._unacked: collections.deque = collections.deque()  # (seq, kind, items)
        self._acks = b""
        self._size: dict[str, int] = {}  # each file's size as last acknowledged
        for kind, log in logs.items():
            log._file.flush()
            self._size[kind] = os.lseek(log._file.fileno(), 0, os.SEEK_CUR)
        data_r, data_w = os.pipe()
        ack_r, ack_w = os.pipe()
        try:
            import fcntl

            fcntl.fcntl(data_w, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        except (ImportError, AttributeError, OSError):
            pass  # the default buffer (64 KiB) only makes the client wait for the child sooner
        keep = {data_r, ack_w, *(log._file.fileno() for log in logs.values())}
        self.pid = os.fork()
        if self.pid == 0:  # the child: never returns
            _child_main(data_r, ack_w, logs, keep)
        os.close(data_r)
        os.close(ack_w)
        self._pipe = os.fdopen(data_w, "wb", buffering=0)
        self._ack_fd = ack_r
        # the child says it has let go of the client's other descriptors: a socket the client
        # closes from now on is closed (its port free at once), not held open by the child
        ready = b""
        while len(ready) < _ACK.size:
            chunk = os.read(ack_r, _ACK.size - len(ready))
            if not chunk:
                break  # it died at once: the first hand-over finds out and recovers
            ready += chunk
        os.set_blocking(ack_r, False)

    # -- the client's side -------------------------------------------------------------------
    def send(self, kind: str, items: list) -> None:
        """Hand a batch of ``kind``'s items to the child (or, once it has failed, format it
        here)."""
        if self.failed is not None:
            self.logs[kind]._format(items)
            return
        self._read_acks()
        seq = self._seq = self._seq + 1
        try:
            try:
                payload = [(t, self._wire(e)) for t, e in items] if kind == "jsonl" else items
                data = pickle.dumps((seq, kind, payload), _PROTOCOL)
            except (pickle.PicklingError, TypeError, AttributeError):
                # a value that does not pickle (an explanation of some other kind): its text,
                # formatted here, keeps the file's order
                data = pickle.dumps((seq, kind, self.logs[kind]._text(items)), _PROTOCOL)
            self._unacked.append((seq, kind, items))
            self._write(data)
        except OSError as err:  # BrokenPipeError: the child is gone
            self._recover(f"{type(err).__name__}: {err}")

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[self._pipe.write(view) :]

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
                self._write(pickle.dumps((None, "fuzzy", (key, compiled)), _PROTOCOL))
                self._fuzzy[id(compiled)] = key
                self._held.append(compiled)
            axes[name] = (key, *axis[1:])
        return _WireExplanation(axes, expl.top)

    def _read_acks(self) -> bool:
        """Take in the acknowledgements the child has written; False once its end is closed."""
        open_ = True
        while True:
            try:
                chunk = os.read(self._ack_fd, 1 << 16)
            except BlockingIOError:
                break
            if not chunk:
                open_ = False
                break
            self._acks += chunk
        n = len(self._acks) // _ACK.size
        if n:
            unacked, size = self._unacked, self._size
            for seq, end in _ACK.iter_unpack(self._acks[: n * _ACK.size]):
                while unacked and unacked[0][0] <= seq:
                    done = unacked.popleft()
                    if done[0] == seq:
                        size[done[1]] = end
            self._acks = self._acks[n * _ACK.size :]
        return open_

    def _recover(self, why: str) -> None:
        """The child is gone: its unacknowledged batches written here, the logs formatted here
        from now on."""
        try:
            self._pipe.close()
        except OSError:
            pass
        status = self._reap(kill=True)
        os.set_blocking(self._ack_fd, True)
        while self._read_acks():  # what it acknowledged before it went
            pass
        os.close(self._ack_fd)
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

    def _reap(self, kill: bool) -> str:
        """Wait for the child; with ``kill``, a failing child has ``REPORT_S`` to finish its
        report on stderr and exit, then it is killed."""
        try:
            if kill:
                deadline = time.monotonic() + REPORT_S
                pid, status = os.waitpid(self.pid, os.WNOHANG)
                while pid == 0 and time.monotonic() < deadline:
                    time.sleep(0.005)
                    pid, status = os.waitpid(self.pid, os.WNOHANG)
                if pid == 0:
                    os.kill(self.pid, signal.SIGKILL)
                    _, status = os.waitpid(self.pid, 0)
            else:
                _, status = os.waitpid(self.pid, 0)
        except ChildProcessError:
            return "already reaped"
        if os.WIFSIGNALED(status):
            return f"killed by signal {os.WTERMSIG(status)}"
        return f"exit status {os.waitstatus_to_exitcode(status)}"

    def close(self) -> None:
        """End of the logs: the child writes what it has and exits (what it could not write, the
        client writes); the logs are formatted in this process from then on."""
        if self.failed is None:
            try:
                self._pipe.close()
            except OSError:
                pass
            os.set_blocking(self._ack_fd, True)
            while self._read_acks():
                pass
            status = self._reap(kill=False)
            if status != "exit status 0" or self._unacked:
                self._recover(status)
            else:
                os.close(self._ack_fd)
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


# -- the child's side -------------------------------------------------------------------------
def _child_main(data_fd: int, ack_fd: int, logs: dict, keep: set[int]) -> None:
    """Read batches until the pipe closes, write and acknowledge each at once; never returns."""
    code = 0
    try:
        # the client handles these and then closes the pipe; the child must outlive them
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        # nothing the client left must be finalised here (a World's __del__ would disconnect
        # pybullet): no collection, and os._exit at the end
        gc.disable()
        _close_all_but(keep)  # the client's other descriptors (sockets, files) are not its own
        os.write(ack_fd, _ACK.pack(0, 0))  # ready (seq 0: no batch)
        fuzzy: dict[int, object] = {}
        acking = True
        with os.fdopen(data_fd, "rb") as pipe:
            while True:
                try:
                    # one unpickler per message: each was pickled with a memo of its own
                    seq, kind, payload = pickle.load(pipe)
                except EOFError:
                    break
                if seq is None:  # a fuzzy system for the explanations to come
                    key, compiled = payload
                    fuzzy[key] = compiled
                    continue
                log = logs[kind]
                if type(payload) is not str:
                    if kind == "jsonl":
                        payload = [(t, _rebuilt(e, fuzzy)) for t, e in payload]
                    payload = log._text(payload)
                log._file.write(payload)
                log._file.flush()
                if acking:
                    end = os.lseek(log._file.fileno(), 0, os.SEEK_CUR)
                    try:
                        os.write(ack_fd, _ACK.pack(seq, end))
                    except OSError:  # the client is gone: write the rest all the same
                        acking = False
        for log in logs.values():
            log._file.close()
    except BaseException:  # noqa: BLE001 - reported on stderr, then the exit status says it
        code = 1
        try:
            os.write(2, ("mission: log writer process:\n" + traceback.format_exc()).encode())
        except OSError:
            pass
    os._exit(code)


def _rebuilt(expl, fuzzy: dict):
    if type(expl) is not _WireExplanation:
        return expl
    axes = {name: (fuzzy[axis[0]], *axis[1:]) for name, axis in expl.axes.items()}
    return TickExplanation(axes, expl.top)


def _close_all_but(keep: set[int]) -> None:
    """Close every descriptor above stderr that is not in ``keep``: those open, where the system
    lists them (/proc/self/fd), else every number up to the limit."""
    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except (OSError, ValueError):
        try:
            limit = os.sysconf("SC_OPEN_MAX")
        except (AttributeError, ValueError, OSError):
            limit = 1024
        fds = range(3, limit)
    for fd in fds:
        if fd > 2 and fd not in keep:
            try:
                os.close(fd)
            except OSError:
                pass  # the listing's own descriptor, already closed
