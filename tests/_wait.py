"""Waiting in tests: on a condition, with a deadline, never on a sleep assumed long enough."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def wait_until(cond: Callable[[], T], timeout: float, what: str, *, every: float = 0.01) -> T:
    """``cond()``'s first truthy value, polled every ``every`` s; an AssertionError naming
    ``what`` and the last value seen when ``timeout`` s pass first. The deadline only guards
    against a hang: no test relies on how long the wait took."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise AssertionError(f"{what}: not within {timeout:g} s (last: {value!r})")
        time.sleep(every)
