"""The ground truth recorded by a helper process (tetherkite.harness.truth_writer): the same
truth.npz as in one process, and a run that fails, never one judged on part of its truth, when
the helper is gone.

Real forks and signals, the real PyBullet world; the whole-run comparison flies a packaged
scenario in memory with the writer processes and without (TETHERKITE_WRITERS=inline).
"""

import hashlib
import os
import shutil
import signal
import textwrap
import time

import numpy as np
import pytest

from tests.helpers.processes import killed_leaving_a_child
from tetherkite.app.run.inprocess import run_in_process
from tetherkite.app.scenario import load_scenario, scenario_path
from tetherkite.common import writer_process
from tetherkite.harness.truth import TruthError, TruthRecorder
from tetherkite.harness.truth_writer import BATCH_TICKS, TruthProcess
from tetherkite.sim.world import World


def _files(folder):
    return {
        name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
        for name in ("truth.npz", "log.csv", "explain.jsonl")
    }


def _writers(monkeypatch, on: bool) -> dict[str, int]:
    """Writer processes forked (``on``) or not, whatever threads earlier tests left in this
    process (can_fork would refuse then); the counts of each kind started."""
    from tetherkite.harness import simulator
    from tetherkite.mission import log_writer, runlog

    started = {"truth": 0, "log": 0}
    monkeypatch.setattr(simulator, "can_fork", lambda: on)
    monkeypatch.setattr(runlog, "can_fork", lambda: on)
    for kind, cls in (("truth", TruthProcess), ("log", log_writer.LogWriterProcess)):
        real = cls.__init__

        def init(self, *args, _real=real, _kind=kind, **kwargs):
            started[_kind] += 1
            _real(self, *args, **kwargs)

        monkeypatch.setattr(cls, "__init__", init)
    return started


@pytest.mark.parametrize("name", ["smoke", "winch-reel"])
def test_a_run_with_writer_processes_is_the_run_without(tmp_path, monkeypatch, name):
    scenario = load_scenario(scenario_path(name))  # winch-reel: the winch's state at every tick
    runs = {}
    for mode in ("inline", "process"):
        folder = tmp_path / mode
        folder.mkdir()
        shutil.copy(scenario.file, folder / "scenario.toml")
        with monkeypatch.context() as m:
            started = _writers(m, on=mode == "process")
            info = run_in_process(load_scenario(folder / "scenario.toml"), folder)
        assert started == ({"truth": 1, "log": 1} if mode == "process" else {"truth": 0, "log": 0})
        assert info["sim_rc"] == 0 and info["mission_rc"] == 0
        runs[mode] = _files(folder)
        assert not list(folder.glob(".truth-spool-*"))
    assert runs["process"] == runs["inline"]


def _world():
    return World(load_scenario(scenario_path("winch-reel")).world)


def _fly(world, truth, steps):
    world.set_rotor_speeds([world.hover_speed() * 1.002] * 4)
    for k in range(steps):
        world.step()
        if k % 5 == 0:
            truth.add_view(world.view(), k % 4, k % 3 == 0)


def test_the_child_records_what_the_simulator_would(tmp_path):
    one, two = _world(), _world()
    try:
        inline, child = TruthRecorder(), TruthProcess(two)
        assert child._proc.pid > 0
        child.expect(400)  # compressed as the ticks come, in the child
        _fly(one, inline, 2000)
        _fly(two, child, 2000)
        assert child.ticks == inline.ticks == 400
        a, b = inline.arrays(), child.arrays()  # mid-run too: the child's, read back
        assert list(a) == list(b)
        for name in a:
            assert a[name].dtype == b[name].dtype and a[name].tobytes() == b[name].tobytes(), name
        inline.save(tmp_path / "inline.npz")
        child.spool_beside(tmp_path / "child.npz")  # too late: the spool exists (as inline)
        child.save(tmp_path / "child.npz")
        assert (tmp_path / "child.npz").read_bytes() == (tmp_path / "inline.npz").read_bytes()
        assert child.saved_ahead == len(a)  # every member from its stream deflated ahead
        inline.close()
        child.close()
        child.close()  # once is enough
        with pytest.raises(TruthError, match="after close"):
            child.save(tmp_path / "again.npz")
    finally:
        one.close()
        two.close()


def test_a_spool_beside_the_target_is_gone_once_closed(tmp_path):
    world = _world()
    try:
        child = TruthProcess(world)
        child.spool_beside(tmp_path / "truth.npz")
        _fly(world, child, 3 * BATCH_TICKS * 5)
        child.save(tmp_path / "truth.npz")
        assert list(tmp_path.glob(".truth-spool-*"))  # the child's, beside the target
        child.close()
        assert not list(tmp_path.glob(".truth-spool-*"))
        with np.load(tmp_path / "truth.npz") as z:
            assert z["t"].shape == (3 * BATCH_TICKS,)
    finally:
        world.close()


