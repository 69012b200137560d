"""Check the layer contracts of pyproject.toml with import-linter, on the installed layout.

The checkout keeps ``sim/``, ``autopilot/``, ``harness/``, ``mission/`` and ``common/`` as
top-level folders that install as ``tetherkite.sim`` etc. (``[tool.setuptools.package-dir]``).
import-linter reads a package from one folder, so this lays the packages out as they install
(a copy in a temporary folder, by the same mapping) and runs ``lint-imports`` there.

    python tools/lint_layers.py [CHECKOUT]

Exit code and output are lint-imports's.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path


def installed_layout(checkout: Path, dest: Path) -> None:
    """Copy every package of ``checkout`` to where it installs, under ``dest``."""
    cfg = tomllib.loads((checkout / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = cfg["package-dir"]
    for name, src in mapping.items():
        target = dest.joinpath(*name.split("."))
        shutil.copytree(
            checkout / src,
            target,
            dirs_exist_ok=True,
            ignore=shutil.ignore_patterns("__pycache__"),
        )


def main(argv: list[str]) -> int:
    checkout = Path(argv[0] if argv else Path(__file__).resolve().parents[1]).resolve()
    with tempfile.TemporaryDirectory(prefix="tetherkite-layers-") as tmp:
        installed_layout(checkout, Path(tmp))
        proc = subprocess.run(
            ["lint-imports", "--no-cache", str(checkout / "pyproject.toml")],
            cwd=tmp,
            env=dict(os.environ, PYTHONPATH=tmp),
        )
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
