"""Pipelined lockstep (``[rates] client_latency_ticks = 1``): the simulator steps tick k+1's
physics while the client computes tick k, so tick k's setpoint acts from t_k+1.

Checked on the real simulator and the real ground client over loopback UDP (and in memory): the
paper's fuzzy run still passes its ``[expect]``; a pipelined run is reproducible, byte for byte,
and the same over both transports; a setpoint is flown exactly one tick after its tick, never
before (and with latency 0, at its own tick); ``client_latency_ticks = 0`` is the default
protocol byte for byte; bad values are refused naming the file and the field.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.scenarios import COMPARED, scenario_variant
from tests.helpers.scenarios import fly as _fly
from tetherkite.app.run.command import execute, free_udp_ports
from tetherkite.app.scenario import ScenarioError, load_scenario
from tetherkite.common.px4_modes import OFFBOARD
from tetherkite.harness.simulator import Simulator

RATES, AUTOPILOT = r"^\[rates\]$", r"^\[autopilot\]$"  # paper-fuzzy's tables


def _variant(tmp: Path, name: str, latency: int) -> Path:
    return scenario_variant(tmp, name, {RATES: f"[rates]\nclient_latency_ticks = {latency}"})


def _files(run_dir: Path) -> dict[str, bytes]:
    return {name: (run_dir / name).read_bytes() for name in COMPARED}


@pytest.fixture(scope="module")
def pipelined(tmp_path_factory) -> Path:
    return _variant(tmp_path_factory.mktemp("scen"), "paper-fuzzy-pipelined", 1)


@pytest.mark.slow
def test_pipelined_paper_fuzzy_passes_its_expect_over_udp(pipelined, tmp_path):
    summary = execute(
        load_scenario(pipelined), tmp_path / "run", video=False, progress=False, transport="udp"
    )
    failed = [c["name"] for c in summary["criteria"] if not c["passed"]]
    assert summary["passed"], (failed, summary["problems"])
    names = {c["name"] for c in summary["criteria"]}
    assert {"tension_band", "tether_angle_band_deg"} <= names  # the paper's §6.1 figures


@pytest.mark.slow
def test_pipelined_run_is_reproducible_and_the_same_in_memory(pipelined, tmp_path):
    _fly(pipelined, tmp_path / "udp1", "udp")
    _fly(pipelined, tmp_path / "udp2", "udp")
    info = _fly(pipelined, tmp_path / "memory", "memory")
    assert info["lockstep_timeouts"] == 0
    first = _files(tmp_path / "udp1")
    assert _files(tmp_path / "udp2") == first
    assert _files(tmp_path / "memory") == first


@pytest.mark.slow
def test_latency_zero_is_the_default_protocol_and_one_changes_the_flight(tmp_path):
    zero = _variant(tmp_path, "paper-fuzzy-latency0", 0)
    one = _variant(tmp_path, "paper-fuzzy-latency1", 1)
    default = scenario_variant(tmp_path, "paper-fuzzy-default", {})
    _fly(default, tmp_path / "default", "memory")
    _fly(zero, tmp_path / "zero", "memory")
    _fly(one, tmp_path / "one", "memory")
    assert _files(tmp_path / "zero") == _files(tmp_path / "default")
    assert _files(tmp_path / "one")["truth.npz"] != _files(tmp_path / "default")["truth.npz"]


@pytest.mark.slow
def test_a_client_that_stops_is_timed_out_once_and_the_same_in_memory(tmp_path):
    """offboard-loss, shortened and pipelined: the client stops at 4 s; the simulator, holding
    the next tick's telemetry, times the vehicles out once (over UDP after 2 s of wall time, in
    memory at once) and flies on alone, and the failsafe takes the drone out of OFFBOARD."""
    scen = scenario_variant(
        tmp_path,
        "offboard-loss-pipelined",
        {
            r"^duration = 30.0": "duration = 9.0",
            r"^mission_stop_at = 10.0": "mission_stop_at = 4.0",
            RATES: "[rates]\nclient_latency_ticks = 1",
        },
        base="offboard-loss",
    )
    _fly(scen, tmp_path / "udp", "udp")
    info = _fly(scen, tmp_path / "memory", "memory")
    assert info["lockstep_timeouts"] == 1
    assert _files(tmp_path / "udp") == _files(tmp_path / "memory")
    truth = np.load(tmp_path / "memory" / "truth.npz")
    assert truth["t"][-1] == 9.0
    offboard, after = truth["drone_mode"][truth["t"] == 3.0][0], truth["drone_mode"][-1]
    assert offboard == 6 and after != 6  # PX4 main mode OFFBOARD, then the failsafe's


class _Watched(Simulator):
    """The simulator, noting for each physics step its index and the drone's setpoint it flew
    (``applied_setpoint_ms``, set by the step itself) while in OFFBOARD."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.flown: list[tuple[int, int]] = []

    def physics_step(self) -> None:
        n = self.steps
        super().physics_step()
        if self.drone.commander.mode == OFFBOARD and self.drone.applied_setpoint_ms is not None:
            self.flown.append((n, self.drone.applied_setpoint_ms))


