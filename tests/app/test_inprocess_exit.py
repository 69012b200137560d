"""The memory run's exit hook (tetherkite.app.run.inprocess._skip_collection_at_exit): registered
once a process, it freezes the objects left at interpreter exit (gc.freeze) so CPython's
finalization skips its full collections; the exit code and atexit hooks registered earlier
still come through."""

from __future__ import annotations

import subprocess
import sys
import textwrap

CHILD = textwrap.dedent(
    """
    import atexit, gc, sys
    from tetherkite.app.run import inprocess

    def report():  # registered first, so it runs after the hook
        print("frozen", gc.get_freeze_count() > 0, flush=True)

    atexit.register(report)
    before = atexit._ncallbacks()
    inprocess._skip_collection_at_exit()
    inprocess._skip_collection_at_exit()
    print("hooks added", atexit._ncallbacks() - before, flush=True)
    print("frozen now", gc.get_freeze_count() > 0, flush=True)
    sys.exit(3)
    """
)


def test_hook_registered_once_freezes_at_exit_and_keeps_exit_code():
    proc = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3, proc.stderr
    assert proc.stdout.split("\n")[:3] == ["hooks added 1", "frozen now False", "frozen True"]
