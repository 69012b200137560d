"""A sweep's figures (matplotlib, headless) and its envelope table, from the results rows.

- ``heatmap_<by>=<value>.png``: the fraction of passing runs over two chosen axes (the sweep's
  ``[plot] heatmap``, else its first two numeric axes), one map per value of ``[plot] by``
  (else the first text axis), so each controller gets its own; ``heatmap.png`` all side by side.
- ``criterion_<name>.png``: each criterion's value against each numeric axis, coloured by ``by``.
- ``envelope.csv``: per ``by`` value and per value of the heat map's second axis, the largest
  value of its first axis up to which every point passed (``none`` if the smallest fails).
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from tetherkite.app.sweep.results import FIXED


def _numeric(rows: list[dict[str, Any]], col: str) -> bool:
    vals = [r.get(col) for r in rows if r.get(col) is not None]
    return bool(vals) and all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)


def chosen_axes(sweep, rows) -> tuple[str | None, str | None, str | None]:
    """(x, y, by) for the heat map."""
    axes = sweep.axis_names
    num = [a for a in axes if _numeric(rows, a)]
    text = [a for a in axes if a not in num]
    x, y = sweep.model.plot.heatmap or ((num + [None, None])[0], (num + [None, None])[1])
    by = sweep.model.plot.by or (text[0] if text else None)
    return x, y, by


def criteria_columns(sweep, rows) -> list[str]:
    skip = set(FIXED) | set(sweep.axis_names)
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in skip and k not in cols and not k.endswith("_passed")]
    return [c for c in cols if _numeric(rows, c)]


def make_all(sweep, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / "plots"
    folder.mkdir(exist_ok=True)
    made: list[Path] = []
    x, y, by = chosen_axes(sweep, rows)
    groups = defaultdict(list)
    for r in rows:
        groups[r.get(by) if by else "all"].append(r)
    if x and y:
        ordered = sorted(groups.items(), key=lambda kv: str(kv[0]))
        for b, grp in ordered:
            fig, ax = plt.subplots(figsize=(6, 4.5))
            im = _heatmap(ax, grp, x, y)
            ax.set_title(f"{sweep.name}: passed, {by} = {b}" if by else f"{sweep.name}: passed")
            fig.colorbar(im, ax=ax, label="fraction of runs passed")
            fig.tight_layout()
            p = folder / f"heatmap_{by}={b}.png" if by else folder / "heatmap.png"
            fig.savefig(p, dpi=110)
            plt.close(fig)
            made.append(p)
        if by and len(ordered) > 1:  # all maps side by side: the figure for a report
            fig, axs = plt.subplots(1, len(ordered), figsize=(4.2 * len(ordered), 3.8))
            for ax, (b, grp) in zip(axs, ordered, strict=True):
                im = _heatmap(ax, grp, x, y)
                ax.set_title(f"{by} = {b}")
                if ax is not axs[0]:
                    ax.set_ylabel("")
            fig.colorbar(im, ax=list(axs), label="fraction of runs passed")
            fig.suptitle(f"{sweep.name}: passed")
            p = folder / "heatmap.png"
            fig.savefig(p, dpi=110, bbox_inches="tight")
            plt.close(fig)
            made.append(p)
    num_axes = [a for a in sweep.axis_names if _numeric(rows, a)]
    for crit in criteria_columns(sweep, rows):
        if not num_axes:
            break
        fig, axs = plt.subplots(1, len(num_axes), figsize=(4.5 * len(num_axes), 3.6), squeeze=False)
        for ax, a in zip(axs[0], num_axes, strict=True):
            for b, grp in sorted(groups.items(), key=lambda kv: str(kv[0])):
                pts = [(r[a], r[crit]) for r in grp if r.get(crit) is not None]
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o", alpha=0.7, label=str(b))
            ax.set_xlabel(a)
            ax.set_ylabel(crit)
            ax.grid(alpha=0.3)
        if by:
            axs[0][0].legend(title=by, fontsize=8)
        fig.suptitle(f"{sweep.name}: {crit}")
        fig.tight_layout()
        p = folder / f"criterion_{crit}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        made.append(p)
    env = envelope(sweep, rows)
    if env is not None:
        ex, ey, eby, table = env
        with open(out / "envelope.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([eby or "-", ey, f"max {ex} passed"])
            for (b, yv), v in sorted(table.items(), key=lambda kv: (str(kv[0][0]), kv[0][1])):
                w.writerow([b, yv, "none" if v is None else v])
    return made


def _heatmap(ax, grp: list[dict[str, Any]], x: str, y: str):
    """The fraction of passing runs in each (x, y) cell, annotated; returns the image."""
    xs = sorted({r[x] for r in grp})
    ys = sorted({r[y] for r in grp})
    frac = [[math.nan] * len(xs) for _ in ys]
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            cell = [r["passed"] for r in grp if r[x] == xv and r[y] == yv]
            if cell:
                frac[j][i] = sum(cell) / len(cell)
                ax.text(i, j, f"{frac[j][i]:.0%}", ha="center", va="center", fontsize=8)
    im = ax.imshow(frac, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    return im


def envelope(sweep, rows):
    """(x, y, by, {(by value, y value): largest x up to which every run passed, or None})."""
    x, y, by = chosen_axes(sweep, rows)
    if not (x and y):
        return None
    cells: dict[tuple[Any, Any], dict[Any, bool]] = defaultdict(dict)
    for r in rows:
        key = (r.get(by) if by else "all", r[y])
        cells[key][r[x]] = cells[key].get(r[x], True) and bool(r["passed"])
    table = {}
    for key, by_x in cells.items():
        best = None
        for xv in sorted(by_x):
            if not by_x[xv]:
                break
            best = xv
        table[key] = best
    return x, y, by, table
