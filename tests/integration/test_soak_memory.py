"""A real-time `tetherkite sim` flown by `tetherkite mission` for 60 s holds flat memory, with the
ground truth off and on (streamed to disk: tetherkite.harness.truth), and with --truth-out
the file holds the whole run.

The two cases run at the same time (two sims, two missions, separate free ports) to keep CI time
about a minute. The RSS sampler is checked on a child that grows on purpose (positive control),
so a flat reading means flat memory, not a blind sampler.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from tetherkite.app.run.command import free_udp_ports
from tetherkite.app.scenario import scenario_path

pytestmark = pytest.mark.slow

PY = [sys.executable, "-m", "tetherkite"]
RUN_S = 60.0
SETTLE_S = 10.0
MIB = 1024.0 * 1024.0
GROWER = (
    "import time\nkeep = []\n"
    "for _ in range(60):\n    keep.append(bytearray(100_000)); time.sleep(0.1)\n"
    "time.sleep(30)\n"
)


class RssSampler(threading.Thread):
    """(seconds since start, RSS [MiB]) of ``pid`` every 0.5 s until the process ends."""

    def __init__(self, pid: int):
        super().__init__(daemon=True)
        self.proc = psutil.Process(pid)
        self.samples: list[tuple[float, float]] = []

    def run(self) -> None:
        t0 = time.monotonic()
        while True:
            try:
                rss = self.proc.memory_info().rss / MIB
            except psutil.Error:
                return
            self.samples.append((time.monotonic() - t0, rss))
            time.sleep(0.5)

    def growth_after(self, settle: float, until: float = float("inf")) -> float:
        """Highest RSS after ``settle`` s (up to ``until``) minus the RSS at ``settle`` s [MiB]."""
        later = [r for t, r in self.samples if settle <= t <= until]
        assert len(later) >= 5, self.samples
        return max(later) - later[0]


def _scenario(folder: Path) -> Path:
    """paper-fuzzy that the mission flies for longer than the sim runs."""
    text = Path(str(scenario_path("paper-fuzzy"))).read_text()
    path = folder / "soak.toml"
    path.write_text(re.sub(r"(?m)^duration\s*=.*$", "duration = 300.0", text))
    return path


def _start_pair(scen: Path, extra: list[str], out: Path):
    drone, rover = free_udp_ports(2)
    sim = subprocess.Popen(
        PY + ["sim", str(scen), "--duration", str(RUN_S), *extra]
        + ["--drone-ports", f"{drone},0", "--rover-ports", f"{rover},0"],
        stdout=open(out, "w"), stderr=subprocess.STDOUT,
    )  # fmt: skip
    mission = subprocess.Popen(
        PY + ["mission", str(scen)]
        + ["--drone", f"udpin:127.0.0.1:{drone}", "--rover", f"udpin:127.0.0.1:{rover}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    return sim, mission


def test_rss_flat_for_a_minute_truth_off_and_streamed(tmp_path):
    scen = _scenario(tmp_path)
    truth = tmp_path / "out" / "truth.npz"
    grower = subprocess.Popen([sys.executable, "-c", GROWER])
    procs = [grower]
    try:
        off = _start_pair(scen, [], tmp_path / "off.out")
        on = _start_pair(scen, ["--truth-out", str(truth)], tmp_path / "on.out")
        procs += [*off, *on]
        samplers = [RssSampler(p.pid) for p in (grower, off[0], on[0])]
        for s in samplers:
            s.start()
        for sim, out in ((off[0], "off.out"), (on[0], "on.out")):
            assert sim.wait(RUN_S + 40) == 0, (tmp_path / out).read_text()
        for s in samplers:
            s.join(5)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
                p.wait(10)
    control, sim_off, sim_on = samplers
    grown = control.growth_after(1.0, 7.0)
    g_off, g_on = sim_off.growth_after(SETTLE_S), sim_on.growth_after(SETTLE_S)
    print(
        f"RSS growth after {SETTLE_S:g} s: truth off {g_off:.3f} MiB "
        f"(at {SETTLE_S:g} s {sim_off.samples[2 * int(SETTLE_S)][1]:.1f} MiB), "
        f"truth on {g_on:.3f} MiB; control grew {grown:.2f} MiB"
    )
    assert grown > 3.0, control.samples  # the sampler does see growth
    assert g_off < 1.0, [f"{t:.0f}:{r:.2f}" for t, r in sim_off.samples]
    assert g_on < 1.0, [f"{t:.0f}:{r:.2f}" for t, r in sim_on.samples]
    # the whole run is in truth.npz, at every 50 Hz control tick, and the spool is gone
    out = (tmp_path / "on.out").read_text()
    assert "truth written" in out, out
    with np.load(truth) as d:
        t = d["t"]
        assert d["drone_pos"].shape == (len(t), 3) and d["armed"].dtype == bool
    assert len(t) == int(RUN_S * 50) and abs(t[-1] - RUN_S) < 1e-9, (len(t), t[-3:])
    assert np.allclose(np.diff(t), 0.02, atol=0.005), np.diff(t).max()
    assert sorted(p.name for p in truth.parent.iterdir()) == ["truth.npz"]
    assert "rebased 0 times" in out, out  # the real-time clock kept up (or says it did not)
