"""MAVProxy (the real ground station from PyPI), driven through pexpect as ArduPilot's autotest
does, against the drone's ground-station port: sees the vehicle, reads a parameter, arms,
changes mode."""

import shutil
import sys

import pexpect
import pytest

from tetherkite.autopilot.params import AutopilotParams

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


def test_mavproxy_sees_reads_arms_and_changes_mode(tmp_path, sim_rig, udp_ports):
    from tetherkite.sim.params import WorldParams

    exe = shutil.which("mavproxy.py")
    assert exe, "MAVProxy is a test dependency (pyproject [test])"
    (gcs_port,) = udp_ports(1)
    probes = [sim_rig.probe() for _ in range(3)]
    sim = sim_rig.simulator(
        WorldParams(),
        AutopilotParams(),
        drone_ports=(probes[0].port, gcs_port),
        rover_ports=(probes[1].port, probes[2].port),
    )
    sim_rig.start(sim)
    child = pexpect.spawn(
        sys.executable,
        [
            exe,
            f"--master=udpin:127.0.0.1:{gcs_port}",
            "--target-system=1",
            f"--state-basedir={tmp_path}",
            "--logfile",
            str(tmp_path / "mav.tlog"),
        ],
        encoding="utf-8",
        timeout=30,
        cwd=str(tmp_path),
    )
    try:
        child.expect(["Detected vehicle 1:1", "online system 1"])
        child.expect(r"Saved (\d+) parameters")  # the whole list came over PARAM_REQUEST_LIST
        assert int(child.match.group(1)) == len(sim.drone_mavlink.table)
        child.sendline("param show MPC_THR_HOVER")
        phys = sim.drone.physics
        child.expect(r"MPC_THR_HOVER\s+([0-9.]+)")
        assert float(child.match.group(1)) == pytest.approx(phys.hover_thrust, abs=1e-3)
        child.sendline("arm throttle")
        child.expect("Armed")
        assert sim.drone.commander.armed
        # `mode LOITER` hits a MAVProxy 1.8 / pymavlink 2.4.50 bug for PX4 (the mode tuple is
        # sent as param1: "required argument is not a float"), so send what it would have sent
        # The drone boots in AUTO.LOITER (PX4's boot mode): go to POSCTL and back
        assert sim.drone.commander.mode.custom_mode == (4 << 16) | (3 << 24)
        child.sendline("long DO_SET_MODE 1 3 0")
        child.expect("Mode POSCTL")
        assert sim.drone.commander.mode.custom_mode == 3 << 16
        child.sendline("long DO_SET_MODE 1 4 3")
        child.expect("Mode AUTO.LOITER")
        assert sim.drone.commander.mode.custom_mode == (4 << 16) | (3 << 24)
        child.sendline("disarm")
        child.expect("Disarmed")
    finally:
        child.sendline("exit")
        child.close(force=True)
