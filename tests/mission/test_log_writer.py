"""The run log written by a helper process (tetherkite.mission.log_writer): the same bytes as in
one process, and no row lost when either side dies.

Real forks, pipes and signals; the rows are those a flight logs plus the odd cells the CSV
formatter and the JSON encoder must treat specially, and explanations of the paper's fuzzy
systems.
"""

import math
import os
import signal
import socket
import textwrap
import threading
import time
from collections.abc import Mapping

import numpy as np
import pytest

from tests.helpers.processes import killed_leaving_a_child
from tetherkite.common import writer_process
from tetherkite.mission import runlog
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.explain import TickExplanation
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy
from tetherkite.mission.fuzzy_rules import axis_tables

N = len(runlog.CSV_COLUMNS)


def _systems():
    cfg = ControllerConfig()
    return [CompiledFuzzy(axis_tables(a, getattr(cfg, a))) for a in ("pitch", "yaw")]


class _Opaque(Mapping):
    """An explanation of some other kind that does not pickle (it holds a lock)."""

    def __init__(self, d):
        self._d, self._lock = d, threading.Lock()

    def __getitem__(self, k):
        return self._d[k]

    def __iter__(self):
        return iter(self._d)

    def __len__(self):
        return len(self._d)


def _ticks(n, seed=7):
    """n ticks of (row, explanation): floats of a flight, odd cells now and then, and the
    explanations of both fuzzy systems (with and without the controller's kept parts), dicts
    with non-finite numbers, None and unpicklable ones."""
    rng = np.random.default_rng(seed)
    pitch, yaw = _systems()
    out = []
    for k in range(n):
        t = k / 50
        row = [t, "OFFBOARD", True] + rng.normal(0, 3, N - 3).tolist()
        if k % 17 == 3:
            row[5:12] = [math.nan, None, -0.0, math.inf, np.float64(0.1), np.float32(0.2), 7]
        if k % 41 == 5:
            row[1], row[2] = 'LO,"ITER"', np.True_
        a, b = float(rng.uniform(-6, 6)), float(rng.uniform(-12, 12))
        if k % 5 == 0:
            expl = TickExplanation(
                {
                    "pitch": (pitch, (a, b), pitch.evaluate(a, b)),
                    "yaw": (yaw, (b, a), yaw.evaluate(b, a)),
                }
            )
        elif k % 5 == 1:
            op, parts_p = pitch.evaluate_parts(a, b)
            oy, parts_y = yaw.evaluate_parts(b, a)
            expl = TickExplanation(
                {"pitch": (pitch, (a, b), op, parts_p), "yaw": (yaw, (b, a), oy, parts_y)}
            )
        elif k % 5 == 2:
            expl = {"pitch": {"x": math.nan, "y": [1.5, math.inf]}, "yaw": None}
        elif k % 5 == 3:
            expl = None
        else:
            expl = _Opaque({"pitch": {"a": a}}) if k % 10 == 4 else {"yaw": {"b": np.float64(b)}}
        out.append((row, expl))
    return out


def _write(folder, ticks, writer, **kw):
    log = runlog.RunLog(folder, writer=writer, **kw)
    for row, expl in ticks:
        log.csv.write_values(list(row))
        log.explain.write_explanation(row[0], expl)
    return log


def _files(folder):
    return [(folder / name).read_bytes() for name in ("log.csv", "explain.jsonl")]


def test_the_process_writes_the_bytes_written_in_one_process(tmp_path):
    ticks = _ticks(700)
    one, two = tmp_path / "inline", tmp_path / "process"
    one.mkdir(), two.mkdir()
    _write(one, ticks, "inline").close()
    log = _write(two, ticks, "process")
    assert log.writer is not None and log.writer.pid > 0
    log.close()
    assert log.writer.failed == "closed"
    csv_bytes, jsonl_bytes = _files(two)
    assert [csv_bytes, jsonl_bytes] == _files(one)
    assert csv_bytes.count(b"\r\n") == 701 and jsonl_bytes.count(b"\n") == 700
    # every batch went through the pipe (none formatted by the client but the unpicklable)
    assert not log.writer._unacked


def test_a_killed_writer_loses_no_row(tmp_path, capfd):
    ticks = _ticks(900, seed=11)
    one, two = tmp_path / "inline", tmp_path / "process"
    one.mkdir(), two.mkdir()
    _write(one, ticks, "inline").close()
    log = _write(two, ticks[:400], "process")
    os.kill(log.writer.pid, signal.SIGKILL)  # wherever it is: mid-batch, or idle
    time.sleep(0.05)
    for row, expl in ticks[400:]:
        log.csv.write_values(list(row))
        log.explain.write_explanation(row[0], expl)
    log.close()
    assert _files(two) == _files(one)
    err = capfd.readouterr().err
    assert "the log writer process stopped" in err and "killed by signal 9" in err


