"""A sweep's keys and values, checked against the scenario schema before any run.

Every dotted key of ``[vary]`` must name a field of the schema (the vehicle's and the
channel's tables by the base's kinds; a free-form table only by the names the base has), and
every value a
run gives it must pass that field's type and bounds.
"""

from __future__ import annotations

import json
import types
import typing
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BaseModel, ConfigDict, TypeAdapter, ValidationError

from shoal.errors import ScenarioError
from shoal.scenario.registry import channel_table_model, vehicle_table_model
from shoal.scenario.schema import ScenarioSpec

if TYPE_CHECKING:
    from shoal.sweep.model import Sweep


def check_key(key: str, base: dict[str, Any]) -> None:
    """Refuse a dotted key that names no field of the scenario schema (or no parameter).

    Parameters
    ----------
    key : str
        The dotted key of ``[vary]``.
    base : dict
        The base scenario as parsed TOML (its vehicle kind and its free-form tables).
    """
    where = f"vary.{key}"
    model: Any = ScenarioSpec
    data: Any = base
    parts = key.split(".")
    for k, part in enumerate(parts):
        if k == 1 and parts[0] in KIND_TABLES:  # the table of the base's vehicle/channel kind
            model = _kind_model(base, parts[0])
        if model is dict:
            # free-form tables (formation.parameters): only names the base already has
            if not isinstance(data, dict) or part not in data:
                known = ", ".join(sorted(data)) if isinstance(data, dict) else "none"
                raise ScenarioError(
                    where, f"unknown key: {'.'.join(parts[: k + 1])!r} (known: {known})"
                )
            model = None
        elif model is None or part not in model.model_fields:
            known = ", ".join(model.model_fields) if model not in (None, dict) else "none"
            raise ScenarioError(
                where, f"unknown key: {'.'.join(parts[: k + 1])!r} (known here: {known})"
            )
        else:
            model = _inner_model(model.model_fields[part].annotation)
        data = data.get(part) if isinstance(data, dict) else None


def _inner_model(annotation: Any) -> Any:
    """The model (or dict, for free-form tables) a field's annotation leads into, else None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = typing.get_origin(annotation)
    if origin is dict:
        return dict
    if origin in (typing.Union, types.UnionType):
        found = [_inner_model(a) for a in typing.get_args(annotation)]
        for candidate in found:
            if candidate is not None:
                return candidate
    return None


#: Tables whose schema is their kind's options, by the key that names the kind.
KIND_TABLES = {"vehicle": vehicle_table_model, "channel": channel_table_model}


def _kind_model(base: dict[str, Any], section: str) -> Any:
    """The schema of the base scenario's ``[vehicle]`` or ``[channel]`` table."""
    table = base.get(section, {})
    try:
        return KIND_TABLES[section](table if isinstance(table, dict) else {})
    except ScenarioError as exc:
        raise exc.within("base") from None


def _field_type(key: str, base: dict[str, Any]) -> Any:
    """The pydantic type (annotation and bounds) of a dotted scenario key."""
    model: Any = ScenarioSpec
    parts = key.split(".")
    annotation: Any = None
    for k, part in enumerate(parts):
        if k == 1 and parts[0] in KIND_TABLES:
            model = _kind_model(base, parts[0])
        if model is dict:  # a free-form table: formation.parameters.NAME
            return float | list[float]
        info = model.model_fields[part]
        annotation = (
            Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
        )
        model = _inner_model(info.annotation)
    return annotation


def check_each_value(sweep: Sweep) -> None:
    """Check every distinct value each run gives a key against that key's type and bounds.

    Cheap (microseconds a value), so it covers every run: a negative seed at index 150 of
    a list, or ``agents = 10**9`` in the middle of one, is refused here with its index,
    before any scenario is built or any worker started.

    Parameters
    ----------
    sweep : Sweep
        The parsed sweep, its runs drawn.
    """
    config = ConfigDict(strict=True)
    for axis in sweep.axes:
        adapter = TypeAdapter(_field_type(axis.key, sweep.base_data), config=config)
        if isinstance(axis.values, range):
            # integers, and every bound of the schema is an interval: the ends decide
            candidates = [(0, axis.values[0]), (len(axis.values) - 1, axis.values[-1])]
        elif axis.kind == "values":
            candidates = list(enumerate(axis.values))
        else:
            candidates = list(enumerate(run[axis.key] for run in sweep.runs))
        seen: set[str] = set()
        for index, value in candidates:
            token = json.dumps(value, sort_keys=True, default=str)
            if token in seen:
                continue
            seen.add(token)
            try:
                adapter.validate_python(value)
            except ValidationError as exc:
                err = exc.errors()[0]
                what = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].lower()
                place = "run" if axis.kind != "values" else "value"
                raise ScenarioError(
                    f"vary.{axis.key}",
                    f"{place} {index} ({json.dumps(value, default=str)[:60]}): {what}",
                ) from None
