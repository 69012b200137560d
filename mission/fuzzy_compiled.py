"""The Mamdani evaluator of the fuzzy controllers (§5.1), in numpy.

It reads one axis' sampled tables (:class:`tetherkite.mission.fuzzy_rules.AxisTables`: the
universes, the sampled MFs and the rules of Table 1) and evaluates them as scikit-fuzzy 0.5.0's
``ControlSystemSimulation.compute()`` does, one input pair at a time:

1. the inputs clipped to their universes (``clip_to_bounds``);
2. each input term's membership by linear interpolation of its sampled MF;
3. each rule's firing (Table 1): min of its two memberships (AND = fmin), times its weight;
4. each output term's cut: the max of its rules' firings (accumulation = fmax);
5. the aggregated output set on the output universe: max over the terms of min(MF, cut);
6. the crisp output: the centroid of that set, piecewise linear between the universe's samples
   (exact trapezoids: area and moment are fixed weights of the samples, two dot products).

Step 5 is where this differs from scikit-fuzzy, which first adds to the universe the points
where each term's MF meets its cut (``_interp_universe_fast``). Leaving them out moves the
output by well under 1 % of a universe step (0.25 % at most on the default 201-point
universes: 4e-6 rad in pitch); the tests hold the output to scikit-fuzzy within 1 % of a step,
and the rule firings and cuts, which are the same steps, within 1e-12.

:meth:`CompiledFuzzy.evaluate_full` returns every step's numbers (the explanation reads the rule
firings); :meth:`CompiledFuzzy.evaluate` only the output. The flight builds the tables with
:func:`tetherkite.mission.fuzzy_rules.axis_tables` (no scikit-fuzzy import: about 2 s per run);
given scikit-fuzzy objects they are read from them (:func:`tables_from_skfuzzy`), and
scikit-fuzzy stays the reference the tests hold this evaluator to.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tetherkite.mission.fuzzy_rules import INPUT1, INPUT2, OUTPUT, AxisTables

if TYPE_CHECKING:
    from tetherkite.mission.fuzzy import FuzzyAxis


class CompileError(ValueError):
    """The scikit-fuzzy system has a shape this evaluator does not reproduce."""


@dataclass(frozen=True)
class FuzzyResult:
    """One evaluation with everything an explanation needs."""

    inputs: tuple[float, float]  # after clipping to the universes
    mu1: np.ndarray  # memberships of input 1 in its terms, (n_terms1,)
    mu2: np.ndarray  # (n_terms2,)
    firing: np.ndarray  # (n_rules,) rule strengths
    cuts: np.ndarray  # (n_out_terms,) activation of each output term (0 for a term no rule names)
    output: float  # crisp centroid


class SampledSets:
    """Fuzzy sets sampled on one universe ``u``: ``rows[k]`` is term k's MF at the points of u."""

    def __init__(self, u: np.ndarray, rows: np.ndarray):
        self.u = u.tolist()
        self.lo, self.hi = self.u[0], self.u[-1]
        self.columns = np.ascontiguousarray(rows.T)  # columns[i]: every term's MF at u[i]

    def at(self, x: float) -> np.ndarray:
        """Every term's membership of ``x`` (inside the universe), by linear interpolation
        between the two samples around it (``skfuzzy.interp_membership``'s ``np.interp``)."""
        u = self.u
        j = min(bisect.bisect_right(u, x), len(u) - 1) - 1  # x in [u[j], u[j + 1]]
        t = (x - u[j]) / (u[j + 1] - u[j])
        left, right = self.columns[j], self.columns[j + 1]
        return left + t * (right - left)