def _flown_setpoints(scenario_file: Path, log_dir: Path, duration: float) -> tuple[_Watched, list]:
    """The simulator in this process (its UDP lockstep loop), `tetherkite mission` in another."""
    scen = load_scenario(scenario_file)
    drone, rover = free_udp_ports(2)
    mission = subprocess.Popen(
        [sys.executable, "-m", "tetherkite", "mission", str(scenario_file), "--lockstep"]
        + ["--drone", f"udpin:127.0.0.1:{drone}", "--rover", f"udpin:127.0.0.1:{rover}"]
        + ["--log-dir", str(log_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert mission.stdout is not None
        mission.stdout.readline()  # its links are open
        sim = _Watched(
            scen.world, scen.autopilot, control_hz=scen.rates.control_hz, lockstep=True,
            drone_ports=(drone, 0), rover_ports=(rover, 0), record_truth=False,
            origin=scen.origin,
        )  # fmt: skip
        try:
            sim.run(duration, threading.Event())
        finally:
            sim.close()
    finally:
        mission.kill()
        mission.wait()
    # tick j's interval holds the steps starting in [t_j, t_j+1): j = floor(n R / physics_hz)
    ratio = Fraction(scen.rates.control_hz) / Fraction(scen.world.physics_hz)
    ms = Fraction(1000) / Fraction(scen.rates.control_hz)
    ticks = [(int(n * ratio), Fraction(sp) / ms) for n, sp in sim.flown]
    return sim, ticks


@pytest.mark.parametrize("latency", [1, 0])
def test_tick_k_setpoint_is_first_flown_from_t_k_plus_latency(latency, tmp_path):
    scen = _variant(tmp_path, f"latency{latency}", latency)
    sim, ticks = _flown_setpoints(scen, tmp_path, duration=2.5)
    assert sim.client_latency_ticks == latency and sim.lockstep_timeouts == 0
    assert len(ticks) > 200, "the drone flew OFFBOARD for at least a second"
    late = [(j, k) for j, k in ticks if k != j - latency]
    assert not late, f"steps of tick j flying tick k's setpoint, k != j - {latency}: {late[:5]}"


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("2", "rates.client_latency_ticks"),
        ("-1", "rates.client_latency_ticks"),
        ("true", "rates.client_latency_ticks"),
        ("1.0", "rates.client_latency_ticks"),
        (None, "autopilot.client_latency_ticks"),
    ],
)
def test_bad_latency_is_refused_naming_file_and_field(value, expected, tmp_path):
    if value is None:  # the right value in the wrong table
        replace = {AUTOPILOT: "[autopilot]\nclient_latency_ticks = 1"}
    else:
        replace = {RATES: f"[rates]\nclient_latency_ticks = {value}"}
    bad = scenario_variant(tmp_path, "bad", replace)
    with pytest.raises(ScenarioError) as err:
        load_scenario(bad)
    assert str(bad) in str(err.value) and expected in str(err.value)
