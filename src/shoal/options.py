"""Validating option tables: one strict pydantic configuration and one error translation.

Scenario sections and each vehicle or channel kind's own options are validated the same
way: unknown keys are errors, a string is not a number (``"60"``), a float is not an
integer (``agents = 4.0``), and the first problem becomes a
:class:`~shoal.errors.ScenarioError` naming its key path.
"""

from __future__ import annotations

from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shoal.errors import ScenarioError

#: The configuration of every options model.
STRICT = ConfigDict(extra="forbid", frozen=True, strict=True)
#: A random seed: a non-negative 64-bit integer.
SEED = Field(ge=0, le=2**63 - 1)

Options = TypeVar("Options", bound=BaseModel)


def validated(model: type[Options], data: Any, where: str = "") -> Options:
    """``data`` validated against ``model``; the first problem as a ScenarioError.

    Parameters
    ----------
    model : pydantic model class
        The schema.
    data : dict
        The table (parsed TOML).
    where : str
        Key path of the table, prefixed to the error's (``"vehicle"``).
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise first_error(exc).within(where) from None


def first_error(exc: ValidationError) -> ScenarioError:
    """The first error of a pydantic validation, located by its key path.

    Parameters
    ----------
    exc : pydantic.ValidationError
        The validation error of a scenario table.
    """
    missing = [e for e in exc.errors() if e["type"] == "missing"]
    if len(missing) > 1:  # every missing key at once, not one per run
        names = [".".join(str(p) for p in e["loc"]) for e in missing]
        return ScenarioError(names[0], f"required keys are missing: {', '.join(names)}")
    err = exc.errors()[0]
    where = ""
    for part in err["loc"]:
        if isinstance(part, int):
            where += f"[{part}]"
        elif where:
            where += f".{part}"
        else:
            where = str(part)
    kind = err["type"]
    if kind == "extra_forbidden":
        return ScenarioError(where, "unknown key")
    if kind == "missing":
        return ScenarioError(where, "required key is missing")
    got = err.get("input")
    shown = (
        repr(got) if not isinstance(got, dict | list) or len(repr(got)) < 60 else type(got).__name__
    )
    return ScenarioError(where, f"{err['msg'].lower()} (got {shown})")
