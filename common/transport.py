"""How an endpoint's datagrams travel: over UDP sockets, or in memory inside one process.

A *network* opens *transports* bound to (host, port), port 0 an ephemeral one, as sockets are:

- :data:`UDP` (:class:`UdpNetwork`): real non-blocking IPv4 UDP sockets, what every process of
  ours uses (``tetherkite sim``, ``tetherkite mission``, the probe, real vehicles);
- :class:`MemoryNetwork`: datagrams handed between transports of one process through a deque per
  transport, in order, at once, never lost. Addresses, ports and "answer whoever spoke" behave as
  on loopback UDP, so the endpoints' policy (udpin/udpout, following the peer) runs unchanged.

Both carry the same bytes (MAVLink 2 frames, batched as the sender batches them) into the same
parser (:class:`tetherkite.common.endpoint.MavlinkEndpoint`): the memory network replaces only the
kernel's part. It serves batch runs in one process (``tetherkite run --transport memory``), where
one thread alternates the simulator's tick and the client's, so nothing ever waits on it.

A transport has ``send(data, addr)`` (raises OSError when the datagram cannot leave),
``receive() -> (data, source) | None``, ``address``, ``fileno()`` (UDP only: for ``select``),
``sock`` (the UDP socket, None in memory) and ``close()``.
"""

from __future__ import annotations

import socket
from collections import deque

Address = tuple[str, int]
MAX_DATAGRAM = 65535


def udp_socket(host: str, port: int = 0, rcvbuf: int | None = None) -> socket.socket:
    """A non-blocking IPv4 UDP socket bound to (``host``, ``port``), port 0 an ephemeral one;
    ``rcvbuf`` asks the kernel for that many bytes of receive buffer (bursts must not be lost
    before they are read)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if rcvbuf is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.bind((host, int(port)))
        sock.setblocking(False)
    except OSError:
        sock.close()
        raise
    return sock


def read_datagram(sock: socket.socket) -> tuple[bytes, Address] | None:
    """The next datagram waiting on the non-blocking ``sock`` and its source, or None when none
    is waiting. Any other socket error is raised: on Linux an ICMP port-unreachable for an
    earlier send surfaces here, and whether to read on is the caller's policy."""
    try:
        return sock.recvfrom(MAX_DATAGRAM)
    except (BlockingIOError, InterruptedError):
        return None


class UdpTransport:
    """One bound, non-blocking UDP socket."""

    def __init__(self, host: str, port: int = 0, rcvbuf: int | None = None):
        self.sock = udp_socket(host, port, rcvbuf)

    def send(self, data: bytes, addr: Address) -> None:
        self.sock.sendto(data, addr)

    def receive(self) -> tuple[bytes, Address] | None:
        return read_datagram(self.sock)

    @property
    def address(self) -> Address:
        return self.sock.getsockname()

    def fileno(self) -> int:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()


class UdpNetwork:
    """The machine's UDP stack: :meth:`open` binds a real socket."""

    def open(self, host: str, port: int = 0, rcvbuf: int | None = None) -> UdpTransport:
        return UdpTransport(host, port, rcvbuf)


UDP = UdpNetwork()


class MemoryTransport:
    """A transport of a :class:`MemoryNetwork`: its received datagrams wait in ``inbox``."""

    sock = None

    def __init__(self, network: MemoryNetwork, address: Address):
        self.network = network
        self.address = address
        self.inbox: deque[tuple[bytes, Address]] = deque()
        self.sent = 0

    def send(self, data: bytes, addr: Address) -> None:
        """Into the inbox of the transport bound at ``addr``; to an address nobody holds it is
        refused, as loopback UDP refuses it (ECONNREFUSED), and the endpoint counts that."""
        peer = self.network.bound.get(addr)
        if peer is None:
            raise ConnectionRefusedError(f"memory network: nobody bound at {addr}")
        peer.inbox.append((bytes(data), self.address))
        self.sent += 1

    def receive(self) -> tuple[bytes, Address] | None:
        inbox = self.inbox
        return inbox.popleft() if inbox else None

    def fileno(self) -> int:
        raise OSError("a memory transport has no file descriptor: it is never waited on")

    def close(self) -> None:
        if self.network.bound.get(self.address) is self:
            del self.network.bound[self.address]
        self.inbox.clear()


class MemoryNetwork:
    """Datagrams between the transports of one process, addressed as on loopback UDP.

    Ephemeral ports are handed out from 49152 up in order, so a run's addresses (and so
    everything that depends on them) are the same every time."""

    EPHEMERAL = 49152

    def __init__(self):
        self.bound: dict[Address, MemoryTransport] = {}
        self._next_port = self.EPHEMERAL

    def open(self, host: str, port: int = 0, rcvbuf: int | None = None) -> MemoryTransport:
        port = int(port)
        if port == 0:
            while (host, self._next_port) in self.bound:
                self._next_port += 1
            port = self._next_port
            self._next_port += 1
        addr = (host, port)
        if addr in self.bound:
            raise OSError(f"memory network: address {host}:{port} already in use")
        transport = MemoryTransport(self, addr)
        self.bound[addr] = transport
        return transport

    def pending(self) -> int:
        """Datagrams sent and not yet received, over all transports."""
        return sum(len(t.inbox) for t in self.bound.values())
