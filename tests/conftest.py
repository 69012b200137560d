"""Fixtures shared by every layer's tests (tests/README.md says what each one is for)."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest

from tests.helpers.simulator import SimRig


@pytest.fixture
def sim_rig() -> Iterator[SimRig]:
    """Simulators (stepped by hand or running in a thread) and pymavlink probes on free loopback
    ports, built by the test; after it, the simulators stopped and closed, then the probes."""
    rig = SimRig()
    try:
        yield rig
    finally:
        rig.close()


@pytest.fixture
def udp_ports():
    """``udp_ports(n)``: n distinct loopback UDP ports the OS reports free (the function
    `tetherkite run` picks its own ports with; helpers outside a test call it directly)."""
    from tetherkite.app.run.command import free_udp_ports

    return free_udp_ports


@pytest.fixture
def tcp_port() -> int:
    """A loopback TCP port the OS reports free (a Dask scheduler's, say)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
