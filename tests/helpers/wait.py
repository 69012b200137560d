"""Waiting in tests: on a condition, with a deadline, never on a sleep assumed long enough."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def wait_until(
    cond: Callable[[], T],
    timeout: float,
    what: str | Callable[[], str],
    *,
    every: float = 0.01,
    context: Callable[[], str] | None = None,
    tick: Callable[[float], None] | None = None,
) -> T:
    """``cond()``'s first truthy value, polled every ``every`` s; else an AssertionError naming
    ``what`` (or ``what()``, written when it fails: where the vehicle got to), the last value seen
    and ``context()`` (the vehicle's messages, a process's output). The deadline only guards
    against a hang: no test relies on how long the wait took.

    ``tick(every)`` replaces the pause between polls (MAVProxy's reader must keep draining its
    terminal while a test waits, or a full pty would stall it)."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() >= deadline:
            extra = f"\n{context()}" if context is not None else ""
            text = what() if callable(what) else what
            raise AssertionError(f"{text}: not within {timeout:g} s (last: {value!r}){extra}")
        (tick or time.sleep)(every)
