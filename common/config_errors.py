"""Configuration errors that a user can act on: "<file>: <dotted.field>: <expected>, got <value>".

Every layer that reads a configuration file (the application's scenario composition, the ground
client's own reading of a scenario) validates with pydantic and turns the first error into one
``ScenarioError`` through ``validate``, so a bad file reads the same whoever reads it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

# The wind events' discriminator values: pydantic puts the tag into the error location, which the
# user never wrote, so it is dropped from the dotted field name.
WIND_KINDS = frozenset({"constant", "step", "ramp", "one_minus_cosine", "dryden"})


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file, the field and the fix."""

    def __init__(self, file: str | Path, field: str, expected: str, got: Any):
        self.file, self.field, self.expected, self.got = str(file), field, expected, got
        super().__init__(f"{self.file}: {field}: {expected}, got {_show(got)}")


def _show(value: Any) -> str:
    if isinstance(value, dict):
        return "a table" if value else "an empty table"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class FieldError(ValueError):
    """Raised inside our own validators to name the exact field (pydantic would name the model)."""

    def __init__(self, field: str, expected: str, got: Any):
        self.field, self.expected, self.got = field, expected, got
        super().__init__(f"{field}: {expected}")


def validate(
    file: Path | str,
    model: type[BaseModel],
    data: Any,
    prefix: tuple[Any, ...] | Callable[[tuple[Any, ...]], tuple[Any, ...]] = (),
) -> Any:
    """``model.model_validate(data)``, or ``ScenarioError`` naming ``file`` and the field, whose
    location is ``prefix`` + pydantic's (or ``prefix(loc)`` where the file's layout differs from
    the model's)."""
    relocate = prefix if callable(prefix) else (lambda loc: (*prefix, *loc))
    try:
        return model.model_validate(data)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        cause = first.get("ctx", {}).get("error")
        if isinstance(cause, FieldError):
            loc = (*first["loc"], cause.field)
            raise ScenarioError(file, _dotted(relocate(loc)), cause.expected, cause.got) from None
        loc = relocate(tuple(first["loc"]))
        if first["type"] == "missing" and loc and isinstance(loc[-1], int):
            # a short fixed-length array: pydantic reports the absent item, the user wrote the array
            raise ScenarioError(
                file,
                _dotted(loc[:-1]),
                f"must have more items (item [{loc[-1]}] is missing)",
                _lookup(data, first["loc"][:-1]),
            ) from None
        got = first.get("input", None)
        if first["type"] == "missing":
            got = _Nothing()
        elif first["type"] == "union_tag_invalid":
            got = first.get("ctx", {}).get("tag")
        raise ScenarioError(file, _dotted(loc), _expected(first), got) from None


class _Nothing:
    def __repr__(self) -> str:
        return "nothing"


def _lookup(data: Any, loc: tuple[Any, ...]) -> Any:
    for part in loc:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _dotted(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _expected(error: dict[str, Any]) -> str:
    kind, ctx = error["type"], error.get("ctx", {})
    bounds = {
        "greater_than": ("must be > {}", "gt"),
        "greater_than_equal": ("must be >= {}", "ge"),
        "less_than": ("must be < {}", "lt"),
        "less_than_equal": ("must be <= {}", "le"),
    }
    if kind in bounds:
        text, key = bounds[kind]
        return text.format(_num(ctx[key]))
    if kind == "extra_forbidden":
        return "unknown key (not part of the schema)"
    if kind == "missing":
        return "is required"
    if kind in ("float_type", "float_parsing", "int_type", "int_parsing", "int_from_float"):
        return "must be a number" if kind.startswith("float") else "must be an integer"
    if kind in ("bool_type", "bool_parsing"):
        return "must be true or false"
    if kind in ("string_type",):
        return "must be a string"
    if kind in ("list_type", "tuple_type"):
        return "must be an array"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return "must be a table"
    if kind in ("too_short", "too_long"):
        want = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        return f"must have {'at least' if kind == 'too_short' else 'at most'} {want} items"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}"
    if kind == "union_tag_invalid":
        return f"kind must be one of {ctx.get('expected_tags')}"
    if kind == "union_tag_not_found":
        return f"needs a {ctx.get('discriminator')} key"
    if kind == "string_pattern_mismatch":
        return f"must match {ctx.get('pattern')}"
    if kind == "finite_number":
        return "must be a finite number"
    if kind == "value_error":
        return str(ctx.get("error", error["msg"]))
    msg = str(error["msg"])
    return msg[0].lower() + msg[1:] if msg else kind


def _num(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)
