"""The rig of the interop tests (issue 11, "Must show"): the clients people already have, unchanged,
against `tetherkite sim SCENARIO` run as a real process on free loopback ports.

- :func:`running_sim`: the simulator subprocess (`python -m tetherkite sim`), its output kept in a
  file for the failure message, stopped with SIGINT then SIGKILL at the end, also on failure;
- :class:`MavsdkLink`: the real MAVSDK (PyPI `mavsdk` 4.1, the native binding with a synchronous
  API; its C++ core runs in this process, so destroying it is the whole clean-up) on the
  simulator's offboard port, as MAVSDK's own examples connect (`udpin://0.0.0.0:PORT`,
  `first_autopilot`), with the vehicle's STATUSTEXTs kept for failure messages;
- :class:`Mavproxy`: the real MAVProxy (PyPI) driven through pexpect, as ArduPilot's autotest does;
- :class:`WireTap`: a transparent UDP relay between the simulator's ground-station link and a
  ground station that decodes every frame in both directions, so a test can show what MAVProxy
  really put on the wire and what the vehicle answered (heartbeat mode, armed flag, acks);
"""

from __future__ import annotations

import io
import math
import os
import selectors
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pexpect
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.wait import wait_until
from tetherkite.app.run.command import free_udp_ports
from tetherkite.common.px4_modes import Mode

LOOPBACK = "127.0.0.1"


# --------------------------------------------------------------------------- waiting


# --------------------------------------------------------------------------- the simulator


@dataclass
class SimProcess:
    """`tetherkite sim` running: its ports and its combined output (a file, read on demand)."""

    proc: subprocess.Popen
    scenario: str
    offboard_port: int
    gcs_port: int
    log_path: Path

    def output(self, tail: int = 3000) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return text[-tail:]

    def check_alive(self) -> None:
        """Fail at once (not at the next deadline) if the simulator has exited."""
        rc = self.proc.poll()
        if rc is not None:
            raise AssertionError(
                f"tetherkite sim {self.scenario} exited with code {rc}:\n{self.output()}"
            )

    def describe(self) -> str:
        state = "running" if self.proc.poll() is None else f"exited {self.proc.returncode}"
        return f"-- tetherkite sim {self.scenario} ({state}), last output:\n{self.output(1500)}"


@contextmanager
def running_sim(
    scenario: str,
    tmp_path: Path,
    *,
    duration: float | None = 60.0,
    gcs_port: int = 0,
    offboard_port: int | None = None,
    extra: tuple[str, ...] = (),
) -> Iterator[SimProcess]:
    """`python -m tetherkite sim SCENARIO` in real time, the drone's offboard link sent to
    ``offboard_port`` (default: a free one, for MAVSDK) and its ground-station link to
    ``gcs_port`` (0: none).

    The rover's offboard link goes to a socket held here and never read, so the simulator's sends
    never draw ICMP errors; nothing in these tests talks to the rover. ``duration`` bounds the run
    in case the clean-up below never ran (a killed pytest); None: the scenario's own."""
    free_offboard, rover_port = free_udp_ports(2)
    offboard_port = free_offboard if offboard_port is None else offboard_port
    rover_sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rover_sink.bind((LOOPBACK, rover_port))
    log_path = tmp_path / f"sim-{scenario}-{offboard_port}.txt"
    cmd = [sys.executable, "-m", "tetherkite", "sim", scenario]
    if duration is not None:
        cmd += ["--duration", f"{duration:g}"]
    cmd += ["--drone-ports", f"{offboard_port},{gcs_port}", "--rover-ports", f"{rover_port},0"]
    cmd += list(extra)
    log = open(log_path, "w")
    proc = subprocess.Popen(
        cmd,
        stdout=log,
        stderr=subprocess.STDOUT,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        cwd=str(tmp_path),
    )
    sim = SimProcess(proc, scenario, offboard_port, gcs_port, log_path)
    try:
        yield sim
    finally:
        stop_process(proc)
        log.close()
        rover_sink.close()


