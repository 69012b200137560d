"""Sweep files: a base scenario, fixed overrides and axes over any scenario field.

A sweep file is TOML::

    name = "gust-envelope"
    base = "gust-1cos"          # a packaged scenario's name, or a file (relative to the sweep)
    seed = 0                    # seeds the Latin hypercube and the repeats' derived seeds
    samples = 0                 # Latin hypercube samples over the range axes (0: no ranges)
    repeats = 1                 # each point this many times; > 1 gives each a derived seed

    [set]                       # fixed overrides of every point, dotted path -> value
    duration = 14.0

    [axes]                      # dotted path -> list (a grid axis) or {low, high} (a range)
    "wind.0.force.0" = [0.0, 4.0, 7.0, 10.0]
    "controller.kind" = ["fuzzy", "adaptive"]
    "tether.stiffness" = {low = 15.0, high = 25.0}

    [plot]                      # optional: the heat map's two axes and the axis it is split by
    heatmap = ["wind.0.force.0", "wind.0.duration"]
    by = "controller.kind"

A dotted path walks the scenario's TOML tables: a name picks a key (created if missing, so the
scenario's own validation refuses a misspelt one), a number picks a list element
(``wind.0.force.0`` is the first wind event's force along X_W). Points are the grid's product
(axes in file order) times the Latin hypercube's samples times the repeats.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from tetherkite.common.scenario_files import read_toml, scenario_path

PACKAGED_DIR = "sweeps"


class SweepError(ValueError):
    """A sweep that cannot run; the message names the file or point and the field."""


class Range(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    low: float
    high: float
    integer: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if not self.low < self.high:
            raise ValueError(f"must have low < high, got low={self.low}, high={self.high}")
        return self


class Plot(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    heatmap: tuple[str, str] | None = None
    by: str | None = None


class SweepModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")
    description: str = ""
    base: str
    seed: int = Field(0, ge=0, lt=2**32)
    samples: int = Field(0, ge=0)
    repeats: int = Field(1, ge=1)
    set: dict[str, Any] = {}
    axes: dict[str, list[Any] | Range] = Field(min_length=1)
    plot: Plot = Plot()

    @model_validator(mode="after")
    def _consistent(self) -> SweepModel:
        for path, axis in self.axes.items():
            if isinstance(axis, list) and not axis:
                raise ValueError(f"axes.{path}: must list at least one value")
        has_range = any(isinstance(a, Range) for a in self.axes.values())
        if has_range and self.samples == 0:
            raise ValueError("samples: must be > 0 when an axis is a range {low, high}")
        if not has_range and self.samples:
            raise ValueError("samples: needs at least one range axis {low, high}")
        for name in [*(self.plot.heatmap or ()), *([self.plot.by] if self.plot.by else [])]:
            if name not in self.axes:
                raise ValueError(f"plot: {name!r} must be one of the axes")
        return self


@dataclass(frozen=True)
class Point:
    """One run of the sweep: its id, the axes' values, repeat number and seed."""

    id: str
    values: dict[str, Any]
    repeat: int
    seed: int
    scenario_text: str = field(repr=False)


@dataclass(frozen=True)
class Sweep:
    file: Path
    model: SweepModel
    base_file: Path
    base_raw: dict[str, Any]

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def axis_names(self) -> list[str]:
        return list(self.model.axes)


def packaged_sweeps() -> list[str]:
    from importlib import resources

    folder = resources.files("tetherkite") / PACKAGED_DIR
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def sweep_path(ref: str | Path) -> Path:
    from importlib import resources

    candidate = Path(ref)
    if candidate.suffix == ".toml" or candidate.exists():
        if not candidate.is_file():
            raise SweepError(f"{candidate}: file: must be an existing TOML file")
        return candidate
    packaged = Path(str(resources.files("tetherkite") / PACKAGED_DIR / f"{ref}.toml"))
    if packaged.is_file():
        return packaged
    raise SweepError(f"{ref}: sweep: must be a TOML file or one of: {', '.join(packaged_sweeps())}")


