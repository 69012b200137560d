"""A child process forked to do a process's writing beside it, on the other core.

Used by the ground client for its run log (``tetherkite.mission.log_writer``) and by the
simulator for its ground truth (``tetherkite.harness.truth_writer``): the parent pickles each
message it hands over through a pipe and goes on; the child runs ``serve(message)`` on each, in
order, and acknowledges each numbered one on a second pipe with ``(seq, value)``, the value
``serve`` returned (a file's size, a row count). What to do with an unacknowledged message when
the child is gone is the user's to decide: the run log writes it itself, the truth fails loudly.

The child:

- is forked only where that is safe: POSIX with ``os.fork`` and no Python thread but the calling
  one (a forked child of a multi-threaded process may find a lock held forever), and not with
  ``TETHERKITE_WRITERS=inline`` (:func:`can_fork`);
- closes every descriptor but its pipes and those the user names (the parent's sockets: a port
  the parent closes is free at once), before the parent goes on;
- ignores SIGINT and SIGTERM (a Ctrl-C reaches the whole process group; the parent handles it and
  closes the pipe, which ends the child) and reads the pipe to its end: a parent killed outright
  leaves every message it had handed over served;
- runs no cycle collection (nothing of the parent's may be finalised in it: a World's ``__del__``
  would disconnect pybullet) and leaves by ``os._exit``: 0 once the pipe is closed and
  ``at_end`` has run, 1 after an exception, whose traceback it writes to stderr first.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import struct
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from typing import Any

#: environment variable: "inline" keeps every writer in its own process (no child is forked)
ENV = "TETHERKITE_WRITERS"
#: bytes asked for the pipe's buffer (Linux's F_SETPIPE_SZ; an unprivileged process may ask for
#: up to /proc/sys/fs/pipe-max-size, 1 MiB by default): the parent rarely waits for the child
PIPE_BYTES = 1 << 20
#: wall seconds a failing child has to finish its report before it is killed
REPORT_S = 2.0
_PROTOCOL = pickle.HIGHEST_PROTOCOL
_ACK = struct.Struct("<qq")  # (seq, value)


def can_fork() -> bool:
    """True where a writer process may be forked (see the module's docstring)."""
    if os.environ.get(ENV, "").strip().lower() == "inline":
        return False
    return hasattr(os, "fork") and threading.active_count() == 1


def started(make: Callable[[], Any], refused: str) -> Any | None:
    """``make()``, which forks a writer process; None where the fork fails (a process limit:
    the caller then writes inline), said on stderr by ``refused`` formatted with the error."""
    try:
        return make()
    except OSError as err:
        print(refused.format(err), file=sys.stderr)
        return None


class WriterProcess:
    """The forked child that runs ``serve`` on each message :meth:`send` hands it.

    ``keep``: descriptors the child keeps open (the files it writes); ``at_end``: run in the child
    once the pipe is closed and every message served."""

    def __init__(
        self,
        serve: Callable[[Any], int | None],
        keep: Iterable[int] = (),
        at_end: Callable[[], None] | None = None,
    ):
        self._seq = 0
        self._acks = b""  # bytes read from the child, not yet a whole acknowledgement
        self._got: list[tuple[int, int]] = []  # acknowledgements read, not yet returned
        self.closed = False
        data_r, data_w = os.pipe()
        ack_r, ack_w = os.pipe()
        try:
            import fcntl

            fcntl.fcntl(data_w, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        except (ImportError, AttributeError, OSError):
            pass  # the default buffer (64 KiB) only makes the parent wait for the child sooner
        keep = {data_r, ack_w, *keep}
        try:
            self.pid = os.fork()
        except OSError:  # no process to be had (a limit): the caller writes inline instead
            for fd in (data_r, data_w, ack_r, ack_w):
                os.close(fd)
            raise
        if self.pid == 0:  # the child: never returns
            _child_main(data_r, ack_w, keep, serve, at_end)
        os.close(data_r)
        os.close(ack_w)
        self._pipe = os.fdopen(data_w, "wb", buffering=0)
        self._ack_fd = ack_r
        # the child says it has let go of the parent's other descriptors (an ack of seq 0)
        ready = b""
        while len(ready) < _ACK.size:
            chunk = os.read(ack_r, _ACK.size - len(ready))
            if not chunk:
                break  # it died at once: the first send finds out
            ready += chunk
        os.set_blocking(ack_r, False)

    def send(self, message, acknowledged: bool = True) -> int | None:
        """Hand ``message`` to the child; its number (None if it is not to be acknowledged).
        A message that does not pickle raises before anything is written; OSError
        (BrokenPipeError): the child is gone."""
        seq = self._seq + 1 if acknowledged else None
        data = pickle.dumps((seq, message), _PROTOCOL)
        if acknowledged:
            self._seq = seq  # numbered once it pickled: the numbers sent have no gaps
        view = memoryview(data)
        while view:
            view = view[self._pipe.write(view) :]
        return seq

    def acks(self, block: bool = False) -> tuple[list[tuple[int, int]], bool]:
        """The ``(seq, value)`` pairs acknowledged since the last call, and whether the child's
        end is still open; ``block``: wait until it closes (the child has exited)."""
        open_ = True
        os.set_blocking(self._ack_fd, block)
        while True:
            try:
                chunk = os.read(self._ack_fd, 1 << 16)
            except BlockingIOError:
                break
            if not chunk:
                open_ = False
                break
            self._take(chunk)
        got, self._got = self._got, []
        return got, open_

    def wait_for(self, seq: int) -> int | None:
        """Wait until message ``seq`` is acknowledged: the value ``serve`` returned; None if
        the child ended first. The acknowledgements read on the way stay for :meth:`acks`."""
        os.set_blocking(self._ack_fd, True)
        while not any(s == seq for s, _ in self._got):
            chunk = os.read(self._ack_fd, 1 << 16)
            if not chunk:
                return None
            self._take(chunk)
        return next(value for s, value in self._got if s == seq)

    def _take(self, chunk: bytes) -> None:
        self._acks += chunk
        n = len(self._acks) // _ACK.size * _ACK.size
        self._got += _ACK.iter_unpack(self._acks[:n])
        self._acks = self._acks[n:]

    def finish(self, kill: bool = False) -> tuple[list[tuple[int, int]], str]:
        """Close the pipe and wait for the child (``kill``: one that does not exit within
        ``REPORT_S`` is killed); the acknowledgements it had left, and how it ended ("exit
        status 0" when all went well)."""
        if self.closed:
            return [], "closed"
        self.closed = True
        try:
            self._pipe.close()
        except OSError:
            pass
        status = self._reap(kill)
        got, _ = self.acks(block=True)  # the child has exited: its end is closed
        os.close(self._ack_fd)
        return got, status

    def _reap(self, kill: bool) -> str:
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


def _child_main(data_fd: int, ack_fd: int, keep: set[int], serve, at_end) -> None:
    """Serve messages until the pipe closes, acknowledging each numbered one; never returns."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        gc.disable()
        _close_all_but(keep)
        os.write(ack_fd, _ACK.pack(0, 0))  # ready
        acking = True
        with os.fdopen(data_fd, "rb") as pipe:
            while True:
                try:
                    # one unpickler per message: each was pickled with a memo of its own
                    seq, message = pickle.load(pipe)
                except EOFError:
                    break
                value = serve(message)
                if seq is not None and acking:
                    try:
                        os.write(ack_fd, _ACK.pack(seq, value or 0))
                    except OSError:  # the parent is gone: serve the rest all the same
                        acking = False
        if at_end is not None:
            at_end()
    except BaseException:  # noqa: BLE001 - reported on stderr, then the exit status says it
        code = 1
        try:
            os.write(2, ("writer process:\n" + traceback.format_exc()).encode())
        except OSError:
            pass
    os._exit(code)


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
