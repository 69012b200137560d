"""The layer contracts of pyproject.toml (import-linter's `lint-imports` on the installed layout,
tools/lint_layers.py, run by .ci/run) hold, and they do catch a violation: a copy of the tree with
one forbidden import fails."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TREE = ("tetherkite", "common", "sim", "autopilot", "harness", "mission", "tools", "pyproject.toml")


def _lint(root: Path) -> subprocess.CompletedProcess:
    """tools/lint_layers.py as .ci/run runs it on the checkout at ``root``."""
    return subprocess.run(
        [sys.executable, str(root / "tools" / "lint_layers.py"), str(root)],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, COLUMNS="200"),
    )


@pytest.fixture(scope="module")
def copy_of_tree(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("tree")
    for name in TREE:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, root / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(src, root / name)
    return root


def test_the_contracts_hold():
    proc = _lint(REPO)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "6 kept, 0 broken" in proc.stdout


@pytest.mark.parametrize(
    "module, line, contract",
    [
        # the ground client reaching the simulator through another module of its own
        ("mission/path.py", "import tetherkite.sim.world", "Ground client"),
        ("mission/telemetry.py", "import pybullet", "Ground client"),
        ("sim/wind.py", "import tetherkite.autopilot.mixer", "Layers"),
        # the firmware reading the world other than through the harness
        ("autopilot/drone.py", "import tetherkite.sim.world", "Firmware"),
        ("harness/truth.py", "import tetherkite.mission.path", "Harness"),
        ("common/frames.py", "import tetherkite.app.run.command", "Layers"),
    ],
)
def test_a_forbidden_import_breaks_a_contract(copy_of_tree, module, line, contract):
    file = copy_of_tree / module
    original = file.read_text()
    file.write_text(original + f"\n{line}  # deliberate violation\n")
    try:
        proc = _lint(copy_of_tree)
    finally:
        file.write_text(original)
    assert proc.returncode != 0
    broken = [ln for ln in proc.stdout.splitlines() if ln.endswith("BROKEN")]
    assert any(ln.startswith(contract) for ln in broken), proc.stdout
