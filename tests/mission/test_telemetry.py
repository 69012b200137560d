"""The ground side's view of a vehicle: stale, duplicated and reordered telemetry never wins."""

import os

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from tetherkite.mission.telemetry import VehicleState  # noqa: E402

MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def _wire(msg):
    """Pack and parse, as a message arrives from the network."""
    return MAV.parse_buffer(msg.pack(MAV))[0]


def _lpn(ms, x):
    return _wire(mavlink.MAVLink_local_position_ned_message(ms, x, 0, 0, 0, 0, 0))


def test_out_of_order_and_duplicated_positions_are_dropped():
    st = VehicleState()
    for ms, x in ((100, 1.0), (120, 2.0), (110, 9.0), (120, 9.0), (140, 3.0)):
        st.handle(_lpn(ms, x))
    assert st.pos_ned[0] == 3.0 and st.position_t == 0.14
    assert st.stale_dropped == 2


def test_a_restarted_vehicle_is_followed_once_its_clock_jumps_back():
    st = VehicleState()
    st.handle(_lpn(30_000, 5.0))
    st.handle(_lpn(200, 1.0))  # 29.8 s back: a new boot, not a late datagram
    assert st.pos_ned[0] == 1.0 and st.restarts == 1


def test_loadcell_samples_are_queued_in_time_order_without_repeats():
    st = VehicleState()

    def dv(us, x):
        return _wire(mavlink.MAVLink_debug_vect_message(b"TETHER", us, x, 0.0, 0.0))

    for us, x in ((1000, 1.0), (13500, 2.0), (13500, 2.0), (7000, 7.0), (26000, float("nan"))):
        st.handle(dv(us, x))
    st.handle(_wire(mavlink.MAVLink_debug_vect_message(b"OTHER", 40000, 5.0, 0, 0)))
    samples = st.take_samples()
    assert [s.t for s in samples] == [0.001, 0.0135]
    assert np.array_equal(samples[-1].force_ned, [2.0, 0.0, 0.0])
    assert st.take_samples() == [] and st.stale_dropped == 3


def _vehicle_traffic(sysid: int, seed: int) -> list[bytes]:
    """Datagrams of a vehicle's telemetry: what the client reads, what it never reads
    (GLOBAL_POSITION_INT, VFR_HUD, SYS_STATUS), a stranger's heartbeat, garbage and a signed
    frame (pymavlink's path)."""
    rng = np.random.default_rng(seed)
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    stranger = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
    signer = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    signer.signing.secret_key, signer.signing.sign_outgoing = bytes(32), True
    m = mavlink
    out = [m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(stranger)]  # a GCS: ignored
    for i in range(200):
        ms, x = 1000 + 20 * int(rng.integers(-2, 3) + i), float(rng.normal())
        parted = 1024 if i == 150 else 0  # MAV_WINCH_STATUS_ABANDON_LINE
        frames = [
            m.MAVLink_heartbeat_message(2, 12, 129, 6 << 16, 4, 3),
            m.MAVLink_attitude_message(ms, x, -x, 0.5, 0.1, 0.2, 0.3),
            m.MAVLink_global_position_int_message(ms, 1, 2, 3, 4, 5, 6, 7, 8),
            m.MAVLink_local_position_ned_message(ms, x, 2 * x, -3.0, 0.1, 0.2, 0.3),
            m.MAVLink_vfr_hud_message(1.0, 2.0, 90, 50, 10.0, 0.5),
            m.MAVLink_debug_vect_message(b"TETHER", 1000 * ms, x, 0.0, -9.0),
            m.MAVLink_system_time_message(0, ms),
            m.MAVLink_sys_status_message(0, 0, 0, 500, 12000, -1, -1, 0, 0, 0, 0, 0, 0),
            m.MAVLink_winch_status_message(1000 * ms, 5.0 + x, 0.1, 2.0, 0, 0, 0, parted),
        ]
        if i % 40 == 7:
            frames.append(m.MAVLink_command_ack_message(176, 0))
            frames.append(m.MAVLink_param_value_message(b"MPC_THR_HOVER", x, 9, 1, 0))
            frames.append(m.MAVLink_statustext_message(6, b"Tether parted at %d" % i))
        out.append(b"".join(f.pack(mav) for f in frames))
        if i % 50 == 3:
            out.append(bytes(rng.integers(0, 256, 40, dtype=np.uint8)))
            out.append(m.MAVLink_param_value_message(b"SIGNED", 1.0, 9, 1, 0).pack(signer))
    return out


def _tlog_frames(data: bytes) -> list[bytes]:
    """The frames of a .tlog, their 8-byte time stamps stripped (MAVLink 2 frames only)."""
    out, i = [], 0
    while i < len(data):
        i += 8
        n = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        out.append(data[i : i + n])
        i += n
    return out


def test_the_client_building_only_what_it_reads_ends_in_the_same_state(tmp_path):
    """Vehicles.pump builds only the messages it acts on (READ_IDS): the vehicles' states, the
    winch, the links' counters and the tlog come out as folding in every message would."""
    from tetherkite.common.transport import MemoryNetwork
    from tetherkite.mission.config import MissionConfig
    from tetherkite.mission.link import TlogWriter
    from tetherkite.mission.vehicles import READ_IDS, Vehicles

    def fly(path, lazy: bool):
        net = MemoryNetwork()
        v = Vehicles(MissionConfig(), None, net)
        tlog = TlogWriter(path)
        for link in v.links.values():
            link.tlog = tlog
        sender = net.open("127.0.0.1", 0)
        for k, (name, link) in enumerate(v.links.items()):
            for data in _vehicle_traffic(k + 1, k):
                sender.send(data, link.local_address)
                if lazy:
                    v.pump(0.0)
                else:  # every message built and handed to the same handler
                    for msg in link.poll():
                        v._handle(name, msg)
        tlog.close()
        counts = [(lk.received, lk.datagrams, lk.bad_data) for lk in v.links.values()]
        return repr((v.state, v.winch, counts)), _tlog_frames(path.read_bytes())

    lazy, lazy_log = fly(tmp_path / "lazy.tlog", True)
    full, full_log = fly(tmp_path / "full.tlog", False)
    assert lazy == full
    assert "MPC_THR_HOVER" in lazy and "parted_at=None" not in lazy
    assert mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT not in READ_IDS
    assert lazy_log == full_log and len(lazy_log) > 3000


def test_handled_names_every_message_the_state_folds_in():
    """The links build only HANDLED's messages for the state (the rest never reach it): a kind
    VehicleState.handle acts on but HANDLED misses would be silently lost."""
    import inspect
    import re

    from tetherkite.mission.telemetry import HANDLED, HANDLED_IDS

    kinds = re.findall(r'kind == "(\w+)"', inspect.getsource(VehicleState.handle))
    assert sorted(kinds) == sorted(HANDLED)
    assert {mavlink.mavlink_map[i].msgname for i in HANDLED_IDS} == set(HANDLED)
