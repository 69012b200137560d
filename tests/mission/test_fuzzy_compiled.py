"""The compiled evaluator against scikit-fuzzy's ControlSystemSimulation.compute(): rule firings
and output-term cuts within 1e-12, the crisp output within 1 % of the output universe's step (the
centroid over the universe's samples, without the cut crossings scikit-fuzzy adds to it), on the
defaults and an odd configuration, inside the universes, at their edges and far outside
(clipped)."""

import numpy as np
import pytest
from skfuzzy import control as ctrl

from tests.helpers.fuzzy_configs import CONFIGS
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.fuzzy import build_axis
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy

# scikit-fuzzy 0.5.0 itself calls np.maximum with three positional arguments
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _inputs(c: CompiledFuzzy, n: int, seed: int):
    rng = np.random.default_rng(seed)
    x1 = rng.uniform(-1.6, 1.6, n) * c.u1[-1]
    x2 = rng.uniform(-1.6, 1.6, n) * c.u2[-1]
    # the universes' edges, the centres and far outside
    edges1 = np.array([c.u1[0], c.u1[-1], 0.0, 10 * c.u1[-1], -10 * c.u1[-1], c.u1[-1] / 2])
    edges2 = np.array([c.u2[-1], c.u2[0], 0.0, -10 * c.u2[-1], 10 * c.u2[-1], c.u2[0] / 2])
    return np.concatenate([x1, edges1]), np.concatenate([x2, edges2])


@pytest.mark.parametrize("key", list(CONFIGS))
@pytest.mark.slow
def test_equals_skfuzzy(key):
    name, cfg = CONFIGS[key]
    axis = build_axis(name, cfg)
    c = CompiledFuzzy(axis)
    x1, x2 = _inputs(c, 120, seed=7)
    sim = axis.simulation()
    ref = np.array([axis.compute(a, b, sim) for a, b in zip(x1, x2, strict=True)])
    got = np.array([c.evaluate(a, b) for a, b in zip(x1, x2, strict=True)])
    step = c.uo[1] - c.uo[0]
    assert np.max(np.abs(got - ref)) <= 0.01 * step
    assert np.max(np.abs(c.evaluate_batch(x1, x2) - ref)) <= 0.01 * step


def test_rule_strengths_equal_skfuzzy_aggregate_firing():
    axis = build_axis("pitch", ControllerConfig().pitch)
    c = CompiledFuzzy(axis)
    for a, b in [(-1.5, 0.3), (3.9, -8.0), (7.0, 12.0)]:
        # a caching simulation keeps its per-rule state after compute() (cache=False clears it)
        sim = ctrl.ControlSystemSimulation(axis.system, clip_to_bounds=True)
        sim.input["input1"] = a
        sim.input["input2"] = b
        sim.compute()
        expect = np.array([float(r.aggregate_firing[sim]) for r in axis.rules])
        got = c.evaluate_full(a, b).firing
        assert np.max(np.abs(got - expect)) <= 1e-12


@pytest.mark.parametrize("key", list(CONFIGS))
def test_output_term_cuts_equal_skfuzzy(key):
    name, cfg = CONFIGS[key]
    axis = build_axis(name, cfg)
    c = CompiledFuzzy(axis)
    x1, x2 = _inputs(c, 20, seed=5)
    for a, b in zip(x1, x2, strict=True):
        # a caching simulation keeps the terms' cuts after compute() (cache=False clears them)
        sim = ctrl.ControlSystemSimulation(axis.system, clip_to_bounds=True)
        axis.compute(a, b, sim)
        expect = [float(axis.output[t].membership_value[sim]) for t in c.out_terms]
        r = c.evaluate_full(a, b)
        assert np.max(np.abs(r.cuts - expect)) <= 1e-12, (a, b)
        assert r.inputs == (
            min(max(a, c.u1[0]), c.u1[-1]),
            min(max(b, c.u2[0]), c.u2[-1]),
        )


def test_non_finite_input_is_an_error():
    c = CompiledFuzzy(build_axis("pitch", ControllerConfig().pitch))
    with pytest.raises(ValueError, match="finite"):
        c.evaluate(float("nan"), 0.0)