def stop_process(proc: subprocess.Popen, grace: float = 5.0) -> None:
    """SIGINT (the simulator stops cleanly on it), then SIGKILL after ``grace`` s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=grace)


# --------------------------------------------------------------------------- MAVSDK


class MavsdkLink:
    """MAVSDK connected as its examples connect, with the four plugins the issue names.

    Imports mavsdk lazily so a missing wheel fails the interop tests only, with its own error."""

    def __init__(self, sim: SimProcess, timeout: float = 20.0, port: int | None = None):
        from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.offboard import Offboard
        from mavsdk.plugins.param import Param
        from mavsdk.plugins.telemetry import Telemetry

        self.sim = sim
        self.status_texts: list[str] = []
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            port = sim.offboard_port if port is None else port
            result = self.mavsdk.add_any_connection(f"udpin://0.0.0.0:{port}")
            assert result == ConnectionResult.SUCCESS, f"add_any_connection: {result!r}"
            self.system = self._first_autopilot(timeout)
            self.telemetry = Telemetry(self.system)
            self.action = Action(self.system)
            self.offboard = Offboard(self.system)
            self.param = Param(self.system)
            self.telemetry.subscribe_status_text(
                lambda st, _ud: self.status_texts.append(f"{st.type.name}: {st.text}")
            )
        except BaseException:
            self.close()
            raise

    def _first_autopilot(self, timeout: float):
        # first_autopilot blocks in C for up to its timeout: ask in slices so a simulator that
        # died at start (a bad scenario name, say) fails the test at once with its own message
        deadline = time.monotonic() + timeout
        while True:
            self.sim.check_alive()
            system = self.mavsdk.first_autopilot(0.5)
            if system is not None:
                return system
            if time.monotonic() >= deadline:
                raise AssertionError(
                    f"MAVSDK saw no autopilot within {timeout:g} s\n{self.sim.describe()}"
                )

    def describe(self) -> str:
        """What MAVSDK sees now, the vehicle's last STATUSTEXTs and the simulator's output."""
        tel = getattr(self, "telemetry", None)
        seen = "(no telemetry plugin)"
        if tel is not None:
            seen = (
                f"mode {tel.flight_mode().name}, armed {tel.armed()}, "
                f"landed {tel.landed_state().name}\n{tel.health()}"
            )
        texts = "\n".join(self.status_texts[-15:]) or "(none)"
        return (
            f"-- MAVSDK sees: {seen}\n-- vehicle STATUSTEXT (last 15):\n{texts}\n"
            f"{self.sim.describe()}"
        )

    def wait(
        self, probe: Callable[[], Any], timeout: float, what: str | Callable[[], str], every=0.05
    ):
        def checked():
            self.sim.check_alive()
            return probe()

        return wait_until(checked, timeout, what, every=every, context=self.describe)

    def attitude(self, timeout: float = 10.0):
        """The first finite EulerAngle (MAVSDK reports NaN until ATTITUDE has arrived)."""

        def finite_attitude():
            a = self.telemetry.attitude_euler()
            return a if finite(a.roll_deg, a.pitch_deg, a.yaw_deg) else None

        return self.wait(finite_attitude, timeout, "ATTITUDE reaches MAVSDK's telemetry")

    def close(self) -> None:
        # stops MAVSDK's threads, its 20 Hz offboard resend and the socket (idempotent)
        self.mavsdk.destroy()


@contextmanager
def mavsdk_link(
    sim: SimProcess, timeout: float = 20.0, port: int | None = None
) -> Iterator[MavsdkLink]:
    """MAVSDK on the simulator's offboard port (or on ``port``, its ground-station one)."""
    link = MavsdkLink(sim, timeout, port)
    try:
        yield link
    finally:
        link.close()


def finite(*values: float) -> bool:
    return all(v is not None and math.isfinite(v) for v in values)


# --------------------------------------------------------------------------- the wire tap


@dataclass
class Seen:
    t: float  # time.monotonic() at arrival
    msg: Any  # a pymavlink message


