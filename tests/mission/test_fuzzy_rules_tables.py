"""The flight's scikit-fuzzy-free tables equal the scikit-fuzzy reference bit for bit."""

import subprocess
import sys

import numpy as np
import pytest

from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.explain import explain
from tetherkite.mission.fuzzy import build_axis
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy, tables_from_skfuzzy
from tetherkite.mission.fuzzy_rules import axis_tables


@pytest.mark.parametrize("name", ["pitch", "yaw"])
def test_tables_equal_skfuzzy_bit_for_bit(name):
    cfg = getattr(ControllerConfig(), name)
    ref, fast = tables_from_skfuzzy(build_axis(name, cfg)), axis_tables(name, cfg)
    for field in ("terms1", "terms2", "out_terms", "rules"):
        assert getattr(fast, field) == getattr(ref, field), field
    for field in ("u1", "u2", "uo", "mf1", "mf2", "mfo"):
        a, b = getattr(fast, field), getattr(ref, field)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), field


def test_explanations_identical_from_both_builds():
    cfg = ControllerConfig().pitch
    ref, fast = CompiledFuzzy(build_axis("pitch", cfg)), CompiledFuzzy(axis_tables("pitch", cfg))
    rng = np.random.default_rng(3)
    for x1, x2 in rng.uniform(-3, 3, size=(200, 2)):
        assert fast.evaluate(x1, x2) == ref.evaluate(x1, x2)
        assert explain(fast, fast.evaluate_full(x1, x2)) == explain(ref, ref.evaluate_full(x1, x2))


def test_flight_path_does_not_import_scikit_fuzzy():
    code = (
        "import sys, tetherkite.mission.offboard, tetherkite.app.run.inprocess\n"
        "from tetherkite.mission.controllers import make_controller\n"
        "from tetherkite.mission.control_config import ControllerConfig\n"
        "make_controller(ControllerConfig(), 1.0)\n"
        "print(sorted(m for m in ('skfuzzy', 'scipy', 'matplotlib') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
