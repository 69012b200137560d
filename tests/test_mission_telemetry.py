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