def test_a_writer_that_fails_leaves_its_rows_to_the_client(tmp_path, capfd, monkeypatch):
    # the child formats with the logs' own _text: one that raises on its 3rd batch kills it
    ticks = _ticks(400, seed=13)
    one, two = tmp_path / "inline", tmp_path / "process"
    one.mkdir(), two.mkdir()
    _write(one, ticks, "inline").close()
    calls = {"n": 0}
    real = runlog.CsvLog._text

    def flaky(self, items):
        calls["n"] += 1
        if calls["n"] == 3 and os.getpid() != parent:
            raise RuntimeError("disk on fire")
        return real(self, items)

    parent = os.getpid()
    monkeypatch.setattr(runlog.CsvLog, "_text", flaky)
    _write(two, ticks, "process").close()
    assert _files(two) == _files(one)
    err = capfd.readouterr().err
    assert "disk on fire" in err and "exit status 1" in err


def test_a_batch_written_but_not_acknowledged_is_not_written_twice(tmp_path, monkeypatch):
    # the child dies after writing its 3rd log.csv batch, before saying so: the client cuts the
    # file back to the 2nd and writes the 3rd itself (once)
    ticks = _ticks(300, seed=17)
    one, two = tmp_path / "inline", tmp_path / "process"
    one.mkdir(), two.mkdir()
    _write(one, ticks, "inline").close()
    parent, real = os.getpid(), writer_process._ACK

    class DiesBeforeTheThirdAck:
        size = real.size
        iter_unpack = real.iter_unpack

        @staticmethod
        def pack(seq, end):
            if os.getpid() != parent and seq == 5:  # batches go csv, jsonl, csv, jsonl, csv
                os._exit(3)
            return real.pack(seq, end)

    monkeypatch.setattr(writer_process, "_ACK", DiesBeforeTheThirdAck)
    _write(two, ticks, "process").close()
    assert _files(two) == _files(one)


def test_a_killed_client_leaves_what_it_handed_over_on_disk(tmp_path):
    # a client process hands 3 batches over, then dies by SIGKILL with one batch pending
    script = textwrap.dedent(
        """
        import os, signal, sys
        from tetherkite.mission import runlog
        log = runlog.RunLog(sys.argv[1], flush_every=1e9, writer="process")
        n = len(runlog.CSV_COLUMNS)
        for k in range(3 * runlog.BATCH_ROWS + 7):
            log.csv.write_values([k / 50, "OFFBOARD", True] + [k * 0.25] * (n - 3))
            log.explain.write_explanation(k / 50, None)
        print(log.writer.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    killed_leaving_a_child(script, tmp_path, timeout=60)
    rows = (tmp_path / "log.csv").read_text().splitlines()
    lines = (tmp_path / "explain.jsonl").read_text().splitlines()
    assert len(rows) == 1 + 3 * runlog.BATCH_ROWS  # the 3 batches handed over, not the 7 kept
    assert len(lines) == 3 * runlog.BATCH_ROWS
    assert rows[-1].startswith(f"{(3 * runlog.BATCH_ROWS - 1) / 50!r},OFFBOARD,1,")


def test_the_writer_ignores_the_signals_the_client_handles(tmp_path):
    log = _write(tmp_path, _ticks(120), "process")
    os.kill(log.writer.pid, signal.SIGINT)
    os.kill(log.writer.pid, signal.SIGTERM)
    time.sleep(0.05)
    log.close()
    assert log.writer.failed == "closed"  # exit status 0, every batch acknowledged
    assert len((tmp_path / "log.csv").read_text().splitlines()) == 121


def test_the_writer_holds_none_of_the_clients_sockets(tmp_path):
    # a port the client had open when it forked is free as soon as the client closes it
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    log = runlog.RunLog(tmp_path, writer="process")
    sock.close()
    again = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        again.bind(("127.0.0.1", port))  # EADDRINUSE if the child still held it
    finally:
        again.close()
        log.close()


def test_forked_only_where_it_is_safe(tmp_path, monkeypatch):
    with monkeypatch.context() as m:  # whatever threads earlier tests left running
        m.setattr(threading, "active_count", lambda: 1)
        assert writer_process.can_fork()
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert not writer_process.can_fork()
        log = runlog.RunLog(tmp_path, writer="auto")
        assert log.writer is None  # formatted inline
        log.close()
    finally:
        stop.set()
        thread.join()
    monkeypatch.setenv(writer_process.ENV, "inline")
    assert not writer_process.can_fork()
    monkeypatch.delenv(writer_process.ENV)
    with pytest.raises(ValueError, match="writer: expected one of auto, process, inline"):
        runlog.RunLog(tmp_path, writer="thread")


def test_no_process_to_be_had_means_inline(tmp_path, monkeypatch, capfd):
    # a process limit (fork's EAGAIN): the run log is written inline, no descriptor leaks
    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    before = len(os.listdir("/proc/self/fd"))
    monkeypatch.setattr(os, "fork", no_fork)
    monkeypatch.setattr(runlog, "can_fork", lambda: True)
    log = _write(tmp_path, _ticks(60), "auto")
    assert log.writer is None
    log.close()
    assert len(os.listdir("/proc/self/fd")) == before
    assert "no log writer process" in capfd.readouterr().err
    assert len((tmp_path / "log.csv").read_text().splitlines()) == 61
    (tmp_path / "asked").mkdir()
    with pytest.raises(OSError):  # asked for by name: no silent fallback
        runlog.RunLog(tmp_path / "asked", writer="process")
