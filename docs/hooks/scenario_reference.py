"""MkDocs hook: the scenario reference, written at build time from the loader's own models,
and every ``tetherkite.x.y`` code path named on a page checked to exist.

``tetherkite.app.scenario.load_scenario`` validates a scenario file table by table with the
pydantic models of the layer that owns each table. ``TABLES`` below says which model reads which
table; every row of the generated page (type, unit, default, bounds, description) is read from
the model's ``model_fields``, so the page cannot drift from what the loader accepts.
tests/app/test_scenario_reference.py checks that every field the loader accepts is listed and
that each has a description.

A field's unit is the first ``[...]`` of its description (``[m/s]``; ``[-]`` for a pure number).
"""

from __future__ import annotations

import importlib
import logging
import re
import types
import typing
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from tetherkite.app import scenario as app_scenario
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common.scenario_files import packaged_scenarios, read_toml, scenario_path
from tetherkite.mission.config import PathConfig
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.sim import params as sim_params

log = logging.getLogger(f"mkdocs.plugins.{__name__}")

MARKER = "<!-- scenario-reference -->"
SCENARIOS_MARKER = "<!-- packaged-scenarios -->"


@dataclass(frozen=True)
class Table:
    """One table of a scenario file and the model the loader reads it with."""

    path: str  # TOML path: "" for the top level, "tether", "wind" (an array of tables) ...
    model: type[BaseModel]
    note: str = ""
    array: bool = False  # [[path]]: an array of tables
    #: file key -> the model field read for it, when the loader renames (rover.start)
    extra: dict[str, tuple[type[BaseModel], str]] = field(default_factory=dict)
    skip: frozenset[str] = frozenset()  # model fields the file does not set here
    defaults: BaseModel | None = None  # the instance whose values are the defaults
    use_doc: bool = True  # open the section with the model's docstring
    default_overrides: dict[str, Any] = field(default_factory=dict)


#: what each fuzzy variable is (Table 1; mission/controllers.py), and its unit
FUZZY_VARIABLES = {
    "controller.pitch.input1": (
        "Input 1 of the pitch rule base: F_x^m - T_x^eq, the force on "
        "the drone less its equilibrium share, in the drone's heading "
        "frame.",
        "N",
    ),
    "controller.pitch.input2": ("Input 2 of the pitch rule base: dF_x^m/dt.", "N/s"),
    "controller.pitch.output": (
        "Output of the pitch rule base: theta^f, added to theta^eq (Eq. 11).",
        "rad",
    ),
    "controller.yaw.input1": ("Input 1 of the yaw rule base: -F_y^m.", "N"),
    "controller.yaw.input2": ("Input 2 of the yaw rule base: -dF_y^m/dt.", "N/s"),
    "controller.yaw.output": (
        "Output of the yaw rule base: psi^f, a yaw rate with "
        'yaw_mode = "rate" (rad/s), an angle increment with "angle" '
        "(rad).",
        "rad/s",
    ),
}

_WORLD = sim_params.WorldParams
_WIND_KINDS = (
    sim_params.ConstantWind,
    sim_params.StepWind,
    sim_params.RampWind,
    sim_params.OneMinusCosineWind,
    sim_params.DrydenWind,
)


def tables() -> list[Table]:
    """Every table of a scenario file, in the order of a file, nested tables after their parent."""
    out = [
        Table(
            "",
            app_scenario._File,
            "The keys at the top of the file; every other key is one of the tables below.",
            use_doc=False,
            skip=frozenset(app_scenario._File.model_fields)
            - {"name", "description", "duration", "seed"},
        ),
        Table("world", app_scenario.WorldSection),
        Table(
            "rover",
            sim_params.RoverParams,
            extra={"start": (_WORLD, "rover_start")},
        ),
        Table(
            "drone",
            sim_params.DroneParams,
            "Fields left unset take the airframe's own value from its URDF "
            "(`sim/assets/*.urdf`, `<properties>`). Without `start` the drone starts at its "
            "equilibrium on the taut tether (Eq. 4-6 for the controller's `T_eq`, `alpha_eq`).",
            extra={"start": (_WORLD, "drone_start")},
        ),
        Table("tether", sim_params.TetherParams),
        Table(
            "winch",
            sim_params.WinchParams,
            "Optional: without a `[winch]` table the tether's length is fixed at `tether.length`.",
            skip=frozenset({"schedule"}),
        ),
        Table(
            "winch.schedule",
            sim_params.WinchWaypoint,
            "The rover's firmware plays the schedule by commanding the winch's rate; a "
            "MAV_CMD_DO_WINCH from a client ends it.",
            array=True,
        ),
        Table("loadcell", sim_params.LoadCellParams),
    ]
    for kind in _WIND_KINDS:
        literal = typing.get_args(kind.model_fields["kind"].annotation)[0]
        out.append(Table(f"wind:{literal}", kind, array=True))
    out += [
        Table(
            "autopilot",
            AutopilotParams,
            "In a scenario `start_airborne` defaults to true (the drone starts in the air on its "
            "tether). The lockstep latency is set in `[rates]`.",
            skip=frozenset({"client_latency_ticks"}),
            default_overrides={"start_airborne": True},
        ),
        Table("rates", app_scenario.Rates),
        Table("path", PathConfig),
        Table("controller", ControllerConfig),
        Table("faults", app_scenario.Faults),
        Table("expect", app_scenario.Expect),
    ]
    return out


