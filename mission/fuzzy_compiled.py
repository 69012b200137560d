"""A numpy evaluator compiled from the scikit-fuzzy objects of `tetherkite.mission.fuzzy` (issue 4,
item 4).

It reads the antecedents' universes and sampled MFs and each rule's antecedent and consequent
terms, so scikit-fuzzy stays the one definition, and repeats scikit-fuzzy 0.5.0's arithmetic:

1. inputs clipped to each antecedent's universe (``clip_to_bounds``);
2. memberships by linear interpolation on the sampled MFs (``interp_membership``);
3. rule firing = min of the two memberships (AND = fmin), times the consequent's weight;
4. each output term cut at the max of the firings of its rules (accumulation = fmax);
5. the output universe upsampled with the points where each term's MF crosses its cut
   (``_interp_universe_fast``), the clipped terms combined by max on that grid;
6. centroid of that piecewise-linear set (``skfuzzy.defuzzify.centroid``, exact trapezoids).

One ``evaluate_batch`` does all of it for many inputs at once; ``evaluate`` is the single-input
call the controllers make at each tick. The flight builds it from
:func:`tetherkite.mission.fuzzy_rules.axis_tables` (no scikit-fuzzy import: about 2 s per run);
given scikit-fuzzy objects it reads the same tables from them (:func:`tables_from_skfuzzy`).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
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
    cuts: np.ndarray  # (n_out_terms,) activation of each output term
    output: float  # crisp centroid


class CompiledFuzzy:
    """Mamdani evaluator equal to ``ControlSystemSimulation.compute()`` to round-off."""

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
        # output terms that no rule names are skipped by scikit-fuzzy (their cut is None); the
        # sorted set np.unique would give, without its first call's import of numpy.ma (~8 ms)
        self.used_out = np.array(sorted(set(self.rule_out.tolist())), dtype=self.rule_out.dtype)
        self.lo = np.array([self.u1[0], self.u2[0]])
        self.hi = np.array([self.u1[-1], self.u2[-1]])
        self._lo1, self._lo2 = float(self.u1[0]), float(self.u2[0])
        self._hi1, self._hi2 = float(self.u1[-1]), float(self.u2[-1])
        self._scalar = _ScalarPath(self)

    # --- the arithmetic -----------------------------------------------------------------

    @staticmethod
    def _interp_rows(u: np.ndarray, mf: np.ndarray, x: np.ndarray) -> np.ndarray:
        """np.interp of every MF row at points x (any shape) -> (n_rows, *x.shape)."""
        j = np.clip(np.searchsorted(u, x, side="right") - 1, 0, u.size - 2)
        t = (x - u[j]) / (u[j + 1] - u[j])
        left, right = mf[:, j], mf[:, j + 1]
        return left + t * (right - left)

    def _cuts(self, x1: np.ndarray, x2: np.ndarray):
        mu1 = self._interp_rows(self.u1, self.mf1, x1)  # (T1, N)
        mu2 = self._interp_rows(self.u2, self.mf2, x2)
        firing = np.fmin(mu1[self.rule_in1], mu2[self.rule_in2]) * self.rule_weight[:, None]
        cuts = np.zeros((len(self.out_terms), x1.size))
        for k in self.used_out:
            cuts[k] = firing[self.rule_out == k].max(axis=0)
        return mu1, mu2, firing, cuts

    def _crossings(self, cuts: np.ndarray) -> np.ndarray:
        """The universe points where each used term's MF meets its cut, padded -> (N, P)."""
        mf = self.mfo[self.used_out][:, None, :]  # (K, 1, M)
        c = cuts[self.used_out][:, :, None]  # (K, N, 1)
        # scikit-fuzzy uses '>' for a zero cut and '>=' otherwise
        above = np.where(c == 0.0, mf > c, mf >= c)
        k, n, i = np.nonzero(np.diff(above, axis=2))
        y = c[k, n, 0]
        m0 = self.mfo[self.used_out[k], i]
        m1 = self.mfo[self.used_out[k], i + 1]
        x = self.uo[i] + (y - m0) * (self.uo[i + 1] - self.uo[i]) / (m1 - m0)
        n_inputs = cuts.shape[1]
        counts = np.bincount(n, minlength=n_inputs)
        width = int(counts.max()) if counts.size else 0
        # duplicates of a universe point add zero-width intervals, which add nothing
        pad = np.full((n_inputs, width), self.uo[0])
        if x.size:
            order = np.argsort(n, kind="stable")
            n, x = n[order], x[order]
            start = np.concatenate(([0], np.cumsum(counts)[:-1]))
            pad[n, np.arange(n.size) - start[n]] = x
        return pad

    def _centroid(self, cuts: np.ndarray) -> np.ndarray:
        extra = self._crossings(cuts)
        grid = np.sort(
            np.concatenate([np.broadcast_to(self.uo, (cuts.shape[1], self.uo.size)), extra], 1),
            axis=1,
        )  # (N, M + P)
        mf = self._interp_rows(self.uo, self.mfo[self.used_out], grid)  # (K, N, G)
        agg = np.fmin(mf, cuts[self.used_out][:, :, None]).max(axis=0)  # (N, G)
        x1, x2 = grid[:, :-1], grid[:, 1:]
        y1, y2 = agg[:, :-1], agg[:, 1:]
        dx = x2 - x1
        area = 0.5 * dx * (y1 + y2)
        # trapezoid centroid moment, the closed form of scikit-fuzzy's per-interval cases
        moment = dx * dx * (y2 + 0.5 * y1) / 3.0 + x1 * area
        total = area.sum(axis=1)
        if np.any(total <= 0.0):
            raise ValueError(f"{self.name}: every output term has zero activation")
        return moment.sum(axis=1) / total

    def evaluate_batch(self, x1, x2) -> np.ndarray:
        """Crisp outputs for arrays of inputs (clipped to the universes)."""
        a = np.clip(np.asarray(x1, dtype=float).ravel(), self.lo[0], self.hi[0])
        b = np.clip(np.asarray(x2, dtype=float).ravel(), self.lo[1], self.hi[1])
        if a.shape != b.shape:
            raise ValueError(f"x1, x2: expected equal lengths, got {a.size} and {b.size}")
        _, _, _, cuts = self._cuts(a, b)
        return self._centroid(cuts)

    def _memberships(self, x1: float, x2: float) -> tuple[float, float, np.ndarray, np.ndarray]:
        a = min(max(float(x1), self._lo1), self._hi1)
        b = min(max(float(x2), self._lo2), self._hi2)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{self.name}: inputs must be finite, got ({x1}, {x2})")
        mu1, mu2 = self._scalar.memberships(a, b)
        return a, b, mu1, mu2

    def evaluate(self, x1: float, x2: float) -> float:
        """Crisp output for one input pair."""
        if not self._scalar.unimodal:
            return float(self.evaluate_batch([x1], [x2])[0])
        a = min(max(float(x1), self._lo1), self._hi1)
        b = min(max(float(x2), self._lo2), self._hi2)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{self.name}: inputs must be finite, got ({x1}, {x2})")
        sp = self._scalar
        return sp.centroid_list(sp.fast_cut_list(a, b))

    def evaluate_parts(self, x1: float, x2: float) -> tuple[float, tuple]:
        """(:meth:`evaluate`'s output, :meth:`parts`) from one pass: the explanation's
        memberships, firings and cuts are those the output is computed from."""
        p = self.parts(x1, x2)
        sp = self._scalar
        if not (sp.unimodal and sp.plain_parts):
            return self.evaluate(x1, x2), p
        # parts' cuts (max of each term's firings, all >= 0: no NaN, no -0.0) are fast_cut_list's
        # (centroid_list only reads them: every term used, the list itself)
        cuts = p[5] if sp.all_used else list(map(p[5].__getitem__, sp.used_list))
        return sp.centroid_list(cuts), p

    def evaluate_full(self, x1: float, x2: float) -> FuzzyResult:
        """One evaluation keeping memberships, rule firings and cuts for explanations."""
        a, b, mu1, mu2 = self._memberships(x1, x2)
        firing, used_cuts = self._scalar.cuts(mu1, mu2)
        cuts = np.zeros(len(self.out_terms))
        cuts[self.used_out] = used_cuts
        if self._scalar.unimodal:
            out = self._scalar.centroid(used_cuts)
        else:
            out = float(self.evaluate_batch([a], [b])[0])
        return FuzzyResult((a, b), mu1, mu2, firing, cuts, out)

    def parts(self, x1: float, x2: float) -> tuple[float, float, list, list, list, list]:
        """(a, b, mu1, mu2, firing, cuts) of :meth:`evaluate_full` as plain-float lists, the same
        numbers (``.tolist()`` of its arrays): what an explanation reads, without the output.

        In plain floats when min and max cannot tell a signed zero from the other (no -0.0 in the
        input MFs, positive rule weights); otherwise from :meth:`evaluate_full`'s arrays."""
        sp = self._scalar
        if not sp.plain_parts:
            r = self.evaluate_full(x1, x2)
            return (*r.inputs, r.mu1.tolist(), r.mu2.tolist(), r.firing.tolist(), r.cuts.tolist())
        a = min(max(float(x1), self._lo1), self._hi1)
        b = min(max(float(x2), self._lo2), self._hi2)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{self.name}: inputs must be finite, got ({x1}, {x2})")
        mu1, mu2 = sp.membership_lists(a, b)
        # np.fmin(mu2, mu1) * weight per rule (x * 1.0 is x); each output term's cut is the max
        # of its rules' firings (reduceat): with no NaN nor -0.0 the same value in any order
        if sp.grid_rules:
            firing = [m1 if m1 < m2 else m2 for m2 in mu2 for m1 in mu1]
        else:
            pairs = zip(
                map(mu1.__getitem__, sp.rule_in1), map(mu2.__getitem__, sp.rule_in2), strict=True
            )
            firing = [m1 if m1 < m2 else m2 for m1, m2 in pairs]
        if not sp.unit_weights:
            firing = [f * w for f, w in zip(firing, sp.rule_weights, strict=True)]
        cuts = [0.0] * len(self.out_terms)
        for k, group in sp.groups:
            cuts[k] = max(map(firing.__getitem__, group))
        return a, b, mu1, mu2, firing, cuts