@dataclass
class WireTap:
    """A UDP relay that records, decoded, every MAVLink frame between the simulator's
    ground-station link and a ground station listening (``udpin``) on ``client_port``.

    Tell the simulator to send its ground-station link to :attr:`port`; what arrives there goes
    on to the ground station from a socket of the relay's, and whatever the ground station answers
    to that socket goes back to the simulator from :attr:`port` (so the simulator sees one peer)."""

    client_port: int
    from_vehicle: list[Seen] = field(default_factory=list)
    from_client: list[Seen] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_sock.bind((LOOPBACK, 0))
        self._client_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._client_sock.bind((LOOPBACK, 0))
        self.port = self._vehicle_sock.getsockname()[1]
        self._vehicle_addr: tuple[str, int] | None = None
        self._parsers = {"vehicle": _parser(), "client": _parser()}
        self._thread = threading.Thread(target=self._run, daemon=True, name="wire-tap")
        self._thread.start()

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._vehicle_sock, selectors.EVENT_READ, "vehicle")
        sel.register(self._client_sock, selectors.EVENT_READ, "client")
        while not self._stop.is_set():
            for key, _ in sel.select(timeout=0.1):
                try:
                    data, addr = key.fileobj.recvfrom(65535)
                except OSError:  # ICMP echo of an earlier send to a port nobody bound yet
                    continue
                try:
                    if key.data == "vehicle":
                        self._vehicle_addr = addr
                        self._client_sock.sendto(data, (LOOPBACK, self.client_port))
                    elif self._vehicle_addr is not None:
                        self._vehicle_sock.sendto(data, self._vehicle_addr)
                except OSError:
                    pass
                self._record(key.data, data)
        sel.close()

    def _record(self, side: str, data: bytes) -> None:
        try:
            msgs = self._parsers[side].parse_buffer(data) or []
        except Exception:  # a frame the dialect cannot decode is not the test's business
            msgs = []
        now = time.monotonic()
        with self._lock:
            (self.from_vehicle if side == "vehicle" else self.from_client).extend(
                Seen(now, m) for m in msgs
            )

    def sent(self, kind: str, since: float = 0.0) -> list[Seen]:
        """Messages of type ``kind`` the ground station sent at or after ``since``."""
        with self._lock:
            return [s for s in self.from_client if s.t >= since and s.msg.get_type() == kind]

    def received(self, kind: str, since: float = 0.0, sysid: int = 1) -> list[Seen]:
        """Messages of type ``kind`` from vehicle ``sysid`` (component 1) since ``since``."""
        with self._lock:
            return [
                s
                for s in self.from_vehicle
                if s.t >= since
                and s.msg.get_type() == kind
                and s.msg.get_srcSystem() == sysid
                and s.msg.get_srcComponent() == 1
            ]

    def last_heartbeat(self, since: float = 0.0):
        beats = self.received("HEARTBEAT", since)
        return beats[-1].msg if beats else None

    def mode(self, since: float = 0.0) -> str | None:
        """The drone's PX4 mode ('AUTO.LOITER') in its latest heartbeat since ``since``."""
        hb = self.last_heartbeat(since)
        return Mode.from_custom_mode(hb.custom_mode).name if hb is not None else None

    def armed(self, since: float = 0.0) -> bool | None:
        hb = self.last_heartbeat(since)
        if hb is None:
            return None
        return bool(hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)

    def acks(self, command: int, since: float = 0.0) -> list[int]:
        """COMMAND_ACK results for ``command`` since ``since``."""
        return [
            s.msg.result for s in self.received("COMMAND_ACK", since) if s.msg.command == command
        ]

    def rate(self, kind: str, window: float = 1.0) -> float | None:
        """Messages of type ``kind`` per second from the vehicle over the last ``window`` s;
        None until the tap has listened to the vehicle for that long."""
        now = time.monotonic()
        with self._lock:
            listening = self.from_vehicle and now - self.from_vehicle[0].t >= window
        if not listening:
            return None
        return sum(1 for s in self.received(kind, now - window) if s.t <= now) / window

    def __enter__(self) -> WireTap:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._vehicle_sock.close()
        self._client_sock.close()


def _parser():
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    return mav


# --------------------------------------------------------------------------- MAVProxy