def load_sweep(ref: str | Path) -> Sweep:
    file = sweep_path(ref)
    try:
        raw = tomllib.loads(file.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise SweepError(f"{file}: file: must be UTF-8 TOML ({err})") from None
    try:
        model = SweepModel.model_validate(raw)
    except ValidationError as err:
        first = err.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "(top)"
        raise SweepError(f"{file}: {loc}: {first['msg']}") from None
    base_ref = model.base
    if base_ref.endswith(".toml") and not Path(base_ref).is_absolute():
        base_ref = str(file.parent / base_ref)
    try:
        base_file = scenario_path(base_ref)
        base_raw = read_toml(base_file)
    except ValueError as err:
        raise SweepError(f"{file}: base: {err}") from None
    return Sweep(file=file, model=model, base_file=base_file, base_raw=base_raw)


# ---------------------------------------------------------------------------------------------
# points


def lhs_samples(ranges: dict[str, Range], n: int, seed: int) -> list[dict[str, float]]:
    """``n`` seeded Latin hypercube samples (scipy.stats.qmc) scaled into the ranges."""
    from scipy.stats import qmc

    names = list(ranges)
    unit = qmc.LatinHypercube(d=len(names), rng=np.random.default_rng(seed)).random(n)
    lows = [ranges[k].low for k in names]
    highs = [ranges[k].high for k in names]
    scaled = qmc.scale(unit, lows, highs)
    out = []
    for row in scaled:
        sample = {}
        for k, v in zip(names, row, strict=True):
            sample[k] = int(round(v)) if ranges[k].integer else float(v)
        out.append(sample)
    return out


def derived_seed(sweep_seed: int, condition: int, repeat: int) -> int:
    """A run's seed from the sweep's seed, the condition's index and the repeat number
    (numpy SeedSequence: independent streams, the same every time)."""
    seq = np.random.SeedSequence([sweep_seed, condition, repeat])
    return int(seq.generate_state(1, dtype=np.uint32)[0])


def conditions(sweep: Sweep) -> list[dict[str, Any]]:
    """The axes' value combinations: grid product x Latin hypercube samples."""
    m = sweep.model
    grid = {k: v for k, v in m.axes.items() if isinstance(v, list)}
    ranges = {k: v for k, v in m.axes.items() if isinstance(v, Range)}
    samples = lhs_samples(ranges, m.samples, m.seed) if ranges else [{}]
    out = []
    for combo in itertools.product(*grid.values()):
        g = dict(zip(grid, combo, strict=True))
        for s in samples:
            merged = {**g, **s}
            out.append({k: merged[k] for k in m.axes})  # file order
    return out


def apply_override(raw: dict[str, Any], path: str, value: Any) -> None:
    """Set ``path`` (dotted, numbers index lists) in the TOML tables ``raw``, in place."""
    parts = path.split(".")
    node: Any = raw
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = ".".join(parts[: depth + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise SweepError(f"{path}: {where}: must index the {len(node)}-element list")
            key: Any = int(part)
        elif isinstance(node, dict):
            key = part
            if not last and key not in node:
                node[key] = {}
        else:
            raise SweepError(f"{path}: {where}: the path goes into a value that is no table")
        if last:
            node[key] = copy.deepcopy(value)
        else:
            node = node[key]


def points(sweep: Sweep) -> list[Point]:
    """Every point of the sweep with its scenario text (not validated: see validate_points)."""
    m = sweep.model
    base = copy.deepcopy(sweep.base_raw)
    for path, value in m.set.items():
        try:
            apply_override(base, path, value)
        except SweepError as err:
            raise SweepError(f"{sweep.file}: set: {err}") from None
    out = []
    conds = conditions(sweep)
    width = max(4, len(str(len(conds) * m.repeats)))
    for c, values in enumerate(conds):
        for r in range(m.repeats):
            raw = copy.deepcopy(base)
            idx = c * m.repeats + r
            pid = f"p{idx:0{width}d}"
            for path, value in values.items():
                try:
                    apply_override(raw, path, value)
                except SweepError as err:
                    raise SweepError(f"{describe(Point(pid, values, r, 0, ''))}: {err}") from None
            if m.repeats > 1:
                raw["seed"] = derived_seed(m.seed, c, r)
            raw["name"] = f"{m.name}-{pid}"
            vals = ", ".join(f"{k} = {v!r}" for k, v in values.items())
            raw["description"] = f"sweep {m.name}, {pid}: {vals}, repeat {r}"
            seed = int(raw.get("seed", 0))
            out.append(Point(pid, values, r, seed, to_toml(raw)))
    return out


def describe(point: Point) -> str:
    vals = ", ".join(f"{k}={v!r}" for k, v in point.values.items())
    return f"point {point.id} ({vals}, repeat {point.repeat})"


def plan(sweep: Sweep, pts: list[Point]) -> dict[str, Any]:
    """What resume compares: the same sweep gives the same plan."""
    return {
        "name": sweep.name,
        "axes": sweep.axis_names,
        "points": [
            {"id": p.id, "values": p.values, "repeat": p.repeat, "seed": p.seed} for p in pts
        ],
    }


# ---------------------------------------------------------------------------------------------
# a small TOML writer (tomllib reads only): tables, arrays of tables, inline scalars and lists


def _key(k: str) -> str:
    return k if k and all(ch.isalnum() or ch in "_-" for ch in k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise SweepError(f"cannot write {v!r} ({type(v).__name__}) to TOML")


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit(table: dict[str, Any], prefix: str, lines: list[str]) -> None:
    for k, v in table.items():
        if not isinstance(v, dict) and not _is_table_list(v):
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in table.items():
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if isinstance(v, dict):
            lines += ["", f"[{name}]"]
            _emit(v, name, lines)
        elif _is_table_list(v):
            for item in v:
                lines += ["", f"[[{name}]]"]
                _emit(item, name, lines)


def to_toml(raw: dict[str, Any]) -> str:
    lines: list[str] = []
    _emit(raw, "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def validate_points(pts: list[Point]) -> None:
    """Load every point with ``load_scenario`` (in a scratch folder, so a refused sweep writes
    nothing); the first bad one raises ``SweepError`` naming the point and the field."""
    import tempfile

    from tetherkite.app.scenario import ScenarioError, load_scenario

    with tempfile.TemporaryDirectory(prefix="tetherkite-sweep-") as tmp:
        for p in pts:
            f = Path(tmp) / f"{p.id}.toml"
            f.write_text(p.scenario_text, encoding="utf-8")
            try:
                s = load_scenario(f)
            except ScenarioError as err:
                detail = str(err)[len(err.file) + 2 :] if str(err).startswith(err.file) else err
                raise SweepError(f"{describe(p)}: {detail}") from None
            if not s.autopilot.start_airborne:
                raise SweepError(
                    f"{describe(p)}: autopilot.start_airborne: must be true for a sweep (each "
                    "point is a `tetherkite run`), got false"
                )