class _ScalarPath:
    """The same arithmetic for one input pair, arranged for few numpy calls (the 50 Hz path).

    The clipped output set is summed once on the sampled universe; the intervals that hold
    crossing points are then re-summed with those points in, which is what scikit-fuzzy's
    upsampled grid amounts to. Crossings are found by bisection on each MF's rising and falling
    flank, which equals scikit-fuzzy's ``np.diff(mf >= cut)`` search for unimodal sampled MFs
    (checked at compile time; other shapes use the batch path).
    """

    def __init__(self, c: CompiledFuzzy):
        self.c = c
        order = np.argsort(c.rule_out, kind="stable")
        self.rule_order = order
        self.starts = np.searchsorted(c.rule_out[order], c.used_out)
        self.mfo = c.mfo[c.used_out]  # (K, M)
        slot = {int(k): n for n, k in enumerate(c.used_out)}
        self.rule_list = [
            (int(r1), int(r2), slot[int(k)], float(w))
            for r1, r2, k, w in zip(c.rule_in1, c.rule_in2, c.rule_out, c.rule_weight, strict=True)
        ]
        # (sampled MF, slope per interval) per input term, as lists for the per-tick path
        slope1 = (np.diff(c.mf1, axis=1) / np.diff(c.u1)).tolist()
        slope2 = (np.diff(c.mf2, axis=1) / np.diff(c.u2)).tolist()
        self.rows1 = list(zip(c.mf1.tolist(), slope1, strict=True))
        self.rows2 = list(zip(c.mf2.tolist(), slope2, strict=True))
        self.dmfo = np.diff(self.mfo, axis=1)
        self.du = np.diff(c.uo)
        # per-sample weights of the interval sums: area_i = du_i (y_i + y_i+1),
        # moment_i = du_i^2 (y_i+1 + y_i / 2) / 1.5 + u_i area_i (both doubled)
        dx, x0 = self.du, c.uo[:-1]
        self.w_area = np.zeros(c.uo.size)
        self.w_area[:-1] += dx
        self.w_area[1:] += dx
        self.w_moment = np.zeros(c.uo.size)
        self.w_moment[:-1] += dx * dx * 0.5 / 1.5 + x0 * dx
        self.w_moment[1:] += dx * dx / 1.5 + x0 * dx
        self.uo_list = c.uo.tolist()
        self.rows = self.mfo.tolist()
        self.drows = self.dmfo.tolist()
        self.du_list = self.du.tolist()
        self.u1_list, self.u2_list = c.u1.tolist(), c.u2.tolist()
        self.slope1 = np.diff(c.mf1, axis=1) / np.diff(c.u1)
        self.slope2 = np.diff(c.mf2, axis=1) / np.diff(c.u2)
        # per rule its input terms and weight; per used output term its rules
        self.rule_in1 = c.rule_in1.tolist()
        self.rule_in2 = c.rule_in2.tolist()
        self.rule_weights = c.rule_weight.tolist()
        self.unit_weights = all(w == 1.0 for w in self.rule_weights)
        # Table 1's layout (axis_tables): one rule per (term1, term2), input 2's term the outer
        # loop, so rule n reads mu1[n % T1] and mu2[n // T1] (the firings without index lists)
        n1, n2 = len(c.terms1), len(c.terms2)
        self.grid_rules = self.rule_in1 == list(range(n1)) * n2 and self.rule_in2 == [
            j for j in range(n2) for _ in range(n1)
        ]
        self.groups = [
            (int(k), [n for n, r in enumerate(c.rule_out.tolist()) if r == k])
            for k in c.used_out.tolist()
        ]
        mfs = np.concatenate([c.mf1.ravel(), c.mf2.ravel()])
        self.plain_parts = bool(
            np.all(c.rule_weight > 0.0) and not np.any((mfs == 0.0) & np.signbit(mfs))
        )
        # per used output term: rising flank, falling flank reversed (both non-decreasing lists
        # for bisect), peak index, samples, differences (np.diff: row[i+1] - row[i])
        self.flanks = []
        self.unimodal = True
        for row, drow in zip(self.mfo, self.drows, strict=True):
            p = int(np.argmax(row))
            rising, falling = row[: p + 1], row[p:]
            if np.any(np.diff(rising) < 0) or np.any(np.diff(falling) > 0):
                self.unimodal = False
            self.flanks.append((rising.tolist(), falling[::-1].tolist(), p, row.tolist(), drow))
        self.used_list = c.used_out.tolist()
        self.by_bound = self._terms_by_bound()
        self.all_used = self.used_list == list(range(len(c.out_terms)))
        # the clipped terms and their max, written in place at each tick
        self._buf = np.empty_like(self.mfo)
        self._agg = np.empty(self.mfo.shape[1])
        self._col = np.empty((self.mfo.shape[0], 1))

    def _terms_by_bound(self) -> list[list[tuple[float, int, list, list]]]:
        """Per output-universe interval, each used term's (upper bound of its interpolated MF
        there, slot, samples, differences), largest bound first.

        ``rr[i] + t * dr[i]`` with t in [0, 1] up to the rounding of the crossing point (a
        relative error of a few ulps of the universe's magnitude over the interval's width)
        stays below max(rr[i], rr[i + 1]) plus a slack far larger than that rounding."""
        uo, du = self.uo_list, self.du_list
        out = []
        for i in range(len(du)):
            scale = 1.0 + (abs(uo[i]) + abs(uo[i + 1])) / du[i]
            terms = []
            for k, (rr, dr) in enumerate(zip(self.rows, self.drows, strict=True)):
                mag = abs(rr[i]) + abs(rr[i + 1]) + abs(dr[i])
                bound = max(rr[i], rr[i + 1]) + mag * scale * 1e-9 + 1e-300
                if not math.isfinite(bound):
                    bound = math.inf  # no bound (and no NaN to unsort the list): always read
                terms.append((bound, k, rr, dr))
            terms.sort(key=lambda e: e[0], reverse=True)
            out.append(terms)
        return out

    def memberships(self, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        c = self.c
        i = min(max(bisect_right(self.u1_list, a) - 1, 0), c.u1.size - 2)
        j = min(max(bisect_right(self.u2_list, b) - 1, 0), c.u2.size - 2)
        mu1 = c.mf1[:, i] + self.slope1[:, i] * (a - self.u1_list[i])
        mu2 = c.mf2[:, j] + self.slope2[:, j] * (b - self.u2_list[j])
        return mu1, mu2

    def cuts(self, mu1: np.ndarray, mu2: np.ndarray):
        c = self.c
        firing = np.fmin(mu2[c.rule_in2], mu1[c.rule_in1]) * c.rule_weight
        return firing, np.maximum.reduceat(firing[self.rule_order], self.starts)

    def membership_lists(self, a: float, b: float) -> tuple[list[float], list[float]]:
        """Every input term's membership of clipped inputs ``a``, ``b``: np.interp's linear
        interpolation between the two samples around each (the same operations, in floats)."""
        u1, u2 = self.u1_list, self.u2_list
        i = min(max(bisect_right(u1, a) - 1, 0), len(u1) - 2)
        j = min(max(bisect_right(u2, b) - 1, 0), len(u2) - 2)
        d1, d2 = a - u1[i], b - u2[j]
        return [m[i] + s[i] * d1 for m, s in self.rows1], [m[j] + s[j] * d2 for m, s in self.rows2]

    def fast_cut_list(self, a: float, b: float) -> list[float]:
        """The used output terms' cuts for clipped inputs, in plain floats (no firing kept)."""
        mu1, mu2 = self.membership_lists(a, b)
        cuts = [0.0] * len(self.mfo)
        for r1, r2, k, w in self.rule_list:
            f = mu1[r1] if mu1[r1] < mu2[r2] else mu2[r2]
            f *= w
            if f > cuts[k]:
                cuts[k] = f
        return cuts

    def centroid(self, cut: np.ndarray) -> float:
        return self.centroid_list(cut.tolist())

    def centroid_list(self, cuts: list[float]) -> float:
        """The centroid for the used terms' cuts (plain floats): the crossing search of
        :meth:`CompiledFuzzy._crossings` by bisection on the flanks, the intervals holding
        crossings re-summed, the clipped set in preallocated arrays."""
        mfo, buf, agg, col = self.mfo, self._buf, self._agg, self._col
        col[:, 0] = cuts  # the same float64 values as np.array(cuts), into a kept column
        np.fmin(mfo, col, out=buf)
        buf.max(axis=0, out=agg)
        # twice the area and twice the moment of the trapezoids are linear in agg
        total, moment = float(agg @ self.w_area), float(agg @ self.w_moment)
        uo, du, m1 = self.uo_list, self.du_list, len(self.uo_list) - 1
        by_bound = self.by_bound
        by_interval: dict[int, list[tuple[float, float]]] | None = None
        for y, (rising, rev_falling, p, row, drow) in zip(cuts, self.flanks, strict=True):
            # first index with mf >= y (mf > 0 for a zero cut) on the rising flank
            r = bisect_right(rising, y) if y == 0.0 else bisect_left(rising, y)
            if r > p:
                continue  # the cut lies above the sampled peak: no crossing
            # last index with mf >= y on the falling flank = count of such points - 1
            q = bisect_right(rev_falling, y) if y == 0.0 else bisect_left(rev_falling, y)
            f = p + (len(rev_falling) - q) - 1
            for i in ((r - 1,) if r > 0 else ()) + ((f,) if f < m1 else ()):
                x = uo[i] + (y - row[i]) * du[i] / drow[i]
                # the aggregated set at x, each term's MF interpolated on its samples
                t = (x - uo[i]) / du[i]
                v = 0.0
                # the terms by their bound on the interval, largest first: past the first bound
                # <= v no term can raise the max (exact), so the rest are not interpolated
                for bound, k, rr, dr in by_bound[i]:
                    if bound <= v:
                        break
                    ck = cuts[k]
                    if ck <= v:
                        continue
                    mm = rr[i] + t * dr[i]
                    if mm > ck:
                        mm = ck
                    if mm > v:
                        v = mm
                if by_interval is None:
                    by_interval = {i: [(x, v)]}
                elif i in by_interval:
                    by_interval[i].append((x, v))
                else:
                    by_interval[i] = [(x, v)]
        if by_interval is not None:
            item = agg.item  # two samples an interval, not 200 floats of .tolist()
            for i, pts in by_interval.items():
                xa, ya, yb = uo[i], item(i), item(i + 1)
                d = du[i]
                total -= d * (ya + yb)
                moment -= d * d * (yb + 0.5 * ya) / 1.5 + xa * d * (ya + yb)
                if len(pts) > 1:
                    pts.sort()
                pts.append((uo[i + 1], yb))
                for xb, yb in pts:
                    d = xb - xa
                    ar = d * (ya + yb)
                    total += ar
                    moment += d * d * (yb + 0.5 * ya) / 1.5 + xa * ar
                    xa, ya = xb, yb
        if total <= 0.0:
            raise ValueError(f"{self.c.name}: every output term has zero activation")
        return moment / total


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
