"""The run log formats its rows after the tick, in bulk, and writes the bytes it always wrote.

mission/runlog.py keeps each tick's values and formats them at a flush (every FLUSH_EVERY_S wall
seconds, every MAX_PENDING rows, at close); the explanations are built then from the numbers the
controller kept (tetherkite.mission.explain.TickExplanation), through a JSON template. Here:
the fast CSV line equals csv.writer's, the template JSON equals json's encoding of the EXPL dict,
the lazy explanation equals the eager one, and no row is lost at close or past the flush time.
"""

import csv
import io
import json
import math
import time

import numpy as np
import pytest

from tetherkite.common import frames
from tetherkite.mission import runlog
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.explain import TickExplanation, explain, explain_json
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy
from tetherkite.mission.fuzzy_rules import axis_tables

ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False)


def _systems():
    cfg = ControllerConfig()
    return [CompiledFuzzy(axis_tables(a, getattr(cfg, a))) for a in ("pitch", "yaw")]


def _inputs(rng, n):
    # inside the universes, at their edges and beyond them (clipped), and exact zeros
    pts = list(zip(rng.uniform(-6, 6, n), rng.uniform(-12, 12, n), strict=True))
    return [(float(a), float(b)) for a, b in pts] + [(0.0, 0.0), (-0.0, 4.0), (100.0, -100.0)]


def test_parts_are_evaluate_fulls_numbers():
    rng = np.random.default_rng(3)
    for c in _systems():
        for x1, x2 in _inputs(rng, 300):
            r = c.evaluate_full(x1, x2)
            a, b, mu1, mu2, firing, cuts = c.parts(x1, x2)
            assert (a, b) == r.inputs
            assert mu1 == r.mu1.tolist() and mu2 == r.mu2.tolist()
            assert firing == r.firing.tolist() and cuts == r.cuts.tolist()
            assert c.evaluate(x1, x2) == r.output


def test_template_json_is_jsons_encoding_of_the_dict():
    rng = np.random.default_rng(4)
    for c in _systems():
        for x1, x2 in _inputs(rng, 300):
            r = c.evaluate_full(x1, x2)
            expected = ENCODER.encode(explain(c, r, (x1, x2)))
            _, _, mu1, mu2, firing, cuts = c.parts(x1, x2)
            for top in (3, 0, 30):
                text = explain_json(c, (x1, x2), mu1, mu2, firing, cuts, r.output, top)
                assert text == ENCODER.encode(explain(c, r, (x1, x2), top=top))
            assert explain_json(c, (x1, x2), mu1, mu2, firing, cuts, r.output) == expected


def test_template_json_gives_way_for_non_finite_numbers():
    c = _systems()[0]
    _, _, mu1, mu2, firing, cuts = c.parts(0.1, 0.2)
    assert explain_json(c, (math.nan, 0.2), mu1, mu2, firing, cuts, 0.0) is None
    line = runlog._explanation_line(1.0, {"pitch": {"x": math.inf}, "yaw": None})
    assert line == '{"t":1.0,"pitch":{"x":null},"yaw":null}'


def test_tick_explanation_is_the_eager_explanation():
    pitch, yaw = _systems()
    out_p, out_y = pitch.evaluate(-0.7, 0.3), yaw.evaluate(0.2, -1.5)
    lazy = TickExplanation({"pitch": (pitch, (-0.7, 0.3), out_p), "yaw": (yaw, (0.2, -1.5), out_y)})
    assert "pitch" in lazy and "roll" not in lazy and len(lazy) == 2
    assert lazy._dict is None  # membership and length build nothing
    eager = {
        "pitch": explain(pitch, pitch.evaluate_full(-0.7, 0.3), (-0.7, 0.3)),
        "yaw": explain(yaw, yaw.evaluate_full(0.2, -1.5), (0.2, -1.5)),
    }
    assert lazy.json_text("yaw") == ENCODER.encode(eager["yaw"])
    assert dict(lazy) == eager and lazy["pitch"]["output"] == out_p


