"""A minimal offboard client on plain pymavlink, for the firmware's tests and benchmark.

It listens like an SDK (``udpin`` on a port of its own, which the sim is told to send to) and
answers the address the vehicle speaks from. It is not the mission client: it only proves the
protocol edge works for a plain pymavlink user. The socket, codec and datagram parsing are
tetherkite.common.endpoint's.
"""

from __future__ import annotations

import select
import time

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.common.endpoint import LOOPBACK, MavlinkEndpoint
from tetherkite.common.setpoint_fields import local_ned_plane_target

# SET_ATTITUDE_TARGET: quaternion and thrust, no body rates
RATES_IGNORED = (
    mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    | mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
    | mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
)
# SET_POSITION_TARGET_LOCAL_NED: a position only (velocity, acceleration, yaw, yaw rate ignored)
POSITION_ONLY = (
    mavlink2.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


class Probe(MavlinkEndpoint):
    """A ground-side MAVLink 2 endpoint bound to 127.0.0.1:<free port>.

    With a key it signs what it sends; it only checks what the vehicle accepts, so it reads
    everything it is sent, signed or not."""

    def __init__(self, sysid: int = 255, compid: int = 190, signing_key: bytes | None = None):
        super().__init__(
            LOOPBACK, 0, sysid, compid, signing_key, allow_unsigned=lambda _msg_id: True
        )
        self.port = self.local_address[1]
        self.peer: tuple[str, int] | None = None
        self.backlog: list = []

    def write(self, frame: bytes) -> None:
        if self.peer is not None:
            self.send_frame(frame, self.peer)

    def recv(self, timeout: float = 0.0) -> list:
        """Messages that arrive within ``timeout`` s (at least what is already waiting)."""
        out, self.backlog = self.backlog, []
        end = time.monotonic() + timeout
        while True:
            wait = max(0.0, end - time.monotonic())
            ready, _, _ = select.select([self.sock], [], [], wait)
            if not ready:
                break
            got = self.read()
            if got is None:
                continue
            data, addr = got
            # the vehicle is the first address that speaks; a stray sender (say a simulator of an
            # earlier test still sending to this recycled port) must not take the link
            if self.peer is None:
                self.peer = addr
            elif addr != self.peer:
                continue
            out += self.parse(data)
            if out and time.monotonic() >= end:
                break
        return out

    def wait(self, kind: str, timeout: float = 5.0, cond=None, keep: list | None = None):
        """The first message of type ``kind`` (and ``cond``) within ``timeout`` s, else None.

        Messages after the match in the same batch stay queued for the next call."""
        end = time.monotonic() + timeout
        while True:
            while self.backlog:
                m = self.backlog.pop(0)
                if keep is not None:
                    keep.append(m)
                if m.get_type() == kind and (cond is None or cond(m)):
                    return m
            if time.monotonic() >= end:
                return None
            got = self.recv(min(0.05, max(0.0, end - time.monotonic())))
            self.backlog.extend(got)

    def send(self, msg) -> None:
        self.mav.send(msg)

    def command(self, target: int, cmd: int, *params: float, timeout: float = 3.0):
        """COMMAND_LONG; returns the COMMAND_ACK (or None)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink2.MAVLink_command_long_message(target, 1, cmd, 0, *p))
        return self.wait("COMMAND_ACK", timeout, cond=lambda m: m.command == cmd)

    def attitude_target(
        self,
        q,
        thrust: float,
        type_mask: int = RATES_IGNORED,
        yaw_rate: float = 0.0,
        time_boot_ms: int = 0,
        target: int = 1,
    ) -> None:
        self.send(
            mavlink2.MAVLink_set_attitude_target_message(
                time_boot_ms, target, 1, type_mask, list(q), 0.0, 0.0, yaw_rate, thrust
            )
        )

    def position_target(
        self,
        x=0.0,
        y=0.0,
        vx=0.0,
        vy=0.0,
        type_mask: int = POSITION_ONLY,
        time_boot_ms: int = 0,
        target: int = 2,
    ) -> None:
        fields = local_ned_plane_target(time_boot_ms, target, 1, type_mask, x, y, vx, vy)
        self.send(mavlink2.MAVLink_set_position_target_local_ned_message(*fields))
