"""Controller alone, no physics: Table 1's 25 rules fire as printed."""

import numpy as np
import pytest

from tetherkite.mission.control_config import TERMS, ControllerConfig, FuzzyAxisConfig
from tetherkite.mission.fuzzy import TABLE_1, build_axis
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy

# Table 1 exactly as printed in the paper: rows input 2 NL..PL, columns input 1 NL..PL
PRINTED = [
    ["NM", "NM", "NM", "Z", "Z"],
    ["NL", "NM", "Z", "Z", "Z"],
    ["NM", "NM", "Z", "PM", "PM"],
    ["NM", "Z", "PM", "PM", "PM"],
    ["Z", "Z", "PM", "PL", "PL"],
]


@pytest.fixture(scope="module", params=["pitch", "yaw"])
def axis(request):
    cfg = ControllerConfig()
    return build_axis(request.param, getattr(cfg, request.param))


def test_table_matches_the_paper():
    for i, t2 in enumerate(TERMS):
        for j, t1 in enumerate(TERMS):
            assert TABLE_1[t2][t1] == PRINTED[i][j]


def test_skfuzzy_rules_are_table_1(axis):
    assert len(axis.rules) == 25
    seen = set()
    for rule in axis.rules:
        terms = {t.parent.label: t.label for t in rule.antecedent_terms}
        (out,) = rule.consequent
        assert out.term.parent.label == "output"
        assert out.term.label == TABLE_1[terms["input2"]][terms["input1"]]
        seen.add((terms["input1"], terms["input2"]))
    assert len(seen) == 25
    for var in (axis.input1, axis.input2, axis.output):
        assert list(var.terms) == list(TERMS)


def _centre(compiled, which, term):
    u = compiled.u1 if which == 1 else compiled.u2
    return float(u[0] + (u[-1] - u[0]) * TERMS.index(term) / 4)


@pytest.mark.parametrize("t2", TERMS)
@pytest.mark.parametrize("t1", TERMS)
def test_each_cell_fires_its_rule(axis, t1, t2):
    """At the centres of (t1, t2) that rule fires at 1, every other below, and the crisp output
    belongs most to Table 1's output term."""
    c = CompiledFuzzy(axis)
    r = c.evaluate_full(_centre(c, 1, t1), _centre(c, 2, t2))
    k = next(
        i for i in range(25) if c.terms1[c.rule_in1[i]] == t1 and c.terms2[c.rule_in2[i]] == t2
    )
    assert r.firing[k] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.delete(r.firing, k) < 0.07)  # neighbours cross at 0.5 -> 0.0625 at a centre
    out_mu = [np.interp(r.output, c.uo, mf) for mf in c.mfo]
    assert c.out_terms[int(np.argmax(out_mu))] == TABLE_1[t2][t1]


def test_examples_named_in_the_issue():
    cfg = ControllerConfig()
    c = CompiledFuzzy(build_axis("pitch", cfg.pitch))
    lim_o = cfg.pitch.output.limit
    # PL force with NL rate gives Z
    assert abs(c.evaluate(cfg.pitch.input1.limit, -cfg.pitch.input2.limit)) < 0.1 * lim_o / 2
    # PM force with PL rate gives PL
    y = c.evaluate(cfg.pitch.input1.limit / 2, cfg.pitch.input2.limit)
    assert y > 0.75 * lim_o


def test_universes_and_widths_are_parameters():
    cfg = FuzzyAxisConfig.model_validate(
        {
            "input1": {"limit": 2.0, "sigma": 0.3, "points": 101},
            "input2": {"limit": 5.0},
            "output": {"limit": 0.3, "points": 301},
        }
    )
    ax = build_axis("pitch", cfg)
    assert ax.input1.universe[0] == -2.0 and ax.input1.universe.size == 101
    mf = ax.input1["PM"].mf
    x = ax.input1.universe
    assert x[np.argmax(mf)] == pytest.approx(1.0)
    assert np.interp(1.3, x, mf) == pytest.approx(np.exp(-0.5), abs=1e-3)
    assert ax.output.universe[-1] == 0.3


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="limit"):
        FuzzyAxisConfig.model_validate(
            {"input1": {"limit": -1}, "input2": {"limit": 1}, "output": {"limit": 1}}
        )
    with pytest.raises(ValueError, match="extra|widht"):
        ControllerConfig.model_validate({"pitch": {"input1": {"limit": 1, "widht": 2}}})