def _csv_writer_line(row):
    out = io.StringIO()
    csv.writer(out).writerow([runlog._cell(v) for v in row])
    return out.getvalue()


def test_fast_csv_line_is_csv_writers():
    n = len(runlog.CSV_COLUMNS)
    rows = [
        [0.02, "OFFBOARD", True] + [0.1 * k - 1.3 for k in range(n - 3)],
        [0.04, "LOITER", False]
        + [math.nan, None, -0.0, 0.0, math.inf, -math.inf, 7] * 6
        + [1.5, 2, 3.5],
        [0.06, "A,B", np.True_] + [np.float64(0.1), np.float32(0.1), np.bool_(False)] * 15,
        [math.nan, None, 1] + ['say "hi"', "x\ny", 3.25] * 15,
    ]
    for row in rows:
        assert len(row) == n
        assert runlog._csv_line(row) == _csv_writer_line(row)


def _tick(t):
    return [t, "OFFBOARD", True] + [t] * (len(runlog.CSV_COLUMNS) - 3)


@pytest.mark.parametrize("writer", ["inline", "process"])
def test_every_row_on_disk_once_closed(tmp_path, writer):
    log = runlog.RunLog(tmp_path, flush_every=1e9, writer=writer)  # nothing flushed on time
    for k in range(runlog.MAX_PENDING + 10):  # one flush on the count, the rest at close
        log.csv.write_values(_tick(k / 50))
        log.explain.write_explanation(k / 50, None)
    log.close()
    rows = (tmp_path / "log.csv").read_text().splitlines()
    assert len(rows) == 1 + runlog.MAX_PENDING + 10
    lines = (tmp_path / "explain.jsonl").read_text().splitlines()
    assert len(lines) == runlog.MAX_PENDING + 10
    assert lines[-1] == json.dumps(
        {"t": (runlog.MAX_PENDING + 9) / 50, "pitch": None, "yaw": None}, separators=(",", ":")
    )


def _soon(read, want, within=10.0):
    """``read()`` once it equals ``want`` (polled: a log writer process writes on its own time),
    or its last value after ``within`` wall seconds."""
    deadline = time.monotonic() + within
    while (got := read()) != want and time.monotonic() < deadline:
        time.sleep(0.005)
    return got


@pytest.mark.parametrize("writer", ["inline", "process"])
def test_rows_on_disk_once_the_flush_time_has_passed(tmp_path, writer):
    log = runlog.RunLog(tmp_path, flush_every=0.0, writer=writer)  # due at every write
    log.csv.write_values(_tick(0.02))
    log.explain.write_explanation(0.02, None)
    if writer == "inline":  # written by the write itself
        assert len((tmp_path / "log.csv").read_text().splitlines()) == 2  # header and the row
    else:  # handed over at once, written by the child while the client goes on
        assert log.writer is not None and log.writer.pid > 0

    def rows():
        return len((tmp_path / "log.csv").read_text().splitlines())

    def explained():
        return (tmp_path / "explain.jsonl").read_text()

    assert _soon(rows, 2) == 2
    assert _soon(explained, '{"t":0.02,"pitch":null,"yaw":null}\n') == (
        '{"t":0.02,"pitch":null,"yaw":null}\n'
    )
    log.close()


def test_unknown_columns_and_wrong_row_length_refused(tmp_path):
    log = runlog.CsvLog(tmp_path / "log.csv")
    with pytest.raises(ValueError, match="unknown columns"):
        log.write({"t": 1.0, "bogus": 2.0})
    with pytest.raises(ValueError, match="cells"):
        log.write_values([1.0, 2.0])
    log.close()


def test_swap_is_the_matrix_product_bit_for_bit():
    values = [-2.5, -0.0, 0.0, 3.0, 1e-310, -1e-310, 1e300]
    for x in values:
        for y in values:
            for z in values:
                want = (frames.P_ENU_NED @ np.array([x, y, z])).tolist()
                got = frames.swap_enu_ned(x, y, z)
                assert [math.copysign(1.0, v) for v in got] == [math.copysign(1.0, v) for v in want]
                assert list(got) == want
