"""A seeded UDP impairment proxy for MAVLink links: loss, delay, jitter, duplication, reordering.

Topology (PX4 SITL style, the vehicle speaks first)::

    sim / autopilot                    proxy                          mission client
    ephemeral port  --datagram-->  LISTEN (e.g. :14540)   ephemeral  --->  FORWARD (e.g. :24540)
                    <--------------  (to the last source)  <-------------  (answers the proxy)

The sim is told to send to LISTEN (its usual offboard port); the client listens (`udpin`) on
FORWARD. Datagrams arriving on LISTEN travel the *forward* direction to FORWARD through a socket of
the proxy's own; whatever the client answers to that socket travels the *reverse* direction to the
address that last wrote to LISTEN (so a restarted sim, which has a new ephemeral port, is followed).

Each direction has its own `Impairment` and its own random stream (both spawned from one seed with
`numpy.random.SeedSequence`, so traffic in one direction does not change the draws of the other).
Per datagram, in this order:

1. loss: dropped with probability `loss_pct / 100`;
2. delay: departure = arrival + `delay_ms` + jitter, jitter uniform on ±`jitter_ms` or normal with
   standard deviation `jitter_ms`; the total delay is clipped at 0. With `keep_order` (default)
   a datagram never departs before the one received before it (one radio link or serial line
   does not reorder: jitter then varies the delay only); without it jitter alone reorders, as
   Linux netem does (counted as `out_of_order`);
3. duplication: with probability `dup_pct / 100` a copy departs right after the original;
4. reordering: with probability `reorder_pct / 100` the datagram is held back one slot: it departs
   right after the next datagram of the same direction, or `reorder_hold_ms` after its own
   departure time if no datagram follows in that time.

The proxy keeps time with its selector, whose waits (epoll) are rounded up to the millisecond: a
datagram leaves 0-1 ms after its due time, plus the thread's wake-up. `late` counts datagrams sent
more than `LATE_S` after their due time (a loaded machine makes the link worse than asked). With
`trace=True` the proxy also keeps one `Departure` per datagram sent (arrival, due and send times
on `time.monotonic()`), so that a test or a user can tell the impairment that was drawn from the
lateness of the machine that carried it out.

Use it from tests as a context manager (it runs in a daemon thread)::

    with UdpProxy(("127.0.0.1", 0), ("127.0.0.1", 24540), Impairment(loss_pct=10), seed=1) as p:
        sim_port = p.listen_address[1]
        ...
        p.counters["forward"].dropped

or from the command line: `tetherkite proxy --help`.
"""

from __future__ import annotations

import argparse
import heapq
import itertools
import math
import selectors
import signal
import socket
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import numpy as np

from tetherkite.common import cli_options
from tetherkite.common.endpoint import read_datagram, udp_socket

DIRECTIONS = ("forward", "reverse")
# bursts of fuzz or telemetry must not be lost in the kernel before the impairment
_RCVBUF = 4 * 1024 * 1024
# a datagram sent later than this after its due time counts as `late`: the machine, not the
# impairment, added the difference
LATE_S = 0.002
#: s, the longest wall time the command line accepts for --duration and --stats-interval: a week
MAX_WALL_S = 7 * 24 * 3600.0


