"""PX4's custom_mode encoding (tetherkite.common.px4_modes), as both ends read and write it."""

from tetherkite.common.px4_modes import LAND, LOITER, OFFBOARD, STABILIZED, MainMode, Mode


def test_custom_mode_holds_main_mode_in_bits_16_23_and_sub_mode_in_24_31():
    assert OFFBOARD.custom_mode == 0x00060000
    assert LOITER.custom_mode == (4 << 16) | (3 << 24)
    assert LAND.custom_mode == (4 << 16) | (6 << 24)
    for mode in (STABILIZED, OFFBOARD, LAND, LOITER, Mode(9), Mode(MainMode.AUTO, 9)):
        assert Mode.from_custom_mode(mode.custom_mode) == mode
    assert Mode.from_custom_mode(0xFF | LOITER.custom_mode) == LOITER  # base bits are not ours


def test_names_read_like_px4s_and_unknown_numbers_still_read():
    assert [m.name for m in (STABILIZED, OFFBOARD, LAND, LOITER)] == [
        "STABILIZED",
        "OFFBOARD",
        "AUTO.LAND",
        "AUTO.LOITER",
    ]
    assert Mode(9).name == "MODE9" and Mode(MainMode.AUTO, 9).name == "AUTO.9"
