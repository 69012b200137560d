"""Start-up of a tetherkite process: its imports without the cycle collector.

Importing numpy, pydantic (building the scenario validators), pymavlink's dialect and pybullet
allocates about 10^5 container objects that live as long as the process. While they are
allocated, CPython's generational collector runs a pass every 700 net allocations and, as the
survivors pile up, full passes over everything allocated so far: about 70-100 ms of CPU (a sixth
of a short run's start-up) that frees nothing. The collector is paused only around imports; it is
running again for everything the process does after them.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def collector_paused() -> Iterator[None]:
    """Pause the cycle collector inside the block (for imports); restore its state after.

    Nests: an inner block leaves the collector paused for the outer one."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
