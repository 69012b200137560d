"""The paper's Fig. 2 (membership functions) and Fig. 3 (control surface) as PNG files, pitch
and yaw side by side (a run's ``fig12_memberships.png`` and ``fig13_surface.png``).

Drawn from the same sampled tables the controllers compile (`tetherkite.mission.fuzzy_rules`,
equal bit for bit to the scikit-fuzzy objects of `tetherkite.mission.fuzzy`, without importing
scikit-fuzzy), the surface with the compiled evaluator. Headless (matplotlib Agg).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tetherkite.mission.control_config import ControllerConfig, FuzzyAxisConfig  # noqa: E402
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy  # noqa: E402
from tetherkite.mission.fuzzy_rules import axis_tables  # noqa: E402

LABELS = {
    "pitch": (
        r"input 1: $F_x^m - T_x^{eq}$ [N]",
        r"input 2: $\dot F_x^m$ [N/s]",
        r"output: $\theta_o^f$ [rad]",
    ),
    "yaw": (
        r"input 1: $-F_y^m$ [N]",
        r"input 2: $-\dot F_y^m$ [N/s]",
        r"output: $\psi_o^f$ [rad/s or rad]",
    ),
}


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def control_surface(name: str, cfg: FuzzyAxisConfig, n: int = 41):
    """(X1, X2, Y) grids of the crisp output over both universes."""
    compiled = CompiledFuzzy(axis_tables(name, cfg))
    x1 = np.linspace(compiled.u1[0], compiled.u1[-1], n)
    x2 = np.linspace(compiled.u2[0], compiled.u2[-1], n)
    g1, g2 = np.meshgrid(x1, x2)
    y = compiled.evaluate_batch(g1.ravel(), g2.ravel()).reshape(g1.shape)
    return g1, g2, y


def _draw_mfs(axes, name: str, cfg: FuzzyAxisConfig) -> None:
    t = axis_tables(name, cfg)
    variables = ((t.u1, t.mf1, t.terms1), (t.u2, t.mf2, t.terms2), (t.uo, t.mfo, t.out_terms))
    for ax, (u, mfs, terms), label in zip(axes, variables, LABELS[name], strict=True):
        for term, mf in zip(terms, mfs, strict=True):
            ax.plot(u, mf, label=term)
        ax.set_xlabel(label, fontsize=9)
        ax.set_ylim(0.0, 1.05)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{name} controller")
    axes[0].legend(ncol=5, fontsize=7, loc="upper center")


def plot_memberships(cfg: ControllerConfig, path: Path) -> Path:
    """Fig. 2 for both axes of a run's controller in one PNG (pitch left, yaw right)."""
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), constrained_layout=True)
    for col, name in enumerate(("pitch", "yaw")):
        _draw_mfs(axes[:, col], name, getattr(cfg, name))
    axes[1, 0].set_ylabel("membership")
    fig.suptitle("Membership functions of the fuzzy force-feedback controllers (paper Fig. 2)")
    return _save(fig, path)


def plot_surface(cfg: ControllerConfig, path: Path, n: int = 41) -> Path:
    """Fig. 3 for both axes of a run's controller in one PNG (pitch left, yaw right)."""
    fig = plt.figure(figsize=(12, 5.5), constrained_layout=True)
    for k, name in enumerate(("pitch", "yaw")):
        g1, g2, y = control_surface(name, getattr(cfg, name), n)
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.plot_surface(g1, g2, y, cmap="viridis", linewidth=0, antialiased=True)
        l1, l2, lo = LABELS[name]
        ax.set_xlabel(l1, fontsize=8)
        ax.set_ylabel(l2, fontsize=8)
        ax.set_zlabel(lo, fontsize=8)
        ax.set_title(f"{name} controller")
    fig.suptitle("Control surfaces of the fuzzy force-feedback controllers (paper Fig. 3)")
    return _save(fig, path)
