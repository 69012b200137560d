"""Commands to a vehicle (COMMAND_LONG) that are re-sent until acknowledged.

A command is re-sent every ``RESEND_S`` of vehicle time until its COMMAND_ACK says ACCEPTED. A
TEMPORARILY_REJECTED answer (e.g. OFFBOARD asked before the vehicle has a setpoint) is asked
again; any other refusal ends the mission, naming the command. Timing runs on vehicle time, so
lockstep runs are deterministic however fast the machine.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from tetherkite.mission.errors import MissionError

RESEND_S = 0.5
# 20 tries give a lossy link (where command or ack may be lost) and a vehicle that is not ready
# yet 10 s.
COMMAND_TRIES = 20


class CommandRefused(MissionError):
    """A command the vehicle refused, or never answered; the message names it."""


@dataclass
class PendingCommand:
    name: str
    link: str
    command: int
    params: tuple[float, ...]
    sent_at: float = -math.inf
    tries: int = 0


class CommandQueue:
    """The unacknowledged commands of both vehicles, in the order they were asked."""

    def __init__(self) -> None:
        self.pending: list[PendingCommand] = []

    def __bool__(self) -> bool:
        return bool(self.pending)

    def ask(self, name: str, link: str, command: int, *params: float) -> None:
        full = tuple(params) + (0.0,) * (7 - len(params))
        self.pending.append(PendingCommand(name, link, command, full))

    def due(self, now: float, target: Callable[[str], tuple[int, int]]) -> Iterator[tuple]:
        """(link, COMMAND_LONG) for each command whose last try is ``RESEND_S`` old."""
        for p in self.pending:
            if now - p.sent_at < RESEND_S:
                continue
            if p.tries >= COMMAND_TRIES:
                raise CommandRefused(f"{p.link}: {p.name} was not accepted after {p.tries} tries")
            sysid, compid = target(p.link)
            yield (
                p.link,
                mavlink.MAVLink_command_long_message(sysid, compid, p.command, p.tries, *p.params),
            )
            p.sent_at, p.tries = now, p.tries + 1

    def settle(self, acks: Callable[[str], dict[int, deque[int]]]) -> None:
        """Take one waiting COMMAND_ACK result per pending command (``acks(link)`` maps command
        ids to the results received, oldest first)."""
        keep = []
        for p in self.pending:
            queue = acks(p.link).get(p.command)
            result = queue.popleft() if queue else None
            if result is None or result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                keep.append(p)
            elif result != mavlink.MAV_RESULT_ACCEPTED:
                raise CommandRefused(f"{p.link}: {p.name} refused with MAV_RESULT {result}")
        self.pending = keep