def test_a_killed_child_fails_the_simulator_loudly(tmp_path):
    world = _world()
    try:
        child = TruthProcess(world)
        _fly(world, child, 300)
        os.kill(child._proc.pid, signal.SIGKILL)
        time.sleep(0.05)
        with pytest.raises(TruthError, match=r"truth writer process stopped .*killed by signal 9"):
            _fly(world, child, 2 * BATCH_TICKS * 5)  # the next hand-over finds it gone
        assert not (tmp_path / "truth.npz").exists()
        with pytest.raises(TruthError):
            child.save(tmp_path / "truth.npz")
        assert not (tmp_path / "truth.npz").exists()
    finally:
        world.close()


def test_a_failing_save_fails_the_simulator_with_the_childs_reason(tmp_path, capfd):
    world = _world()
    try:
        child = TruthProcess(world)
        _fly(world, child, 100)
        blocker = tmp_path / "a file"
        blocker.write_text("not a folder")
        with pytest.raises(TruthError, match="ended before it was done"):
            child.save(blocker / "truth.npz")  # the child cannot make the folder
        assert "writer process:" in capfd.readouterr().err
    finally:
        world.close()


def test_a_killed_simulator_leaves_neither_truth_nor_spool(tmp_path):
    script = textwrap.dedent(
        """
        import os, signal, sys
        from tetherkite.app.scenario import load_scenario, scenario_path
        from tetherkite.harness.truth_writer import TruthProcess
        from tetherkite.sim.world import World
        world = World(load_scenario(scenario_path("smoke")).world)
        truth = TruthProcess(world)
        truth.spool_beside(os.path.join(sys.argv[1], "truth.npz"))
        for k in range(1500):
            world.step()
            if k % 5 == 0:
                truth.add_view(world.view(), 0, False)
        print(truth._proc.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    killed_leaving_a_child(script, tmp_path, timeout=120)
    assert not list(tmp_path.iterdir())  # no truth.npz, no spool folder


def test_no_child_where_a_thread_runs(monkeypatch):
    import threading

    monkeypatch.setattr(threading, "active_count", lambda: 1)
    assert writer_process.can_fork()
    monkeypatch.setattr(threading, "active_count", lambda: 2)
    assert not writer_process.can_fork()


def test_a_run_whose_truth_writer_dies_fails_without_a_truth(tmp_path, monkeypatch):
    import tetherkite.harness.truth_writer as truth_writer

    real = truth_writer.TruthProcess.add_view

    def add_view(self, view, drone_mode, armed):
        if self.ticks == 100:
            os.kill(self._proc.pid, signal.SIGKILL)
        real(self, view, drone_mode, armed)

    monkeypatch.setattr(truth_writer.TruthProcess, "add_view", add_view)
    started = _writers(monkeypatch, on=True)
    shutil.copy(scenario_path("smoke"), tmp_path / "scenario.toml")
    info = run_in_process(load_scenario(tmp_path / "scenario.toml"), tmp_path)
    assert started["truth"] == 1
    assert info["sim_rc"] == 1 and info["mission_rc"] == 0
    assert "truth writer process stopped" in (tmp_path / "sim.stderr.txt").read_text()
    assert not (tmp_path / "truth.npz").exists()
    assert not list(tmp_path.glob(".truth-spool-*"))


def test_the_simulator_records_inline_when_no_process_is_to_be_had(monkeypatch, capfd):
    from tetherkite.app.run.command import free_udp_ports
    from tetherkite.harness import simulator
    from tetherkite.sim.params import WorldParams

    def simulator_now():
        a, b, c, d = free_udp_ports(4)
        return simulator.Simulator(
            WorldParams(), lockstep=True, drone_ports=(a, b), rover_ports=(c, d)
        )

    monkeypatch.setattr(simulator, "can_fork", lambda: True)
    sim = simulator_now()
    try:
        assert type(sim.truth) is TruthProcess
    finally:
        sim.close()

    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    before = len(os.listdir("/proc/self/fd"))
    monkeypatch.setattr(os, "fork", no_fork)
    sim = simulator_now()
    try:
        assert type(sim.truth) is TruthRecorder  # a process limit: recorded here, as it can be
    finally:
        sim.close()
    assert len(os.listdir("/proc/self/fd")) == before
    assert "no truth writer process" in capfd.readouterr().err