class CompiledFuzzy:
    """One axis' Mamdani system: scikit-fuzzy's ``compute()`` but for step 5 (see above)."""

    def __init__(self, axis: AxisTables | FuzzyAxis):
        if not isinstance(axis, AxisTables):
            axis = tables_from_skfuzzy(axis)
        self.name = axis.name
        self.terms1 = list(axis.terms1)
        self.terms2 = list(axis.terms2)
        self.out_terms = list(axis.out_terms)
        self.u1 = np.asarray(axis.u1, dtype=float)
        self.u2 = np.asarray(axis.u2, dtype=float)
        self.uo = np.asarray(axis.uo, dtype=float)
        for label, u in ((INPUT1, self.u1), (INPUT2, self.u2), (OUTPUT, self.uo)):
            if u.ndim != 1 or u.size < 2 or np.any(np.diff(u) <= 0):
                raise CompileError(f"{label}: expected a strictly increasing universe")
        self.mf1 = np.asarray(axis.mf1, dtype=float)
        self.mf2 = np.asarray(axis.mf2, dtype=float)
        self.mfo = np.asarray(axis.mfo, dtype=float)
        self.rule_in1 = np.array([r[0] for r in axis.rules])
        self.rule_in2 = np.array([r[1] for r in axis.rules])
        self.rule_out = np.array([r[2] for r in axis.rules])
        self.rule_weight = np.array([float(r[3]) for r in axis.rules])
        self.rule_labels = [r[4] for r in axis.rules]
        self.sets1, self.sets2 = SampledSets(self.u1, self.mf1), SampledSets(self.u2, self.mf2)
        self.sets_out = SampledSets(self.uo, self.mfo)
        # rules_of[k, r] = 1 where rule r concludes output term k (a term no rule names: cut 0)
        self.rules_of = np.zeros((len(self.out_terms), len(axis.rules)))
        self.rules_of[self.rule_out, np.arange(len(axis.rules))] = 1.0
        # the piecewise-linear set y over uo: area = area_w @ y, moment about 0 = moment_w @ y
        # (each interval's trapezoid: dx (y0 + y1) / 2 and x0 dx (y0 + y1) / 2 + dx² (y0/6 + y1/3))
        x0, dx = self.uo[:-1], np.diff(self.uo)
        self.area_w, self.moment_w = np.zeros(self.uo.size), np.zeros(self.uo.size)
        self.area_w[:-1] += dx / 2
        self.area_w[1:] += dx / 2
        self.moment_w[:-1] += x0 * dx / 2 + dx * dx / 6
        self.moment_w[1:] += x0 * dx / 2 + dx * dx / 3

    def memberships(self, x1: float, x2: float) -> tuple[float, float, np.ndarray, np.ndarray]:
        """Steps 1-2: the clipped inputs (a, b) and each input term's membership of them."""
        s1, s2 = self.sets1, self.sets2
        a, b = min(max(float(x1), s1.lo), s1.hi), min(max(float(x2), s2.lo), s2.hi)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{self.name}: inputs must be finite, got ({x1}, {x2})")
        return a, b, s1.at(a), s2.at(b)

    def fire(self, mu1: np.ndarray, mu2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Steps 3-4: each rule's firing and each output term's cut."""
        firing = np.fmin(mu1[self.rule_in1], mu2[self.rule_in2]) * self.rule_weight
        cuts = (self.rules_of * firing).max(axis=1)  # firings are >= 0
        return firing, cuts

    def centroid(self, cuts: np.ndarray) -> float:
        """Steps 5-6: the centroid of the output terms cut at ``cuts`` and combined by max."""
        aggregated = np.fmin(self.mfo, cuts[:, None]).max(axis=0)
        area = float(self.area_w @ aggregated)
        if area <= 0.0:
            raise ValueError(f"{self.name}: every output term has zero activation")
        return float(self.moment_w @ aggregated) / area

    def output_memberships(self, y: float) -> np.ndarray:
        """Each output term's membership of a crisp output ``y``."""
        s = self.sets_out
        return s.at(min(max(float(y), s.lo), s.hi))

    def evaluate_full(self, x1: float, x2: float) -> FuzzyResult:
        """One evaluation, keeping the memberships, rule firings and cuts (the explanation's)."""
        a, b, mu1, mu2 = self.memberships(x1, x2)
        firing, cuts = self.fire(mu1, mu2)
        return FuzzyResult((a, b), mu1, mu2, firing, cuts, self.centroid(cuts))

    def evaluate(self, x1: float, x2: float) -> float:
        """The crisp output for one input pair."""
        return self.evaluate_full(x1, x2).output

    def evaluate_batch(self, x1, x2) -> np.ndarray:
        """Crisp outputs for arrays of inputs (a control surface), one :meth:`evaluate` each."""
        a = np.asarray(x1, dtype=float).ravel()
        b = np.asarray(x2, dtype=float).ravel()
        if a.shape != b.shape:
            raise ValueError(f"x1, x2: expected equal lengths, got {a.size} and {b.size}")
        return np.array([self.evaluate(p, q) for p, q in zip(a.tolist(), b.tolist(), strict=True)])


def tables_from_skfuzzy(axis: FuzzyAxis) -> AxisTables:
    """The sampled tables of a scikit-fuzzy axis (the reference path: imports scikit-fuzzy)."""
    from skfuzzy import control as ctrl

    terms1, terms2 = list(axis.input1.terms), list(axis.input2.terms)
    out_terms = list(axis.output.terms)
    rules = []
    for rule in axis.rules:
        agg = rule.antecedent
        if not isinstance(agg, ctrl.term.TermAggregate) or agg.kind != "and":
            raise CompileError(f"rule {rule.label}: expected 'input1 & input2'")
        if rule.and_func is not np.fmin:
            raise CompileError(f"rule {rule.label}: expected AND = np.fmin")
        by_var = {t.parent.label: t.label for t in (agg.term1, agg.term2)}
        if set(by_var) != {INPUT1, INPUT2} or len(rule.consequent) != 1:
            raise CompileError(f"rule {rule.label}: expected one term per input, one output")
        (wt,) = rule.consequent
        if wt.term.parent.label != OUTPUT:
            raise CompileError(f"rule {rule.label}: consequent must be {OUTPUT!r}")
        rules.append(
            (
                terms1.index(by_var[INPUT1]),
                terms2.index(by_var[INPUT2]),
                out_terms.index(wt.term.label),
                float(wt.weight),
                str(rule.label),
            )
        )
    return AxisTables(
        axis.name,
        tuple(terms1),
        tuple(terms2),
        tuple(out_terms),
        np.asarray(axis.input1.universe, dtype=float),
        np.asarray(axis.input2.universe, dtype=float),
        np.asarray(axis.output.universe, dtype=float),
        np.array([axis.input1[t].mf for t in terms1], dtype=float),
        np.array([axis.input2[t].mf for t in terms2], dtype=float),
        np.array([axis.output[t].mf for t in out_terms], dtype=float),
        tuple(rules),
    )
