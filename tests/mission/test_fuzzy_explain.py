"""Explanations: words, rule strengths, the 5x5 grid, the CLI, Fig. 2 and 3."""

import json

import numpy as np
import pytest

from tetherkite.mission import explain as ex
from tetherkite.mission.control_config import TERMS, ControllerConfig
from tetherkite.mission.fuzzy import build_axis
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy
from tetherkite.mission.fuzzy_plots import control_surface, plot_memberships, plot_surface


@pytest.fixture(scope="module")
def pitch():
    return CompiledFuzzy(build_axis("pitch", ControllerConfig().pitch))


def test_expl_shape_and_numbers(pitch):
    r = pitch.evaluate_full(-1.5, 0.03)
    e = ex.explain(pitch, r, (-1.5, 0.03))
    assert e["inputs"] == [-1.5, 0.03]
    assert list(e["memberships"]["input1"]) == list(TERMS)
    # Gaussian NM at -2 with the default width (neighbours cross at 0.5)
    sigma = ControllerConfig().pitch.input1.width()
    assert e["memberships"]["input1"]["NM"] == pytest.approx(
        np.exp(-0.5 * (0.5 / sigma) ** 2), abs=2e-3
    )
    grid = np.array(e["activation"])
    assert grid.shape == (5, 5)
    # cell (row input2, column input1) = min of the two memberships
    m1, m2 = e["memberships"]["input1"], e["memberships"]["input2"]
    for i, t2 in enumerate(TERMS):
        for j, t1 in enumerate(TERMS):
            assert grid[i, j] == pytest.approx(min(m1[t1], m2[t2]), abs=1e-12)
    strengths = [t["strength"] for t in e["top_rules"]]
    assert len(strengths) == 3 and strengths == sorted(strengths, reverse=True)
    assert strengths[0] == pytest.approx(grid.max())
    assert e["top_rules"][0]["rule"] == "IF input1 is NM AND input2 is Z THEN output is NM"
    assert e["output"] == pytest.approx(pitch.evaluate(-1.5, 0.03), abs=1e-12)
    assert e["output"] < 0 and e["output_term"] == "NM"
    json.dumps(e)  # serialisable for explain.jsonl


def test_words_follow_the_sign_convention(pitch):
    # input1 strongly negative: the tether pulls much harder than at equilibrium -> lean back
    e = ex.explain(pitch, pitch.evaluate_full(-4.0, 0.0))
    assert e["sentence"].startswith("the tether pulls much harder than at equilibrium (NL 1.0)")
    assert "lean back" in e["sentence"]
    # much less pull but growing fast: the rate overrules -> "but", hold pitch (Z)
    e = ex.explain(pitch, pitch.evaluate_full(4.0, -10.0))
    assert e["sentence"] == (
        "the tether pulls much less than at equilibrium (PL 1.0) but the pull is growing fast "
        "(NL 1.0): hold pitch (Z)"
    )
    yaw = CompiledFuzzy(build_axis("yaw", ControllerConfig().yaw))
    e = ex.explain(yaw, yaw.evaluate_full(2.0, 0.0))
    assert "pulls to the right" in e["sentence"] and "turn to the left" in e["sentence"]


def test_cli_text_and_json(capsys):
    assert ex.main(["--axis", "pitch", "--force", "-1.5", "--rate", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "memberships input1" in out and "activation grid" in out and "sentence:" in out
    assert out.count("\n  NL ") + out.count("\n  NM ") >= 2  # grid rows
    assert ex.main(["--axis", "yaw", "--force", "1", "--rate", "-2", "--json"]) == 0
    e = json.loads(capsys.readouterr().out)
    assert set(e) >= {"inputs", "memberships", "activation", "top_rules", "output_term", "output"}


def test_cli_reads_a_controller_table(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(
        "[controller]\n[controller.pitch.output]\nlimit = 0.3\n"
        "[controller.pitch.input1]\nlimit = 4.0\n[controller.pitch.input2]\nlimit = 10.0\n"
    )
    assert ex.main(["--force", "4", "--rate", "10", "--json", "--config", str(f)]) == 0
    assert json.loads(capsys.readouterr().out)["output"] > 0.2
    f.write_text("[controller]\nkindd = 'fuzzy'\n")
    assert ex.main(["--force", "0", "--rate", "0", "--config", str(f)]) == 2
    assert "kindd" in capsys.readouterr().err


def test_figures_2_and_3(tmp_path):
    # the run folder's pair (tetherkite.app.report.plots calls these with the controller config)
    files = [
        plot_memberships(ControllerConfig(), tmp_path / "fig12_memberships.png"),
        plot_surface(ControllerConfig(), tmp_path / "fig13_surface.png", n=11),
    ]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10_000
    g1, g2, y = control_surface("pitch", ControllerConfig().pitch, n=9)
    assert y.shape == (9, 9)
    # Table 1's corners: row PL / column PL -> PL, row NM / column NL -> NL
    assert y[-1, -1] > 0.1 and y[1, 0] < -0.05
