"""The rover's 3-axis load cell (the paper's experiment, §6.2): an HX711-class A/D board.

It samples at its own instants k / rate_hz (not at every physics step): the force at the
instant is interpolated linearly between the physics steps around it, then bias, Gaussian
noise and quantisation are applied, in that order. Randomness from its own seeded Generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherkite.sim.params import LoadCellParams


@dataclass(frozen=True)
class LoadCellSample:
    """One reading: sim time t [s] of the instant and force [N, world] on the rover."""

    t: float
    force: np.ndarray


class LoadCell:
    def __init__(self, params: LoadCellParams, rng: np.random.Generator):
        self.p = params
        self.rng = rng
        self._bias_f = tuple(float(b) for b in params.bias)  # per-axis floats
        self.k = 0  # index of the next sampling instant
        self._t_prev = 0.0
        self._f_prev = None  # force [N] at the last step (array or 3 floats); None: none yet

    def update(self, t: float, true_force: np.ndarray) -> LoadCellSample | None:
        """Call after each physics step with its end time and the true force; returns the
        sample whose instant fell in (t_prev, t], if any (the latest, should there be two)."""
        sample = None
        if self._f_prev is None:
            self._f_prev = true_force
        # one array per sample, none per physics step: the interpolation and bias per axis in
        # floats are numpy's element-wise operations, in the same order (the same bits)
        rate = self.p.rate_hz
        while self.k / rate <= t + 1e-12:
            ts = self.k / rate
            t_prev = self._t_prev
            span = t - t_prev
            w = 1.0 if span <= 0 else min(max((ts - t_prev) / span, 0.0), 1.0)
            sample = LoadCellSample(t=ts, force=self._measure_between(w, true_force))
            self.k += 1
        self._t_prev, self._f_prev = t, true_force
        return sample

    def _measure_between(self, w: float, true_force) -> np.ndarray:
        """``measure`` of the force interpolated at weight ``w`` from the last step's."""
        a0, a1, a2 = self._f_prev
        b0, b1, b2 = true_force
        u = 1.0 - w
        c0, c1, c2 = self._bias_f
        f0 = u * float(a0) + w * float(b0) + c0
        f1 = u * float(a1) + w * float(b1) + c1
        f2 = u * float(a2) + w * float(b2) + c2
        p = self.p
        if p.noise_std > 0:
            n0, n1, n2 = self.rng.normal(0.0, p.noise_std, 3).tolist()
            f0, f1, f2 = f0 + n0, f1 + n1, f2 + n2
        f = np.array((f0, f1, f2))
        if p.resolution > 0:
            f = np.round(f / p.resolution) * p.resolution
        return f