def _check_range(name: str, value: float, low: float, high: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{name}: expected a number in [{low:g}, {high:g}], got {value!r}")
    return value


@dataclass(frozen=True)
class Impairment:
    """What one direction of the link does to datagrams. Percentages are 0..100, times in ms."""

    loss_pct: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    jitter_dist: str = "uniform"
    dup_pct: float = 0.0
    reorder_pct: float = 0.0
    reorder_hold_ms: float = 100.0
    keep_order: bool = True

    def __post_init__(self) -> None:
        for name in ("loss_pct", "dup_pct", "reorder_pct"):
            object.__setattr__(self, name, _check_range(name, getattr(self, name), 0.0, 100.0))
        for name in ("delay_ms", "jitter_ms", "reorder_hold_ms"):
            object.__setattr__(self, name, _check_range(name, getattr(self, name), 0.0, 60_000.0))
        if self.jitter_dist not in ("uniform", "normal"):
            raise ValueError(
                f"jitter_dist: expected 'uniform' or 'normal', got {self.jitter_dist!r}"
            )

    def draw_delay_s(self, rng: np.random.Generator) -> float:
        """One datagram's delay in seconds (the jitter draw is taken even when jitter is 0, so
        that switching jitter on does not shift the other draws of the stream)."""
        if self.jitter_dist == "uniform":
            jitter = rng.uniform(-1.0, 1.0) * self.jitter_ms
        else:
            jitter = rng.standard_normal() * self.jitter_ms
        return max(0.0, self.delay_ms + jitter) / 1000.0


@dataclass
class Counters:
    """Datagram counts of one direction. `forwarded` counts datagrams sent, duplicates included."""

    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    forwarded: int = 0
    out_of_order: int = 0
    late: int = 0  # sent more than LATE_S after its due time
    unroutable: int = 0  # reverse datagrams before any sim had spoken: nowhere to send them

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class Departure(NamedTuple):
    """One datagram sent (kept with `trace=True`); times in seconds on `time.monotonic()`.

    `due - arrived` is the delay the impairment drew (with the order and reordering rules applied),
    `sent - due` the proxy's own lateness."""

    direction: str
    arrival_index: int  # 0-based count of the datagrams received in this direction
    arrived: float
    due: float
    sent: float


@dataclass(order=True)
class _Pending:
    due: float
    order: int
    direction: str = field(compare=False)
    data: bytes = field(compare=False)
    arrival_index: int = field(compare=False)
    arrived: float = field(compare=False)
    cancelled: bool = field(default=False, compare=False)


class UdpProxy:
    """A bidirectional UDP relay with seeded impairments, run in a thread (see the module doc)."""

    def __init__(
        self,
        listen: tuple[str, int],
        forward: tuple[str, int],
        impairment: Impairment | None = None,
        reverse_impairment: Impairment | None = None,
        seed: int = 0,
        trace: bool = False,
    ) -> None:
        """`impairment` applies to the forward direction and, unless `reverse_impairment` is
        given, to the reverse one too; `trace` keeps a `Departure` per datagram sent in
        `departures` (memory grows with the traffic: for tests and short measurements)."""
        forward_imp = impairment or Impairment()
        self.impairments = {
            "forward": forward_imp,
            "reverse": reverse_impairment if reverse_impairment is not None else forward_imp,
        }
        streams = np.random.SeedSequence(int(seed)).spawn(2)
        self._rng = {d: np.random.default_rng(s) for d, s in zip(DIRECTIONS, streams, strict=True)}
        self.counters = {d: Counters() for d in DIRECTIONS}
        self.forward_address = (forward[0], int(forward[1]))
        self.source_address: tuple[str, int] | None = None  # the sim's latest address
        self._listen_sock = udp_socket(listen[0], listen[1], rcvbuf=_RCVBUF)
        self._forward_sock = udp_socket(self._listen_sock.getsockname()[0], 0, rcvbuf=_RCVBUF)
        # kept so that the address can still be reported after stop() closed the sockets
        self._listen_addr = self._listen_sock.getsockname()
        self._queue: list[_Pending] = []
        self._order = itertools.count()
        self._arrivals = {d: itertools.count() for d in DIRECTIONS}
        self._last_sent_arrival = {d: -1 for d in DIRECTIONS}
        self._last_due = {d: -math.inf for d in DIRECTIONS}
        self._held: dict[str, _Pending | None] = {d: None for d in DIRECTIONS}
        self.departures: list[Departure] | None = [] if trace else None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    @property
    def listen_address(self) -> tuple[str, int]:
        """Where the sim must send (the bound address, useful when port 0 was asked for)."""
        return self._listen_addr

    def snapshot(self) -> dict[str, dict[str, int]]:
        """A consistent copy of both directions' counters."""
        with self._lock:
            return {d: c.as_dict() for d, c in self.counters.items()}

    def start(self) -> UdpProxy:
        self._thread = threading.Thread(target=self.serve, name="udp-proxy", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._listen_sock.close()
        self._forward_sock.close()

    def __enter__(self) -> UdpProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def serve(self) -> None:
        """Relay until `stop()`; datagrams still queued at that moment are discarded."""
        selector = selectors.DefaultSelector()
        selector.register(self._listen_sock, selectors.EVENT_READ, "forward")
        selector.register(self._forward_sock, selectors.EVENT_READ, "reverse")
        try:
            while not self._stop.is_set():
                timeout = 0.05
                if self._queue:
                    timeout = min(timeout, max(0.0, self._queue[0].due - time.monotonic()))
                for key, _ in selector.select(timeout):
                    self._drain(key.fileobj, key.data)
                self._send_due(time.monotonic())
        finally:
            selector.close()

    def _drain(self, sock: socket.socket, direction: str) -> None:
        while True:
            try:
                got = read_datagram(sock)
            except OSError:
                # ICMP port unreachable from an earlier send (the peer is not up yet): ignore
                continue
            if got is None:
                return
            data, source = got
            now = time.monotonic()
            if direction == "forward":
                self.source_address = source
            self._admit(direction, data, now)

    def _admit(self, direction: str, data: bytes, now: float) -> None:
        imp, rng = self.impairments[direction], self._rng[direction]
        counters = self.counters[direction]
        arrival = next(self._arrivals[direction])
        # a fixed number of draws per datagram keeps the stream aligned whatever the outcome
        u_loss, u_dup, u_reorder = rng.random(3)
        delay = imp.draw_delay_s(rng)
        with self._lock:
            counters.received += 1
            if u_loss * 100.0 < imp.loss_pct:
                counters.dropped += 1
                return
            due = now + delay
            if imp.keep_order:
                due = max(due, self._last_due[direction])
                self._last_due[direction] = due
            entry = self._push(direction, data, due, arrival, now)
            if u_dup * 100.0 < imp.dup_pct:
                counters.duplicated += 1
                self._push(direction, data, due, arrival, now)
            held = self._held[direction]
            if held is not None and not held.cancelled:
                # the held datagram departs right after this one: one slot late
                held.cancelled = True
                self._push(direction, held.data, max(due, now), held.arrival_index, held.arrived)
            self._held[direction] = None
            if u_reorder * 100.0 < imp.reorder_pct:
                counters.reordered += 1
                entry.cancelled = True
                self._held[direction] = self._push(
                    direction, data, due + imp.reorder_hold_ms / 1000.0, arrival, now
                )

    def _push(
        self, direction: str, data: bytes, due: float, arrival: int, arrived: float
    ) -> _Pending:
        entry = _Pending(due, next(self._order), direction, data, arrival, arrived)
        heapq.heappush(self._queue, entry)
        return entry

    def _send_due(self, now: float) -> None:
        while self._queue and self._queue[0].due <= now:
            entry = heapq.heappop(self._queue)
            if entry.cancelled:
                continue
            direction = entry.direction
            with self._lock:
                if self._held[direction] is entry:
                    self._held[direction] = None
                counters = self.counters[direction]
                if direction == "forward":
                    sock, dest = self._forward_sock, self.forward_address
                else:
                    sock, dest = self._listen_sock, self.source_address
                if dest is None:
                    counters.unroutable += 1
                    continue
                if entry.arrival_index < self._last_sent_arrival[direction]:
                    counters.out_of_order += 1
                self._last_sent_arrival[direction] = max(
                    self._last_sent_arrival[direction], entry.arrival_index
                )
            try:
                sock.sendto(entry.data, dest)
            except OSError:
                continue  # a full buffer or an unreachable peer is loss, as on a real link
            sent = time.monotonic()
            with self._lock:
                counters.forwarded += 1
                if sent - entry.due > LATE_S:
                    counters.late += 1
                if self.departures is not None:
                    self.departures.append(
                        Departure(direction, entry.arrival_index, entry.arrived, entry.due, sent)
                    )


# -- command line ---------------------------------------------------------------------------------


#: the impairments' bounds, as Impairment checks them: percentages and milliseconds
PERCENT, MILLISECONDS = (0.0, 100.0), (0.0, 60_000.0)


def _pair(low: float, high: float, unit: str):
    """'X' -> (X, X); 'X,Y' -> (forward X, reverse Y); each finite and in [low, high]."""
    expected = f"a number or FORWARD,REVERSE numbers, each in [{low:g}, {high:g}] {unit}"

    def check(text: str) -> tuple[float, float]:
        try:
            values = [float(p) for p in text.split(",")]
        except ValueError:
            values = []
        if len(values) not in (1, 2) or not all(
            math.isfinite(v) and low <= v <= high for v in values
        ):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return values[0], values[-1]

    return check


_HELP = """\
A seeded UDP impairment proxy between the simulator and a MAVLink client.

  sim (ephemeral port) -> LISTEN  ==proxy==>  FORWARD (client, udpin)     forward direction
  sim (its source)     <- LISTEN  <==proxy==  client's answers            reverse direction

Point the sim at LISTEN (e.g. `tetherkite sim --drone-ports 14540,14550` sends to 14540) and the
client at FORWARD (`tetherkite mission --drone udpin:127.0.0.1:24540`). The client's answers go back
to whichever address last wrote to LISTEN. Give --listen/--forward several times (same count) to
relay several links, e.g. the drone's and the rover's; each pair gets its own seeded streams.

Impairment values are one number for both directions or FORWARD,REVERSE (e.g. --loss 10,0).
Per datagram: loss, then delay+jitter (order kept unless --jitter-reorders, as netem does),
duplication, reordering (held back one slot). Counters are printed at exit (SIGINT/SIGTERM or
--duration).
"""


def build_parser() -> argparse.ArgumentParser:
    p = cli_options.parser(
        "tetherkite proxy", _HELP, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--listen",
        action="append",
        required=True,
        type=cli_options.address,
        metavar="HOST:PORT",
        help="where the sim sends (the proxy binds it)",
    )
    p.add_argument(
        "--forward",
        action="append",
        required=True,
        type=cli_options.address,
        metavar="HOST:PORT",
        help="where the client listens",
    )
    for name, bounds, unit, text in (
        ("loss", PERCENT, "%", "packet loss in percent"),
        ("delay", MILLISECONDS, "ms", "one-way delay in ms"),
        ("jitter", MILLISECONDS, "ms", "jitter in ms: ±half-width (uniform) or standard deviation"),
        ("dup", PERCENT, "%", "duplication in percent"),
        ("reorder", PERCENT, "%", "percent of datagrams held back one slot"),
    ):
        p.add_argument(
            f"--{name}", type=_pair(*bounds, unit), default=(0.0, 0.0), metavar="X[,Y]", help=text
        )
    p.add_argument("--jitter-dist", choices=("uniform", "normal"), default="uniform")
    p.add_argument(
        "--jitter-reorders",
        action="store_true",
        help="let jitter reorder datagrams (netem's behaviour); default keeps order",
    )
    p.add_argument(
        "--reorder-hold",
        type=cli_options.number(*MILLISECONDS, unit="ms"),
        default=100.0,
        metavar="MS",
        help="longest hold of a reordered datagram when nothing follows (default 100)",
    )
    p.add_argument(
        "--seed",
        type=cli_options.integer(0, 2**32 - 1),
        default=0,
        help="seed of every random draw (default 0)",
    )
    p.add_argument(
        "--duration",
        type=cli_options.number(above=0.0, high=MAX_WALL_S, unit="s"),
        default=None,
        metavar="S",
        help="stop after S wall seconds (default: until SIGINT/SIGTERM)",
    )
    p.add_argument(
        "--stats-interval",
        type=cli_options.number(0.0, MAX_WALL_S, unit="s"),
        default=0.0,
        metavar="S",
        help="print the counters every S seconds (default: only at exit)",
    )
    return p


def _impairments(args: argparse.Namespace) -> tuple[Impairment, Impairment]:
    vals = {n: getattr(args, n) for n in ("loss", "delay", "jitter", "dup", "reorder")}

    def one(i: int) -> Impairment:
        return Impairment(
            loss_pct=vals["loss"][i],
            delay_ms=vals["delay"][i],
            jitter_ms=vals["jitter"][i],
            jitter_dist=args.jitter_dist,
            dup_pct=vals["dup"][i],
            reorder_pct=vals["reorder"][i],
            reorder_hold_ms=args.reorder_hold,
            keep_order=not args.jitter_reorders,
        )

    return one(0), one(1)


def _print_stats(proxies: list[UdpProxy]) -> None:
    for p in proxies:
        snap = p.snapshot()
        line = " ".join(
            f"{d}:" + ",".join(f"{k}={v}" for k, v in snap[d].items()) for d in DIRECTIONS
        )
        print(f"proxy {p.listen_address[0]}:{p.listen_address[1]} {line}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if len(args.listen) != len(args.forward):
        parser.error(
            f"--listen/--forward: expected the same count, got {len(args.listen)} and "
            f"{len(args.forward)}"
        )
    fwd, rev = _impairments(args)
    pairs = list(zip(args.listen, args.forward, strict=True))
    seeds = np.random.SeedSequence(args.seed).generate_state(len(pairs))
    proxies = []
    try:
        for (listen, forward), s in zip(pairs, seeds, strict=True):
            proxies.append(UdpProxy(listen, forward, fwd, rev, seed=int(s)).start())
    except OSError as exc:
        print(f"tetherkite proxy: cannot bind: {exc}", file=sys.stderr)
        for p in proxies:
            p.stop()
        return 1
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    for p in proxies:
        print(f"proxy listening {p.listen_address} -> {p.forward_address}", flush=True)
    start = time.monotonic()
    next_stats = start + args.stats_interval if args.stats_interval > 0 else math.inf
    while not stop.is_set():
        now = time.monotonic()
        if args.duration is not None and now - start >= args.duration:
            break
        if now >= next_stats:
            _print_stats(proxies)
            next_stats += args.stats_interval
        stop.wait(0.05)
    for p in proxies:
        p.stop()
    _print_stats(proxies)
    return 0


if __name__ == "__main__":
    sys.exit(main())