class Mavproxy:
    """MAVProxy (PyPI) on ``udpin:127.0.0.1:PORT`` in a pty, driven with pexpect.

    Its terminal output is kept (:attr:`transcript`) for the failure message. While a test waits
    on something else, :meth:`pump` keeps reading the terminal: MAVProxy blocks once its pty is
    full."""

    def __init__(self, port: int, workdir: Path, timeout: float = 20.0):
        exe = shutil.which("mavproxy.py")
        assert exe, "MAVProxy is a test dependency (pyproject [test])"
        self.transcript = io.StringIO()
        self.child = pexpect.spawn(
            sys.executable,
            [
                exe,
                f"--master=udpin:{LOOPBACK}:{port}",
                "--target-system=1",
                f"--state-basedir={workdir}",
                "--logfile",
                str(workdir / "mavproxy.tlog"),
                # straight to PARAM_REQUEST_LIST: MAVProxy first tries MAVLink FTP for the
                # parameter file, which the simulator does not serve, and waits ~10 s for it
                "--cmd",
                "set param_ftp 0",
            ],
            encoding="utf-8",
            timeout=timeout,
            cwd=str(workdir),
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
        self.child.logfile_read = self.transcript

    def expect(self, pattern, timeout: float = 10.0):
        """Wait for ``pattern`` (regex or list) in MAVProxy's output; the match on success."""
        try:
            self.child.expect(pattern, timeout=timeout)
        except (pexpect.TIMEOUT, pexpect.EOF) as err:
            raise AssertionError(
                f"MAVProxy: {pattern!r} not seen within {timeout:g} s ({type(err).__name__})\n"
                f"{self.describe()}"
            ) from None
        return self.child.match

    def send(self, line: str) -> float:
        """Type ``line``; returns the time just before, for WireTap queries."""
        t = time.monotonic()
        self.child.sendline(line)
        return t

    def pump(self, seconds: float) -> None:
        """Read MAVProxy's output for ``seconds`` (a wait_until tick)."""
        try:
            self.child.expect([pexpect.TIMEOUT, pexpect.EOF], timeout=seconds)
        except pexpect.ExceptionPexpect:
            pass

    def describe(self) -> str:
        return f"-- MAVProxy output (tail):\n{self.transcript.getvalue()[-2500:]}"

    def close(self) -> None:
        if self.child.isalive():
            try:
                self.child.sendline("exit")
                self.child.expect(pexpect.EOF, timeout=3)
            except pexpect.ExceptionPexpect:
                pass
        self.child.close(force=True)


@dataclass
class GroundStation:
    """The simulator with MAVProxy on its ground-station port through a WireTap."""

    sim: SimProcess
    tap: WireTap
    mavproxy: Mavproxy

    def describe(self) -> str:
        return f"{self.mavproxy.describe()}\n{self.sim.describe()}"

    def wait(self, probe: Callable[[], Any], timeout: float, what: str | Callable[[], str]) -> Any:
        def checked():
            self.sim.check_alive()
            return probe()

        return wait_until(
            checked, timeout, what, context=self.describe, tick=self.mavproxy.pump, every=0.05
        )


@contextmanager
def ground_station(
    scenario: str, tmp_path: Path, *, duration: float | None = 60.0
) -> Iterator[GroundStation]:
    """The simulator running ``scenario``, MAVProxy on its ground-station link behind a WireTap,
    MAVProxy having detected the vehicle. The offboard port (``gs.sim.offboard_port``) is free
    for a MAVSDK link. Everything is stopped at the end."""
    (mavproxy_port,) = free_udp_ports(1)
    tap = WireTap(mavproxy_port)
    try:
        with running_sim(scenario, tmp_path, duration=duration, gcs_port=tap.port) as sim:
            mp = Mavproxy(mavproxy_port, tmp_path)
            try:
                gs = GroundStation(sim, tap, mp)
                # PX4's mode names are known to MAVProxy only after a PX4 heartbeat
                gs.wait(
                    lambda: "Detected vehicle 1:1" in mp.transcript.getvalue(),
                    20,
                    "MAVProxy detects the vehicle",
                )
                yield gs
            finally:
                mp.close()
    finally:
        tap.close()
