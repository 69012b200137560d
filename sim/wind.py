"""Disturbances on the drone: deterministic wind profiles and Dryden turbulence (numpy only).

Each event of ``WorldParams.wind`` becomes a ``WindSource`` whose ``sample(t)`` gives its
vector at sim time t: a force [N, world] or an air velocity [m/s, world]. ``WindField`` sums
them; air velocities become force on the drone through the drag model
``F = 0.5 rho C_d A |v_rel| v_rel`` with ``v_rel = v_air - v_drone``.
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.sim.params import (
    ConstantWind,
    DrydenWind,
    OneMinusCosineWind,
    RampWind,
    StepWind,
)

FT = 0.3048  # m per foot


def profile(event, t: float) -> float:
    """The scalar shape (0..1) of a deterministic event at time t."""
    tau = t - event.t_start
    if tau < 0.0:
        return 0.0
    if isinstance(event, ConstantWind):
        return 1.0
    if isinstance(event, StepWind):
        return 1.0 if event.duration is None or tau < event.duration else 0.0
    if isinstance(event, RampWind):
        return min(tau / event.duration, 1.0)
    if isinstance(event, OneMinusCosineWind):
        # MIL-F-8785C: v = V_m / 2 (1 - cos(pi x / d_m)) for 0 <= x <= 2 d_m, with x / d_m
        # = 2 tau / duration: the peak V_m is at half the gust's duration
        if tau > event.duration:
            return 0.0
        return 0.5 * (1.0 - math.cos(2.0 * math.pi * tau / event.duration))
    raise TypeError(f"not a deterministic wind event: {type(event).__name__}")


def drag_force(rho: float, cd: float, area: float, v_rel: np.ndarray) -> np.ndarray:
    """Quadratic drag 0.5 rho C_d A |v_rel| v_rel [N] along the relative air velocity."""
    return 0.5 * rho * cd * area * float(np.linalg.norm(v_rel)) * v_rel


def dryden_low_altitude(w20: float, altitude: float) -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude intensities and scales: (sigma_u, sigma_v, sigma_w) [m/s] and
    (L_u, L_v, L_w) [m] for the wind speed at 20 ft W20 [m/s] and altitude h [m]."""
    h = altitude / FT
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    l_uv = h / (0.177 + 0.000823 * h) ** 1.2
    return (
        np.array([sigma_uv, sigma_uv, sigma_w]),
        np.array([l_uv, l_uv, h]) * FT,
    )


def _shaping_filter(kind: str, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous state space (A, B, C) of the Dryden shaping filters, unit gain, tau = L / V:
    longitudinal 1 / (1 + tau s); lateral / vertical (1 + sqrt(3) tau s) / (1 + tau s)^2."""
    if kind == "u":
        return np.array([[-1.0 / tau]]), np.array([[1.0 / tau]]), np.array([[1.0]])
    a = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
    b = np.array([[0.0], [1.0 / tau**2]])
    c = np.array([[1.0, math.sqrt(3.0) * tau]])
    return a, b, c


class DrydenFilter:
    """One axis of Dryden turbulence, discretised exactly (zero-order-hold on the state, Van
    Loan's method for the noise covariance) and scaled so that its stationary standard deviation
    is exactly sigma. Starts from a draw of the stationary distribution."""

    def __init__(self, kind: str, sigma: float, length: float, airspeed: float, dt: float, rng):
        a, b, c = _shaping_filter(kind, length / airspeed)
        n = a.shape[0]
        # Van Loan: expm([[-A, B B^T], [0, A^T]] dt) gives Ad and the discrete noise covariance
        m = np.zeros((2 * n, 2 * n))
        m[:n, :n] = -a
        m[:n, n:] = b @ b.T
        m[n:, n:] = a.T
        from scipy.linalg import expm  # only Dryden needs it; scipy costs 0.3 s to import

        e = expm(m * dt)
        self.ad = e[n:, n:].T
        qd = self.ad @ e[:n, n:]
        qd = 0.5 * (qd + qd.T)
        self.lq = np.linalg.cholesky(qd + 1e-300 * np.eye(n))
        # stationary covariance P = Ad P Ad^T + Qd, by iteration on the doubling recursion
        p, ak, qk = qd.copy(), self.ad.copy(), qd.copy()
        for _ in range(60):
            qk = qk + ak @ qk @ ak.T
            ak = ak @ ak
        p = qk
        var = float((c @ p @ c.T)[0, 0])
        self.c = c * (sigma / math.sqrt(var))
        self.rng = rng
        self.x = np.linalg.cholesky(p + 1e-300 * np.eye(n)) @ rng.standard_normal(n)

    def step(self) -> float:
        """Advance one dt; return the new output [m/s]."""
        self.x = self.ad @ self.x + self.lq @ self.rng.standard_normal(self.x.shape[0])
        return float((self.c @ self.x)[0])


class DrydenSource:
    """Dryden turbulence plus its mean wind, as an air velocity [m/s, world]; u along the mean
    wind's horizontal direction (X_W if there is none), w vertical."""

    is_force = False

    def __init__(self, event: DrydenWind, dt: float, rng: np.random.Generator):
        self.event = event
        self.mean = np.asarray(event.mean_air_velocity, dtype=float)
        w20 = event.w20_mps
        speed = float(np.linalg.norm(self.mean))
        airspeed = event.airspeed or (speed if speed > 0 else w20)
        self.sigma, self.scale = dryden_low_altitude(w20, event.altitude)
        self.airspeed = airspeed
        heading = math.atan2(self.mean[1], self.mean[0]) if np.linalg.norm(self.mean[:2]) else 0
        c, s = math.cos(heading), math.sin(heading)
        self.rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.filters = [
            DrydenFilter(k, sig, ln, airspeed, dt, rng)
            for k, sig, ln in zip("uvw", self.sigma, self.scale, strict=True)
        ]
        self.gust = np.zeros(3)

    def advance(self) -> None:
        self.gust = self.rot @ np.array([f.step() for f in self.filters])

    def sample(self, t: float) -> np.ndarray:
        if t < self.event.t_start:
            return np.zeros(3)
        return self.mean + self.gust


class ProfileSource:
    """A deterministic event: its vector times its profile (0..1)."""

    def __init__(self, event):
        self.event = event
        self.is_force = event.force is not None
        self.vec = np.asarray(event.vector, dtype=float)

    def advance(self) -> None:
        pass

    def sample(self, t: float) -> np.ndarray:
        return profile(self.event, t) * self.vec


class WindField:
    """All wind events of a world. ``advance()`` once per physics step (turbulence state),
    then ``force_and_air(t)`` gives (sum of direct forces [N], sum of air velocities [m/s])."""

    def __init__(self, events, dt: float, rng_seed: np.random.SeedSequence):
        children = rng_seed.spawn(max(len(events), 1))
        self.sources = [
            DrydenSource(e, dt, np.random.default_rng(ch))
            if isinstance(e, DrydenWind)
            else ProfileSource(e)
            for e, ch in zip(events, children, strict=False)
        ]
        self.has_air = any(not s.is_force for s in self.sources)

    def advance(self) -> None:
        for s in self.sources:
            s.advance()

    def force_and_air(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        force, air = np.zeros(3), np.zeros(3)
        for s in self.sources:
            if s.is_force:
                force += s.sample(t)
            else:
                air += s.sample(t)
        return force, air
