"""The fuzzy force-feedback controllers of §5.1, defined once with scikit-fuzzy.

Two Mamdani systems of the same shape: pitch theta^f = func1(F_x^m - T_x^eq, dF_x^m/dt) (Eq. 13)
and yaw psi^f = func2(F_y^m, dF_y^m/dt) (Eq. 14), each with five Gaussian MFs NL NM Z PM PL on
both inputs and the output, and the 25 rules of Table 1. The paper prints Table 1 for pitch and
says the yaw controller "is similar", so both axes use it.

The sign of each input (which way is "positive") is the controllers' business
(`tetherkite.mission.controllers`); this module only holds the rule base.
This is the reference definition (tests, plots; `tetherkite.mission.fuzzy_compiled.CompiledFuzzy`
is checked against it); the flight path builds the same sampled tables without scikit-fuzzy
(`tetherkite.mission.fuzzy_rules`).
"""

from __future__ import annotations

from dataclasses import dataclass

import skfuzzy as fuzz
from skfuzzy import control as ctrl

from tetherkite.mission.control_config import TERMS, FuzzyAxisConfig, FuzzyVariableConfig
from tetherkite.mission.fuzzy_rules import (  # noqa: F401 - re-exported: the one Table 1
    INPUT1,
    INPUT2,
    OUTPUT,
    TABLE_1,
    rule_text,
)
from tetherkite.mission.fuzzy_rules import universe as _universe


@dataclass(frozen=True)
class FuzzyAxis:
    """One axis' scikit-fuzzy objects: the variables, the 25 rules and the control system."""

    name: str
    input1: ctrl.Antecedent
    input2: ctrl.Antecedent
    output: ctrl.Consequent
    rules: tuple[ctrl.Rule, ...]
    system: ctrl.ControlSystem

    def simulation(self) -> ctrl.ControlSystemSimulation:
        """A fresh simulation; no cache, so repeated inputs are really recomputed."""
        return ctrl.ControlSystemSimulation(self.system, clip_to_bounds=True, cache=False)

    def compute(self, x1: float, x2: float, sim: ctrl.ControlSystemSimulation | None = None):
        """Reference evaluation with scikit-fuzzy (slow: 10-25 ms)."""
        sim = sim or self.simulation()
        sim.input[INPUT1] = float(x1)
        sim.input[INPUT2] = float(x2)
        sim.compute()
        return float(sim.output[OUTPUT])


def _add_terms(var: ctrl.Antecedent | ctrl.Consequent, cfg: FuzzyVariableConfig) -> None:
    sigma = cfg.width()
    for term, centre in zip(TERMS, cfg.centres(), strict=True):
        var[term] = fuzz.gaussmf(var.universe, centre, sigma)


def build_axis(name: str, cfg: FuzzyAxisConfig) -> FuzzyAxis:
    """Build one axis' Mamdani system (min AND, min implication, max aggregation, centroid)."""
    in1 = ctrl.Antecedent(_universe(cfg.input1), INPUT1)
    in2 = ctrl.Antecedent(_universe(cfg.input2), INPUT2)
    out = ctrl.Consequent(_universe(cfg.output), OUTPUT, defuzzify_method="centroid")
    _add_terms(in1, cfg.input1)
    _add_terms(in2, cfg.input2)
    _add_terms(out, cfg.output)
    rules = tuple(
        ctrl.Rule(in1[t1] & in2[t2], out[TABLE_1[t2][t1]], label=f"{name}:{t2}/{t1}")
        for t2 in TERMS
        for t1 in TERMS
    )
    return FuzzyAxis(name, in1, in2, out, rules, ctrl.ControlSystem(list(rules)))
