"""The impairment proxy over real loopback sockets: achieved loss, delay, duplication and
reordering measured against the settings, routing of the reverse direction, seeding."""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np
import pytest

from tetherkite.app.proxy import Impairment, UdpProxy

LOOP = "127.0.0.1"
_FMT = "!Id"  # sequence number, send time (time.time(), s)


def _udp(port: int = 0) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
    s.bind((LOOP, port))
    return s


def _drain(sock: socket.socket, quiet_s: float = 0.3) -> list[tuple[int, float, float]]:
    """(seq, sent, arrived) of every datagram until the socket stays quiet for `quiet_s`."""
    out = []
    sock.settimeout(quiet_s)
    while True:
        try:
            data = sock.recv(2048)
        except TimeoutError:
            return out
        seq, sent = struct.unpack_from(_FMT, data)
        out.append((seq, sent, time.time()))


class _Receiver(threading.Thread):
    """Reads while the test sends, so that arrival times are the link's, not the moment the
    test got round to reading them."""

    def __init__(self, sock: socket.socket, quiet_s: float = 0.3) -> None:
        super().__init__(daemon=True)
        self.sock, self.quiet_s, self.got = sock, quiet_s, []

    def run(self) -> None:
        self.got = _drain(self.sock, self.quiet_s)


def _relay(imp: Impairment, n: int, spacing_s: float, seed: int = 1, reverse=None):
    """Send n numbered datagrams sim -> proxy -> client; return (received, proxy snapshot,
    the proxy's departures: its trace of what it drew and when it sent)."""
    client = _udp()
    sim = _udp()
    receiver = _Receiver(client, quiet_s=0.4)
    with UdpProxy((LOOP, 0), client.getsockname(), imp, reverse, seed=seed, trace=True) as proxy:
        receiver.start()
        for i in range(n):
            sim.sendto(struct.pack(_FMT, i, time.time()) + b"x" * 20, proxy.listen_address)
            # paced with sleep, not a busy loop: the proxy thread needs the GIL to keep time,
            # and the kernel must never drop (the losses must be the proxy's only)
            time.sleep(spacing_s)
        receiver.join()
        got = receiver.got
        snap = proxy.snapshot()
        departures = list(proxy.departures)
    client.close()
    sim.close()
    assert snap["forward"]["received"] == n, "kernel dropped datagrams: the test is invalid"
    return got, snap, departures


EXTRA_MEDIAN_MS = 1.5


def _drawn_and_extra_ms(got, departures):
    """Per datagram (by sequence number): the delay the proxy scheduled (due - arrival at the
    proxy) and what the machine added on top of it end to end (the proxy's own lateness, the
    loopback, the receiving thread's wake-up).

    The schedule is the impairment and is judged exactly; the extra is this shared machine's
    scheduling noise, judged only on its median (its tail is measured by bench/proxy.py). The
    bound on that median, EXTRA_MEDIAN_MS, is the tolerance the mean had when it was judged end to
    end: the proxy's timer (epoll) rounds its waits up to the millisecond, so about 0.5 ms of it
    is the design's."""
    # the sender is one socket on loopback: the proxy receives in sequence order
    assert sorted(d.arrival_index for d in departures) == sorted(s for s, _, _ in got)
    drawn = {d.arrival_index: (d.due - d.arrived) * 1000.0 for d in departures}
    seqs = [s for s, _, _ in got]
    scheduled = np.array([drawn[s] for s in seqs])
    measured = np.array([(r - s) * 1000.0 for _, s, r in got])
    late_ms = np.array([(d.sent - d.due) * 1000.0 for d in departures])
    assert late_ms.min() >= 0.0, "the proxy sent a datagram before its due time"
    return scheduled, measured - scheduled, late_ms


