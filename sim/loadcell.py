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
        self.bias = np.asarray(params.bias, dtype=float)
        self.k = 0  # index of the next sampling instant
        self._t_prev = 0.0
        self._f_prev = None  # force [N] at the last step (array or 3 floats); None: none yet

    def measure(self, true_force: np.ndarray) -> np.ndarray:
        """Bias, noise and quantisation on a true force [N]."""
        f = true_force + self.bias
        if self.p.noise_std > 0:
            f = f + self.rng.normal(0.0, self.p.noise_std, 3)
        if self.p.resolution > 0:
            f = np.round(f / self.p.resolution) * self.p.resolution
        return f

    def update(self, t: float, true_force: np.ndarray) -> LoadCellSample | None:
        """Call after each physics step with its end time and the true force; returns the
        sample whose instant fell in (t_prev, t], if any (the latest, should there be two)."""
        sample = None
        if self._f_prev is None:
            self._f_prev = true_force
        # arrays only at a sampling instant: this runs every physics step
        while self.k / self.p.rate_hz <= t + 1e-12:
            ts = self.k / self.p.rate_hz
            span = t - self._t_prev
            w = 1.0 if span <= 0 else min(max((ts - self._t_prev) / span, 0.0), 1.0)
            f = (1.0 - w) * np.asarray(self._f_prev, dtype=float) + w * np.asarray(
                true_force, dtype=float
            )
            sample = LoadCellSample(t=ts, force=self.measure(f))
            self.k += 1
        self._t_prev, self._f_prev = t, true_force
        return sample
