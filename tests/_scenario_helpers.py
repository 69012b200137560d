"""Scenario variants for tests: a packaged scenario with some lines changed, written to a file."""

import re
from pathlib import Path

from tetherkite.app.scenario import scenario_path


def scenario_variant(
    out: Path, name: str, replace: dict[str, str], base: str = "paper-fuzzy"
) -> Path:
    """`base` with each regex (multi-line mode) replaced exactly once, saved as out/name.toml."""
    text = scenario_path(base).read_text()
    for pattern, new in replace.items():
        text, n = re.subn(pattern, new, text, flags=re.M)
        assert n == 1, pattern
    path = out / f"{name}.toml"
    path.write_text(text)
    return path
