"""``CompiledFuzzy.evaluate_parts`` (the controller's one pass for output and explanation) gives
bit for bit what ``evaluate`` and ``parts`` give separately (issue 12)."""

import math

import numpy as np
import pytest

from tests.helpers.fuzzy_configs import CONFIGS
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.controllers import ControlInputs, FuzzyController
from tetherkite.mission.explain import TickExplanation
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy
from tetherkite.mission.fuzzy_rules import axis_tables


def _inputs(c: CompiledFuzzy, n: int, seed: int) -> list[tuple[float, float]]:
    rng = np.random.default_rng(seed)
    h1, h2 = float(c.u1[-1]), float(c.u2[-1])
    x1, x2 = (rng.normal(0, 0.4, n) * h1).tolist(), (rng.normal(0, 0.4, n) * h2).tolist()
    pts = list(zip(x1, x2, strict=True))
    pts += [(0.0, 0.0), (-0.0, -0.0), (h1, -h2), (-h1, h2), (10 * h1, 10 * h2), (h1 / 2, 1e-300)]
    k = min(c.u1.size // 7, c.u2.size // 5)  # on the samples
    return pts + list(zip(c.u1.tolist()[::7][:k], c.u2.tolist()[::5][:k], strict=True))


@pytest.mark.parametrize("key", list(CONFIGS))
def test_evaluate_parts_is_evaluate_and_parts(key):
    name, cfg = CONFIGS[key]
    c = CompiledFuzzy(axis_tables(name, cfg))
    for a, b in _inputs(c, 400, seed=3):
        out, parts = c.evaluate_parts(a, b)
        # repr: the same bits, signed zeros included
        assert repr(out) == repr(c.evaluate(a, b)), (a, b)
        assert repr(parts) == repr(c.parts(a, b)), (a, b)
        assert repr(out) == repr(c.evaluate_full(a, b).output), (a, b)


@pytest.mark.parametrize("key", list(CONFIGS))
def test_scalar_centroid_equals_batch_path(key):
    name, cfg = CONFIGS[key]
    c = CompiledFuzzy(axis_tables(name, cfg))
    pts = _inputs(c, 200, seed=5)
    batch = c.evaluate_batch([p[0] for p in pts], [p[1] for p in pts])
    scalar = np.array([c.evaluate_parts(a, b)[0] for a, b in pts])
    assert np.max(np.abs(scalar - batch)) <= 1e-12


def test_evaluate_parts_rejects_nan_and_clips_infinities_as_evaluate():
    c = CompiledFuzzy(axis_tables("pitch", ControllerConfig().pitch))
    for bad in ((math.nan, 0.0), (0.0, math.nan)):
        with pytest.raises(ValueError, match="finite"):
            c.evaluate_parts(*bad)
    out, parts = c.evaluate_parts(0.0, math.inf)  # clipped to the universe first, as evaluate
    assert repr((out, parts)) == repr((c.evaluate(0.0, math.inf), c.parts(0.0, math.inf)))
    assert parts[1] == c.u2[-1]


def _inputs_at(fx: float, fy: float, dfx: float, dfy: float) -> ControlInputs:
    z = np.zeros(3)
    return ControlInputs(
        t=1.0,
        force=np.array([fx, fy, -1.0]),
        force_rate=np.array([dfx, dfy, 0.0]),
        drone_pos=np.array([5.0, 0.0, 3.0]),
        drone_vel=z,
        drone_yaw=0.3,
        rover_pos=z,
        rover_vel=z,
        rover_ref_vel=z,
        rover_ref_acc=z,
    )


def test_controller_explanation_is_the_one_recomputed_from_its_inputs():
    ctl = FuzzyController(ControllerConfig(), drone_mass=1.5)
    rng = np.random.default_rng(11)
    for fx, fy, dfx, dfy in rng.normal(0.0, 2.0, (50, 4)).tolist():
        cmd = ctl.step(_inputs_at(fx, fy, dfx, dfy), 0.02)
        expl = cmd.explanation
        again = TickExplanation(
            {
                "pitch": (ctl.pitch_fz, (cmd.in1_pitch, cmd.in2_pitch), cmd.theta_f),
                "yaw": (ctl.yaw_fz, (cmd.in1_yaw, cmd.in2_yaw), cmd.psi_f),
            }
        )
        for axis in ("pitch", "yaw"):
            assert expl.json_text(axis) == again.json_text(axis)
            assert expl[axis] == again[axis]
        assert repr(cmd.theta_f) == repr(ctl.pitch_fz.evaluate(cmd.in1_pitch, cmd.in2_pitch))
        assert repr(cmd.psi_f) == repr(ctl.yaw_fz.evaluate(cmd.in1_yaw, cmd.in2_yaw))


def _unpruned(c: CompiledFuzzy) -> CompiledFuzzy:
    """The same system with every term's bound infinite: each crossing reads every term."""
    u = CompiledFuzzy(axis_tables(c.name, CONFIGS_BY_NAME[c.name]))
    u._scalar.by_bound = [
        [(math.inf, k, rr, dr) for _, k, rr, dr in sorted(terms, key=lambda e: e[1])]
        for terms in u._scalar.by_bound
    ]
    return u


CONFIGS_BY_NAME = {"pitch": ControllerConfig().pitch, "yaw": ControllerConfig().yaw}


@pytest.mark.parametrize("name", ["pitch", "yaw"])
def test_centroid_skipping_bounded_terms_is_bit_identical(name):
    """centroid_list skips the terms whose bound on an interval cannot raise the aggregated set
    at a crossing; the centroid is the one that reads every term, to the bit."""
    c = CompiledFuzzy(axis_tables(name, CONFIGS_BY_NAME[name]))
    full = _unpruned(c)
    rng = np.random.default_rng(11)
    k = len(c._scalar.rows)
    cuts = rng.uniform(0.0, 1.0, (3000, k))
    # cuts of very different sizes (tails of a Gaussian), equal cuts, zeros and ones
    cuts[::3] **= 8
    cuts[1::7] = 0.5
    cuts[2::11, 0] = 0.0
    cuts[3::13, -1] = 1.0
    skipped = 0
    for row in cuts.tolist():
        if max(row) <= 0.0:
            continue
        assert repr(c._scalar.centroid_list(row)) == repr(full._scalar.centroid_list(row)), row
    for terms in c._scalar.by_bound:
        bounds = [b for b, *_ in terms]
        assert bounds == sorted(bounds, reverse=True)
        skipped += bounds[-1] < bounds[0]
    assert skipped > 0  # the bounds do order the terms (the test above compares something)
    for a, b in _inputs(c, 300, seed=7):
        assert repr(c.evaluate_parts(a, b)) == repr(full.evaluate_parts(a, b)), (a, b)