# ---------------------------------------------------------------------------------------------
# reading a field


def _unwrap(annotation: Any) -> tuple[Any, list[Any], bool]:
    """(the bare type, the constraints found on the way, whether None is allowed)."""
    metadata: list[Any] = []
    optional = False
    while True:
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            annotation, *meta = typing.get_args(annotation)
            for m in meta:
                metadata += list(getattr(m, "metadata", [])) if isinstance(m, FieldInfo) else [m]
            continue
        if origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            optional = optional or len(args) < len(typing.get_args(annotation))
            if len(args) == 1:
                annotation = args[0]
                continue
        return annotation, metadata, optional


def nested_model(info: FieldInfo) -> type[BaseModel] | None:
    """The model of a field that is itself a table, else None."""
    bare, _, _ = _unwrap(info.annotation)
    return bare if isinstance(bare, type) and issubclass(bare, BaseModel) else None


def type_name(annotation: Any) -> str:
    bare, _, _ = _unwrap(annotation)
    origin = typing.get_origin(bare)
    if origin is Literal:
        return " \\| ".join(f"`{a!r}`".replace("'", '"') for a in typing.get_args(bare))
    if origin in (tuple, list):
        args = typing.get_args(bare)
        if origin is tuple and args and args[-1] is not Ellipsis:
            return "[" + ", ".join(type_name(a) for a in args) + "]"
        return f"list of {type_name(args[0])}" if args else "list"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(type_name(a) for a in typing.get_args(bare))
    if isinstance(bare, type) and issubclass(bare, BaseModel):
        return "table"
    return {float: "float", int: "integer", bool: "boolean", str: "string"}.get(
        bare, getattr(bare, "__name__", str(bare))
    )


_BOUND_SYMBOLS = (
    (annotated_types.Gt, "gt", "> {}"),
    (annotated_types.Ge, "ge", "≥ {}"),
    (annotated_types.Lt, "lt", "< {}"),
    (annotated_types.Le, "le", "≤ {}"),
    (annotated_types.MinLen, "min_length", "length ≥ {}"),
    (annotated_types.MaxLen, "max_length", "length ≤ {}"),
)


def _constraints(annotation: Any, info: FieldInfo) -> list[Any]:
    found = list(info.metadata)
    bare, meta, _ = _unwrap(annotation)
    found += meta
    origin = typing.get_origin(bare)
    if origin in (tuple, list):  # a vector's bounds are its elements'
        for arg in typing.get_args(bare):
            if arg is not Ellipsis:
                found += _unwrap(arg)[1]
    return found


def bounds(info: FieldInfo) -> str:
    parts: list[str] = []
    for c in _constraints(info.annotation, info):
        for kind, attr, fmt in _BOUND_SYMBOLS:
            if isinstance(c, kind):
                text = fmt.format(_bound(getattr(c, attr)))
                if text not in parts:
                    parts.append(text)
        pattern = getattr(c, "pattern", None)
        if isinstance(pattern, str):
            parts.append(f"matches `{pattern}`")
    return ", ".join(parts)


def _num(v: Any) -> str:
    return repr(v)


def _bound(v: Any) -> str:
    """A bound as a reader writes it: 604800, not 604800.0."""
    return str(int(v)) if isinstance(v, float) and v.is_integer() else repr(v)


def unit(description: str | None) -> str:
    """The first ``[...]`` of a description: the field's unit (``-``: a pure number)."""
    m = re.search(r"\[([^\]]+)\]", description or "")
    return m.group(1) if m else ""


def _toml_value(v: Any) -> str:
    if v is None:
        return "unset"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return _num(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, BaseModel):
        return "table"
    return str(v)


def default_of(info: FieldInfo) -> Any:
    if info.default is not PydanticUndefined:
        return info.default
    if info.default_factory is not None:
        return info.default_factory()
    return PydanticUndefined


@dataclass(frozen=True)
class Row:
    key: str  # dotted TOML path of the field, from the top of the file
    type: str
    unit: str
    default: str
    bounds: str
    description: str
    required: bool