def test_loss_rate_matches_setting_within_binomial_bounds():
    n, p = 5000, 0.10
    got, snap, _ = _relay(Impairment(loss_pct=10.0), n, spacing_s=0.0001)
    lost = n - len(got)
    sigma = np.sqrt(p * (1 - p) / n)
    assert abs(lost / n - p) < 4 * sigma, f"loss {lost / n:.4f} vs {p}"
    assert snap["forward"]["dropped"] == lost
    assert snap["forward"]["forwarded"] == len(got)


def test_delay_and_uniform_jitter_distribution():
    # 20 ± 10 ms uniform: every datagram scheduled between 10 and 30 ms after it arrived
    imp = Impairment(delay_ms=20.0, jitter_ms=10.0, keep_order=False)
    got, snap, departures = _relay(imp, 600, spacing_s=0.002)
    assert len(got) == 600 and snap["forward"]["forwarded"] == 600
    scheduled, extra, late = _drawn_and_extra_ms(got, departures)
    assert 10.0 <= scheduled.min() and scheduled.max() <= 30.0
    # uniform on ±10 ms: mean 20 ms (standard error 0.24 ms), standard deviation 10 / sqrt(3)
    # = 5.77 ms (standard error 0.11 ms)
    assert abs(scheduled.mean() - 20.0) < 1.0, f"mean {scheduled.mean():.2f} ms"
    assert abs(scheduled.std() - 10.0 / np.sqrt(3.0)) < 0.5, f"std {scheduled.std():.2f} ms"
    # carried out: never early end to end, and on time but for the machine's noise
    assert extra.min() >= -0.2, f"a datagram arrived {-extra.min():.2f} ms early"
    assert np.median(extra) <= EXTRA_MEDIAN_MS, f"median lateness {np.median(extra):.2f} ms"
    assert np.median(late) <= EXTRA_MEDIAN_MS and snap["forward"]["late"] == int(np.sum(late > 2.0))
    # jitter larger than the spacing reorders some datagrams, as netem does
    seqs = [s for s, _, _ in got]
    assert seqs != sorted(seqs)
    assert snap["forward"]["out_of_order"] > 0


def test_normal_jitter_standard_deviation():
    imp = Impairment(delay_ms=30.0, jitter_ms=5.0, jitter_dist="normal", keep_order=False)
    got, _, departures = _relay(imp, 600, 0.002)
    scheduled, extra, _ = _drawn_and_extra_ms(got, departures)
    # standard errors: mean 0.20 ms, standard deviation 0.14 ms
    assert abs(scheduled.mean() - 30.0) < 1.0, f"mean {scheduled.mean():.2f} ms"
    assert abs(scheduled.std() - 5.0) < 0.6, f"std {scheduled.std():.2f} ms"
    assert extra.min() >= -0.2 and np.median(extra) <= EXTRA_MEDIAN_MS


def test_jitter_keeps_order_by_default_and_only_varies_the_delay():
    # 5 ms spacing, 20 +- 10 ms: without the order rule about a third would overtake
    got, snap, departures = _relay(Impairment(delay_ms=20.0, jitter_ms=10.0), 400, spacing_s=0.005)
    seqs = [s for s, _, _ in got]
    assert seqs == list(range(400)) and snap["forward"]["out_of_order"] == 0
    by_arrival = sorted(departures, key=lambda d: d.arrival_index)
    dues = [d.due for d in by_arrival]
    assert dues == sorted(dues), "a datagram was scheduled before its predecessor"
    scheduled, extra, _ = _drawn_and_extra_ms(got, departures)
    # waiting for a predecessor drawn later only ever adds delay, and that predecessor was due
    # at most 30 ms after its own, earlier arrival: the schedule stays within 10..30 ms
    assert 10.0 <= scheduled.min() and scheduled.max() <= 30.0
    assert 20.0 - 0.5 <= scheduled.mean() <= 26.0, f"mean {scheduled.mean():.2f} ms"
    assert scheduled.std() > 3.0  # still jittered
    assert extra.min() >= -0.2 and np.median(extra) <= EXTRA_MEDIAN_MS


