"""SWEEP.toml: a base scenario, the dotted keys to vary and how, checked before any work.

::

    base = "paper-sim1"          # a scenario path (relative to this file) or a packaged name
    mode = "random"              # "grid" (every combination) or "random"
    samples = 1000               # random mode
    seed = 7
    [vary]
    "initial.random.seed" = { range = [0, 1000] }          # integers 0..999
    "gains.K1" = [[-2.0, -1.2], [-1.0, -1.0]]              # a list of values
    "environment.current.speed" = { uniform = [0.0, 0.5] } # random mode only

Each entry of ``[vary]`` is a list of values, or a table with one of ``range = [start,
stop]`` or ``[start, stop, step]`` (integers, stop excluded), ``linspace = [start, stop,
count]``, ``uniform = [low, high]`` or ``normal = [mean, std]`` (the last two draw, so they
need random mode). In grid mode the runs are every combination; in random mode each run
draws every key independently (a list or a range uniformly), seeded.

A key that sets ``initial.random.*`` replaces the base's explicit initial states with seeded
random ones (and a key under ``initial.position`` or ``initial.velocity`` drops
``initial.random``), so a sweep over seeds works on a base with explicit states.

Nothing in the file is executed: it is TOML, and every value is checked by building the
scenario it makes.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shoal.errors import ScenarioError
from shoal.mission.run_memory import run_bytes
from shoal.mission.simulation import estimated_output_bytes
from shoal.scenario.load import (
    Scenario,
    build_scenario,
    packaged_names,
    packaged_text,
    read_toml,
)
from shoal.sweep.checks import check_each_value, check_key
from shoal.sweep.model import Axis, Sweep, apply_values

#: More runs than this in one sweep are refused (grid products grow fast).
MAX_RUNS = 1_000_000


class _SweepFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    base: str
    mode: Literal["grid", "random"] = "grid"
    samples: int | None = None
    seed: int = 0
    chunk_size: int | None = Field(default=None, ge=1)
    vary: dict[str, Any]


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; every problem is a ScenarioError naming its key.

    Parameters
    ----------
    path : str or pathlib.Path
        The sweep file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(path), f"cannot read the sweep file: {exc}") from None
    return parse_sweep(text, origin=str(path), folder=path.parent)


def parse_sweep(text: str, origin: str = "<string>", folder: Path | None = None) -> Sweep:
    r"""Check sweep TOML text; see :func:`load_sweep` and the module docstring.

    Parameters
    ----------
    text : str
        The sweep's TOML text.
    origin : str
        Where the text came from, for errors.
    folder : pathlib.Path, optional
        The folder relative ``base`` paths are read from.

    Examples
    --------
    >>> s = parse_sweep('base = "paper-sim1"\n[vary]\n"gains.K1" = [[-2.0, -1.2], [-1.0, -1.0]]')
    >>> len(s.runs), s.runs[1]
    (2, {'gains.K1': [-1.0, -1.0]})
    """
    raw = read_toml(text, origin)
    try:
        spec = _SweepFile.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        what = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].lower()
        raise ScenarioError(where, what) from None
    base_text = _base_text(spec.base, folder)
    base_data = read_toml(base_text, "base")
    build_scenario(copy.deepcopy(base_data))  # the base itself must be valid
    if not spec.vary:
        raise ScenarioError("vary", "no keys to vary")
    axes = tuple(_axis(key, value, spec.mode) for key, value in spec.vary.items())
    for axis in axes:
        check_key(axis.key, base_data)
    runs = _runs(spec, axes)
    sweep = Sweep(
        spec.base,
        base_data,
        base_text,
        spec.mode,
        spec.samples,
        spec.seed,
        spec.chunk_size,
        axes,
        runs,
        text,
    )
    check_each_value(sweep)
    return dataclasses.replace(sweep, run_bytes=_check_values(sweep))


def _base_text(base: str, folder: Path | None) -> str:
    candidate = Path(base) if folder is None or Path(base).is_absolute() else folder / base
    if candidate.is_file():
        try:
            return candidate.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError("base", f"cannot read {candidate}: {exc}") from None
    if base in packaged_names():
        return packaged_text(base)
    raise ScenarioError(
        "base",
        f"no scenario file {candidate} and no packaged scenario {base!r} "
        f"(packaged: {', '.join(packaged_names())})",
    )


def _axis(key: str, spec: Any, mode: str) -> Axis:
    where = f"vary.{key}"
    if isinstance(spec, list):
        if not spec:
            raise ScenarioError(where, "empty list of values")
        return Axis(key, "values", tuple(spec))
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ScenarioError(
            where,
            "expected a list of values or one of { range = [...] }, { linspace = [...] }, "
            "{ uniform = [low, high] }, { normal = [mean, std] }",
        )
    ((kind, args),) = spec.items()
    if not isinstance(args, list) or not all(
        isinstance(a, int | float) and not isinstance(a, bool) for a in args
    ):
        raise ScenarioError(where, f"{kind} takes a list of numbers, got {args!r}")
    if kind == "range":
        if len(args) not in (2, 3) or not all(isinstance(a, int) for a in args):
            raise ScenarioError(where, "range takes [start, stop] or [start, stop, step] integers")
        if len(args) == 3 and args[2] == 0:
            raise ScenarioError(where, "range step must not be 0")
        values = range(*args)
        if len(values) == 0:
            raise ScenarioError(where, f"empty range {args} (stop is excluded)")
        if mode == "grid" and len(values) > MAX_RUNS:
            raise ScenarioError(where, f"range of {len(values)} values, more than {MAX_RUNS} runs")
        return Axis(key, "values", values)
    if kind == "linspace":
        if len(args) != 3 or not isinstance(args[2], int) or args[2] < 1:
            raise ScenarioError(where, "linspace takes [start, stop, count] with count >= 1")
        if args[2] > MAX_RUNS:
            raise ScenarioError(where, f"linspace of {args[2]} values, more than {MAX_RUNS} runs")
        if not all(math.isfinite(a) for a in args[:2]):
            raise ScenarioError(where, "linspace takes finite start and stop")
        return Axis(key, "values", tuple(float(v) for v in np.linspace(*args[:2], args[2])))
    if kind in ("uniform", "normal"):
        if len(args) != 2 or not all(math.isfinite(a) for a in args):
            raise ScenarioError(where, f"{kind} takes two finite numbers")
        if kind == "uniform" and not args[0] < args[1]:
            raise ScenarioError(where, f"empty range: uniform needs low < high, got {args}")
        if kind == "normal" and args[1] < 0:
            raise ScenarioError(where, f"normal needs std >= 0, got {args[1]}")
        if mode != "random":
            raise ScenarioError(where, f'{kind} draws values, so it needs mode = "random"')
        return Axis(key, kind, (), float(args[0]), float(args[1]))
    raise ScenarioError(where, f"unknown kind {kind!r} (range, linspace, uniform, normal)")


def _runs(spec: _SweepFile, axes: tuple[Axis, ...]) -> list[dict[str, Any]]:
    if spec.mode == "grid":
        if spec.samples is not None:
            raise ScenarioError("samples", 'applies to mode = "random" only')
        count = math.prod(len(a.values) for a in axes)
        if count > MAX_RUNS:
            raise ScenarioError("vary", f"the grid has {count} runs, more than {MAX_RUNS}")
        keys = [a.key for a in axes]
        return [
            dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(a.values for a in axes))
        ]
    if spec.samples is None:
        raise ScenarioError("samples", 'required for mode = "random"')
    if spec.samples <= 0:
        raise ScenarioError("samples", f"must be > 0, got {spec.samples}")
    if spec.samples > MAX_RUNS:
        raise ScenarioError("samples", f"more than {MAX_RUNS} runs")
    rng = np.random.default_rng(spec.seed)
    columns = {a.key: a.draw(rng, spec.samples) for a in axes}
    return [{k: _plain(columns[k][r]) for k in columns} for r in range(spec.samples)]


def _plain(value: Any) -> Any:
    """Numpy scalars to Python numbers (for TOML-shaped data, JSON and CSV)."""
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def _check_values(sweep: Sweep) -> int:
    """Build the scenario of the first run, and of it with each probe value of each key.

    Returns the largest memory of one run's output and channel history among them.
    """
    cache: dict[Any, Any] = {}
    first = sweep.runs[0]
    largest = 0
    for axis in sweep.axes:
        for value in axis.probes():
            try:
                sc = build_scenario(
                    apply_values(sweep.base_data, {**first, axis.key: value}), cache=cache
                )
                largest = max(largest, _run_bytes(sc))
            except ScenarioError as exc:
                raise ScenarioError(
                    f"vary.{axis.key}",
                    f"value {json.dumps(value)} makes the scenario invalid: {exc}",
                ) from None
    try:
        largest = max(largest, _run_bytes(build_scenario(sweep.scenario_data(0), cache=cache)))
    except ScenarioError as exc:
        raise ScenarioError(
            "vary", f"run 0's values {json.dumps(sweep.runs[0])} make an invalid scenario: {exc}"
        ) from None
    return largest


def _run_bytes(sc: Scenario) -> int:
    """One run's output and channel memory (bytes)."""
    return sum(run_bytes(sc, estimated_output_bytes(sc)).values())
