"""The start-up helper: imports with the cycle collector paused, its state restored after."""

from __future__ import annotations

import gc
import subprocess
import sys

import pytest

from tetherkite.common.startup import collector_paused


def test_paused_inside_restored_after_and_nesting_keeps_the_outer_pause():
    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled()
        with collector_paused():
            assert not gc.isenabled()
        assert not gc.isenabled(), "an inner block re-enabled the collector of an outer one"
    assert gc.isenabled()


def test_restored_when_the_block_raises_and_left_off_when_it_was_off():
    with pytest.raises(ImportError):
        with collector_paused():
            import tetherkite.no_such_module  # noqa: F401
    assert gc.isenabled()
    gc.disable()
    try:
        with collector_paused():
            pass
        assert not gc.isenabled(), "a collector the caller had switched off was switched on"
    finally:
        gc.enable()


def test_the_command_runs_with_the_collector_on():
    # `tetherkite explain` runs in-process after its imports: the collector must be back on
    code = (
        "import gc, sys\n"
        "import tetherkite.app.cli as cli\n"
        "import tetherkite.mission.explain as ex\n"
        "seen = []\n"
        "ex.main = lambda argv: seen.append(gc.isenabled()) or 0\n"
        "rc = cli.main(['explain'])\n"
        "print(rc, seen)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["0", "[True]"], out.stdout
