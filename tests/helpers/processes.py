"""A process killed outright (SIGKILL) and the writer child it leaves behind."""

import os
import signal
import subprocess
import sys
import time

import pytest


def killed_leaving_a_child(script: str, folder, timeout: float = 120.0) -> int:
    """Run ``script`` with ``folder`` as its argument: it prints the pid of a child it forked,
    then SIGKILLs itself. Returns once that orphaned child has exited (its pid); fails the test
    if it outlives its parent by 20 s."""
    proc = subprocess.run(
        [sys.executable, "-c", script, str(folder)], capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    child = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:  # the orphan serves what it was handed, then exits
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return child
        time.sleep(0.02)
    pytest.fail(f"the writer process {child} outlived its parent by 20 s")
