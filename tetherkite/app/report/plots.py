"""The run's figures, in the layout of the paper's (Figs. 5, 6, 7, 9, 12, 13), as PNGs.

- ``fig5_tension_angle.png``: tension T and tether angle alpha against time with T^d, alpha^d.
- ``fig6_controller.png``: controller inputs and outputs, pitch (top row) and yaw (bottom row):
  input 1 (F_x^m - T_x^eq / F_y^m), input 2 (their rates), output theta_f / psi_f.
- ``fig7_positions_attitudes.png``: rover position (left), drone position (middle), desired and
  actual roll, pitch, yaw (right).
- ``fig9_wind_estimate.png``: the adaptive estimate F_w_hat against the true wind force (only
  when the controller has an estimator).
- ``fig12_memberships.png`` / ``fig13_surface.png``: drawn by ``tetherkite.mission.fuzzy_plots``
  when the controller is fuzzy.

Truth (``truth.npz``) is drawn as "actual", the mission's log (``log.csv``) as what the
controller saw and commanded.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: never open a window, never need a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tetherkite.app.run import criteria  # noqa: E402
from tetherkite.app.scenario import Scenario  # noqa: E402
from tetherkite.common import frames  # noqa: E402

DPI = 110
ACTUAL = dict(color="tab:blue", lw=1.4)
DESIRED = dict(color="tab:red", lw=1.2, ls="--")
ESTIMATE = dict(color="tab:green", lw=1.0, alpha=0.8)


def _col(log: dict[str, np.ndarray] | None, name: str) -> np.ndarray | None:
    if not log or name not in log or not np.isfinite(log[name]).any():
        return None
    return log[name]


def _finish(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def fig5_tension_angle(scenario: Scenario, truth, log, path: Path) -> Path:
    """Fig. 5: alpha and T against time, with the desired alpha^d = alpha_eq and T^d = T_eq."""
    ctrl = scenario.mission.controller
    t = truth["t"]
    fig, (ax_a, ax_t) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ax_a.plot(t, np.degrees(criteria.tether_angle(truth)), label="actual", **ACTUAL)
    if (a := _col(log, "tether_angle")) is not None:
        ax_a.plot(log["t"], np.degrees(a), label="estimated (mission)", **ESTIMATE)
    ax_a.axhline(math.degrees(ctrl.alpha_eq), label=r"desired $\alpha^d$", **DESIRED)
    ax_a.set_ylabel(r"tether angle $\alpha$ [deg]")
    ax_t.plot(t, criteria.tension(truth), label="actual", **ACTUAL)
    if (tt := _col(log, "tension")) is not None:
        ax_t.plot(log["t"], tt, label="estimated (mission)", **ESTIMATE)
    ax_t.axhline(ctrl.T_eq, label=r"desired $T^d$", **DESIRED)
    ax_t.set_ylabel("tension T [N]")
    ax_t.set_xlabel("time [s]")
    _bands(ax_a, ax_t, scenario)
    for ax in (ax_a, ax_t):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"{scenario.name}: tether angle and tension (cf. paper Fig. 5)")
    return _finish(fig, path)


def _bands(ax_a, ax_t, scenario: Scenario) -> None:
    e = scenario.expect
    if e.tether_angle_band_deg:
        ax_a.axhspan(*e.tether_angle_band_deg, color="tab:red", alpha=0.08, label="pass band")
    if e.tension_band:
        ax_t.axhspan(*e.tension_band, color="tab:red", alpha=0.08, label="pass band")


def fig6_controller(scenario: Scenario, truth, log, path: Path) -> Path:
    """Fig. 6: controller inputs and outputs, pitch (top) and yaw (bottom)."""
    rows = [
        ("in1_pitch", r"input 1: $F_x^m - T_x^{eq}$ [N]"),
        ("in2_pitch", r"input 2: $\dot F_x^m$ [N/s]"),
        ("theta_f", r"output $\theta_o^f$ [deg]"),
        ("in1_yaw", r"input 3: $F_y^m$ [N]"),
        ("in2_yaw", r"input 4: $\dot F_y^m$ [N/s]"),
        ("psi_f", r"output $\psi_o^f$ [deg]"),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(12, 5.5), sharex=True)
    for ax, (name, label) in zip(axes.flat, rows, strict=True):
        y = _col(log, name)
        if name == "psi_f" and y is None and (yr := _col(log, "yaw_rate_d")) is not None:
            name, y, label = "yaw_rate_d", yr, r"output $\dot\psi^d$ [deg/s]"
        if y is None:
            ax.text(
                0.5, 0.5, f"{name}: not logged", ha="center", va="center", transform=ax.transAxes
            )
        else:
            scale = 180 / math.pi if name in ("theta_f", "psi_f", "yaw_rate_d") else 1.0
            ax.plot(log["t"], y * scale, **ACTUAL)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{scenario.name}: controller inputs and outputs (cf. paper Fig. 6)")
    return _finish(fig, path)


def fig7_positions_attitudes(scenario: Scenario, truth, log, path: Path) -> Path:
    """Fig. 7: rover and drone positions (desired, actual) and the drone's attitudes.

    The drone's desired position is the rover's goal plus the equilibrium offset (Eq. 4-6);
    its height has no controller, so an offset there is expected (paper, text of Fig. 7).
    """
    t = truth["t"]
    d_eq, h_eq = criteria.equilibrium_offset(scenario)
    fig, axes = plt.subplots(3, 3, figsize=(12, 8), sharex=True)
    goal_x, goal_y = _col(log, "rover_goal_x"), _col(log, "rover_goal_y")
    for i, axis in enumerate("xyz"):
        ax = axes[i, 0]
        ax.plot(t, truth["rover_pos"][:, i], label="actual", **ACTUAL)
        goal = (goal_x, goal_y, None)[i]
        if goal is not None:
            ax.plot(log["t"], goal, label="desired", **DESIRED)
        ax.set_ylabel(f"rover {axis} [m]")
        ax = axes[i, 1]
        ax.plot(t, truth["drone_pos"][:, i], label="actual", **ACTUAL)
        if i < 2 and goal is not None:
            ax.plot(log["t"], goal + (d_eq if i == 0 else 0.0), label="desired", **DESIRED)
        if i == 2:
            ax.axhline(h_eq, label="desired (equilibrium)", **DESIRED)
        ax.set_ylabel(f"drone {axis} [m]")
    # the drone's FLU body and the ENU world are the paper's frames B and W: Eq. 3's angles
    actual = np.array(
        [
            frames.paper_euler_from_rows(frames.quat_xyzw_rows(q))
            for q in np.asarray(truth["drone_quat"], dtype=float).tolist()
        ]
    ).reshape(-1, 3)
    for i, (name, want) in enumerate((("roll", "roll_d"), ("pitch", "pitch_d"), ("yaw", "yaw_d"))):
        ax = axes[i, 2]
        ax.plot(t, np.degrees(actual[:, i]), label="actual", **ACTUAL)
        if (d := _col(log, want)) is not None:
            ax.plot(log["t"], np.degrees(d), label="desired", **DESIRED)
        ax.set_ylabel(f"{name} [deg]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[2]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{scenario.name}: positions of both vehicles and attitudes (cf. paper Fig. 7)")
    return _finish(fig, path)


def fig9_wind_estimate(scenario: Scenario, truth, log, path: Path) -> Path | None:
    """Fig. 9: the adaptive estimate F_w_hat of the wind force against the true one."""
    if _col(log, "wind_est_x") is None:
        return None
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for i, axis in enumerate("xy"):
        ax = axes[i]
        ax.plot(truth["t"], truth["wind_force"][:, i], label="true", **DESIRED)
        ax.plot(log["t"], log[f"wind_est_{axis}"], label="estimate", **ACTUAL)
        ax.set_ylabel(f"wind force {axis.upper()}_W [N]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle(f"{scenario.name}: wind force estimate (cf. paper Fig. 9)")
    return _finish(fig, path)


def fuzzy_figures(scenario: Scenario, out_dir: Path) -> list[Path]:
    """Membership functions (Fig. 12) and control surface (Fig. 13) of a fuzzy controller, drawn
    by ``tetherkite.mission.fuzzy_plots`` from the run's controller config."""
    ctrl = scenario.mission.controller
    if "fuzzy" not in ctrl.kind:
        return []
    # imported here: scikit-fuzzy is loaded only for the figures of a fuzzy controller
    from tetherkite.mission.fuzzy_plots import plot_memberships, plot_surface

    return [
        plot_memberships(ctrl, out_dir / "fig12_memberships.png"),
        plot_surface(ctrl, out_dir / "fig13_surface.png"),
    ]


def make_all(scenario: Scenario, run_dir: str | Path) -> list[Path]:
    """Every figure of the run into ``run_dir/plots/``; returns the files written."""
    run_dir = Path(run_dir)
    out = run_dir / "plots"
    out.mkdir(parents=True, exist_ok=True)
    truth = criteria.load_truth(run_dir / "truth.npz")
    log_file = run_dir / "log.csv"
    log = criteria.load_log(log_file) if log_file.is_file() else None
    made = [
        fig5_tension_angle(scenario, truth, log, out / "fig5_tension_angle.png"),
        fig6_controller(scenario, truth, log, out / "fig6_controller.png"),
        fig7_positions_attitudes(scenario, truth, log, out / "fig7_positions_attitudes.png"),
    ]
    if (p := fig9_wind_estimate(scenario, truth, log, out / "fig9_wind_estimate.png")) is not None:
        made.append(p)
    made += fuzzy_figures(scenario, out)
    return made