def _rows(
    model: type[BaseModel], prefix: str, instance: BaseModel | None, table: Table | None
) -> list[tuple[str, list[Row], type[BaseModel]]]:
    """[(table path, its rows, its model)] for a model and the tables nested in it."""
    rows: list[Row] = []
    nested: list[tuple[str, list[Row], type[BaseModel]]] = []
    fields: list[tuple[str, FieldInfo, Any]] = []
    skip = table.skip if table else frozenset()
    for name, info in model.model_fields.items():
        if name in skip:
            continue
        value = getattr(instance, name) if instance is not None else default_of(info)
        if table and name in table.default_overrides:
            value = table.default_overrides[name]
        fields.append((name, info, value))
    for key, (owner, name) in (table.extra if table else {}).items():
        info = owner.model_fields[name]
        fields.append((key, info, default_of(info)))
    for name, info, value in fields:
        key = f"{prefix}.{name}" if prefix else name
        sub = nested_model(info)
        if sub is not None:
            nested += _rows(sub, key, value if isinstance(value, BaseModel) else None, None)
            continue
        required = value is PydanticUndefined
        rows.append(
            Row(
                key=key,
                type=type_name(info.annotation),
                unit=unit(info.description),
                default="required" if required else _toml_value(value),
                bounds=bounds(info),
                description=info.description or "",
                required=required,
            )
        )
    return [(prefix, rows, model), *nested]


def reference_rows() -> list[tuple[Table, str, list[Row], type[BaseModel]]]:
    """Every documented table: (its Table, its TOML path, its rows, the model read)."""
    out = []
    for t in tables():
        prefix = t.path.split(":")[0]
        for path, rows, model in _rows(t.model, prefix, t.defaults, t):
            out.append((t, path, rows, model))
    return out


def _without_unit(description: str) -> str:
    """The description as the table shows it: its unit has a column of its own."""
    return re.sub(r"\s*\[[^\]]+\]", "", description, count=1)


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _heading(t: Table, path: str) -> str:
    if not path:
        return "Top level"
    if ":" in t.path:
        kind = t.path.split(":")[1]
        return f'`[[wind]]` kind = "{kind}"'
    return f"`[[{path}]]`" if t.array else f"`[{path}]`"


def _first_paragraph(doc: str | None) -> str:
    """A docstring's first paragraph, its reStructuredText literals as Markdown's."""
    if not doc:
        return ""
    para = " ".join(doc.strip().split("\n\n")[0].split())
    return para.replace("``", "`")


def reference_markdown() -> str:
    """The scenario reference: one section per table, one row per field."""
    lines: list[str] = []
    for t, path, rows, model in reference_rows():
        lines += [f"### {_heading(t, path)}", ""]
        about = _first_paragraph(model.__doc__) if t.use_doc else ""
        if about:
            lines += [about, ""]
        if t.note and path == t.path.split(":")[0]:
            lines += [t.note, ""]
        if path in ("controller.pitch", "controller.yaw"):
            lines += [
                "A file that sets this table gives all three of `input1`, `input2` and `output`, "
                "each with its `limit`; left out, the axis takes the defaults below.",
                "",
            ]
        variable = FUZZY_VARIABLES.get(path)
        if variable:
            lines += [variable[0], ""]
        if not rows:
            continue
        lines += [
            "| key | type | unit | default | bounds | description |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            name = r.key.rsplit(".", 1)[-1]
            if variable and " or " in r.unit:  # the variable's own unit
                r = replace(r, unit=variable[1])
            lines.append(
                f"| `{name}` | {r.type} | {_cell(r.unit)} | `{r.default}` | "
                f"{_cell(r.bounds)} | {_cell(_without_unit(r.description))} |"
            )
        lines.append("")
    return "\n".join(lines)


def scenarios_markdown() -> str:
    """The packaged scenarios with their descriptions."""
    lines = ["| scenario | description |", "|---|---|"]
    for name in packaged_scenarios():
        about = str(read_toml(scenario_path(name)).get("description", ""))
        lines.append(f"| `{name}` | {_cell(about)} |")
    return "\n".join(lines) + "\n"


_CODE_PATH = re.compile(r"`(tetherkite(?:\.\w+)+)`")


def missing_code_paths(markdown: str) -> list[str]:
    """The ``tetherkite.module.name`` paths in code spans that import or attribute access
    cannot find."""
    missing = []
    for path in sorted(set(_CODE_PATH.findall(markdown))):
        parts = path.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj: Any = importlib.import_module(".".join(parts[:i]))
                break
            except ImportError:
                continue
        try:
            for name in parts[i:]:
                obj = getattr(obj, name)
        except AttributeError:
            missing.append(path)
    return missing


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    for path in missing_code_paths(markdown):
        log.warning("%s names %s, which the code does not have", page.file.src_path, path)
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, reference_markdown())
    if SCENARIOS_MARKER in markdown:
        markdown = markdown.replace(SCENARIOS_MARKER, scenarios_markdown())
    return markdown
