"""Table 1 and the sampled Mamdani systems of §5.1 in plain numpy, for the flight path.

The same two systems as `tetherkite.mission.fuzzy` (pitch theta^f = func1(F_x^m - T_x^eq,
dF_x^m/dt), Eq. 13; yaw psi^f = func2(F_y^m, dF_y^m/dt), Eq. 14; five Gaussian MFs NL NM Z PM PL
on both inputs and the output; the 25 rules of Table 1), sampled with the very expressions
scikit-fuzzy 0.5.0 uses (``np.linspace`` universes, ``skfuzzy.gaussmf``), so an
:class:`AxisTables` equals, bit for bit, what `tetherkite.mission.fuzzy_compiled` reads from the
scikit-fuzzy objects (tests/mission/test_fuzzy_rules_tables.py). Why: importing scikit-fuzzy
(scipy, matplotlib, networkx) and building its ``ControlSystem`` cost about 2 s per run while the
flight only uses the compiled evaluator; scikit-fuzzy stays the reference for tests and plots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherkite.mission.control_config import TERMS, FuzzyAxisConfig, FuzzyVariableConfig

# Table 1: TABLE_1[row = input 2 term][column = input 1 term] -> output term.
TABLE_1: dict[str, dict[str, str]] = {
    "NL": {"NL": "NM", "NM": "NM", "Z": "NM", "PM": "Z", "PL": "Z"},
    "NM": {"NL": "NL", "NM": "NM", "Z": "Z", "PM": "Z", "PL": "Z"},
    "Z": {"NL": "NM", "NM": "NM", "Z": "Z", "PM": "PM", "PL": "PM"},
    "PM": {"NL": "NM", "NM": "Z", "Z": "PM", "PM": "PM", "PL": "PM"},
    "PL": {"NL": "Z", "NM": "Z", "Z": "PM", "PM": "PL", "PL": "PL"},
}

INPUT1, INPUT2, OUTPUT = "input1", "input2", "output"


@dataclass(frozen=True)
class AxisTables:
    """One axis' sampled system: universes, MF rows (one per term) and the rules.

    ``rules`` holds (input 1 term index, input 2 term index, output term index, weight, label)
    in the order of `tetherkite.mission.fuzzy.build_axis`."""

    name: str
    terms1: tuple[str, ...]
    terms2: tuple[str, ...]
    out_terms: tuple[str, ...]
    u1: np.ndarray
    u2: np.ndarray
    uo: np.ndarray
    mf1: np.ndarray
    mf2: np.ndarray
    mfo: np.ndarray
    rules: tuple[tuple[int, int, int, float, str], ...]


def gaussmf(x: np.ndarray, mean: float, sigma: float) -> np.ndarray:
    """``skfuzzy.gaussmf`` 0.5.0, the same expression (so the same bits)."""
    return np.exp(-((x - mean) ** 2.0) / (2 * sigma**2.0))


def universe(cfg: FuzzyVariableConfig) -> np.ndarray:
    return np.linspace(-cfg.limit, cfg.limit, cfg.points)


def _rows(u: np.ndarray, cfg: FuzzyVariableConfig) -> np.ndarray:
    sigma = cfg.width()
    return np.array([gaussmf(u, centre, sigma) for centre in cfg.centres()], dtype=float)


def axis_tables(name: str, cfg: FuzzyAxisConfig) -> AxisTables:
    """The sampled system of one axis, as `tetherkite.mission.fuzzy.build_axis` defines it."""
    u1, u2, uo = universe(cfg.input1), universe(cfg.input2), universe(cfg.output)
    terms = tuple(TERMS)
    rules = tuple(
        (terms.index(t1), terms.index(t2), terms.index(TABLE_1[t2][t1]), 1.0, f"{name}:{t2}/{t1}")
        for t2 in TERMS
        for t1 in TERMS
    )
    return AxisTables(
        name,
        terms,
        terms,
        terms,
        u1,
        u2,
        uo,
        _rows(u1, cfg.input1),
        _rows(u2, cfg.input2),
        _rows(uo, cfg.output),
        rules,
    )


def rule_text(t1: str, t2: str) -> str:
    """The rule of Table 1 at column t1 (input 1) and row t2 (input 2), in words."""
    return f"IF input1 is {t1} AND input2 is {t2} THEN output is {TABLE_1[t2][t1]}"