def test_duplication_rate_and_counters():
    n = 4000
    got, snap, _ = _relay(Impairment(dup_pct=5.0), n, spacing_s=0.0001)
    seqs = [s for s, _, _ in got]
    dups = len(seqs) - len(set(seqs))
    assert set(seqs) == set(range(n)), "duplication must not lose anything"
    assert abs(dups / n - 0.05) < 4 * np.sqrt(0.05 * 0.95 / n), f"dup {dups / n:.4f}"
    assert snap["forward"]["duplicated"] == dups
    assert snap["forward"]["forwarded"] == n + dups


def test_reordering_holds_back_exactly_one_slot():
    n = 2000
    got, snap, _ = _relay(Impairment(reorder_pct=5.0), n, spacing_s=0.0005)
    seqs = [s for s, _, _ in got]
    assert sorted(seqs) == list(range(n)), "reordering must neither lose nor duplicate"
    held = snap["forward"]["reordered"]
    assert abs(held / n - 0.05) < 4 * np.sqrt(0.05 * 0.95 / n), f"reorder {held / n:.4f}"
    # each held datagram arrives right after its successor: the sequence ... i+1, i, i+2 ...
    late = [k for k in range(1, len(seqs)) if seqs[k] < seqs[k - 1]]
    assert len(late) == snap["forward"]["out_of_order"]
    for k in late:
        assert seqs[k] == seqs[k - 1] - 1 or seqs[k - 1] - seqs[k] <= 2, seqs[k - 2 : k + 2]
    assert len(late) >= 0.9 * held  # a held one followed by another held one counts once


def test_held_datagram_released_after_hold_time_on_a_quiet_link():
    client, sim = _udp(), _udp()
    imp = Impairment(reorder_pct=100.0, reorder_hold_ms=40.0)
    with UdpProxy((LOOP, 0), client.getsockname(), imp, seed=3) as proxy:
        t0 = time.time()
        sim.sendto(struct.pack(_FMT, 0, t0), proxy.listen_address)
        got = _drain(client, quiet_s=0.3)
    client.close()
    sim.close()
    assert len(got) == 1
    assert 0.040 - 0.001 <= got[0][2] - t0 < 0.040 + 0.02


def test_reverse_direction_reaches_the_latest_sim_address_with_its_own_impairment():
    client = _udp()
    fwd, rev = Impairment(), Impairment(loss_pct=50.0)
    with UdpProxy((LOOP, 0), client.getsockname(), fwd, rev, seed=5) as proxy:
        replies = {}
        for name in ("first sim", "restarted sim"):
            sim = _udp()
            sim.sendto(b"hello", proxy.listen_address)
            client.settimeout(1.0)
            data, relay = client.recvfrom(2048)
            assert data == b"hello" and relay != sim.getsockname()  # relayed, not direct
            for i in range(400):
                client.sendto(struct.pack(_FMT, i, time.time()), relay)
                time.sleep(0.0001)
            replies[name] = len(_drain(sim, quiet_s=0.2))
            sim.close()
        snap = proxy.snapshot()
    client.close()
    for name, count in replies.items():
        assert abs(count / 400 - 0.5) < 4 * np.sqrt(0.25 / 400), f"{name}: {count}/400"
    assert snap["reverse"]["received"] == 800
    assert snap["reverse"]["forwarded"] == sum(replies.values())
    assert snap["forward"]["dropped"] == 0


def test_same_seed_same_losses_other_seed_other_losses():
    imp = Impairment(loss_pct=30.0)
    runs = [_relay(imp, 600, 0.0002, seed=s)[0] for s in (7, 7, 8)]
    kept = [frozenset(seq for seq, _, _ in r) for r in runs]
    assert kept[0] == kept[1]
    assert kept[0] != kept[2]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"loss_pct": 150.0}, "loss_pct"),
        ({"dup_pct": -1.0}, "dup_pct"),
        ({"delay_ms": float("nan")}, "delay_ms"),
        ({"jitter_dist": "pareto"}, "jitter_dist"),
    ],
)
def test_bad_impairment_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Impairment(**kwargs)
