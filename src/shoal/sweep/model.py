"""The values a parsed sweep is made of: its axes, the sweep, and a run's scenario.

:mod:`shoal.sweep.spec` builds them from SWEEP.toml and :mod:`shoal.sweep.checks` reads
them; they live here so that neither imports the other.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal._version import __version__

#: At most this many distinct values of one key are each checked by building a scenario.
MAX_PROBES = 200


@dataclass(frozen=True)
class Axis:
    """How one dotted key varies: ``kind`` is "values", "uniform" or "normal".

    ``values`` is a tuple, or a ``range`` (never materialised: ``range = [0, 10**12]`` in
    random mode draws from it).

    Attributes
    ----------
    key : str
        The dotted scenario key.
    kind : str
        ``values``, ``uniform`` or ``normal``.
    values : sequence
        The listed values (kind ``values``).
    low, high : float
        The bounds (uniform) or the mean and standard deviation (normal).
    """

    key: str
    kind: str
    values: Sequence[Any] = ()
    low: float = 0.0
    high: float = 0.0

    def probes(self) -> list[Any]:
        """Values whose whole scenario is built before any work.

        Every listed value up to :data:`MAX_PROBES`; beyond that both ends and values spread
        evenly over the list (every value is also checked against its field's type and
        bounds, see :func:`~shoal.sweep.checks.check_each_value`).
        """
        if self.kind == "values":
            if len(self.values) <= MAX_PROBES:
                return list(self.values)
            picks = np.unique(np.linspace(0, len(self.values) - 1, MAX_PROBES).astype(int))
            return [self.values[int(k)] for k in picks]
        if self.kind == "uniform":
            return [self.low, self.high]
        return [self.low]  # normal: the mean

    def draw(self, rng: np.random.Generator, count: int) -> list[Any]:
        """``count`` random values.

        Parameters
        ----------
        rng : numpy.random.Generator
            The sweep's seeded generator.
        count : int
            How many values.
        """
        if self.kind == "values":
            picks = rng.integers(0, len(self.values), size=count)
            return [self.values[k] for k in picks]
        if self.kind == "uniform":
            return [float(v) for v in rng.uniform(self.low, self.high, size=count)]
        return [float(v) for v in rng.normal(self.low, self.high, size=count)]


@dataclass(frozen=True)
class Sweep:
    """A checked sweep: the base scenario, the axes and every run's values.

    Attributes
    ----------
    base : str
        As written in the file.
    base_data : dict
        The base scenario's parsed TOML.
    base_text : str
    mode : str
    samples : int or None
    seed : int
    chunk_size : int or None
    axes : tuple of Axis
    runs : list of dict
        Run k's values, dotted key to value.
    source : str
        The sweep file's text.
    run_bytes : int
        The largest memory (bytes) of one run's output and channel history among the
        scenarios checked before the sweep (run 0, and it with each probe value): what
        bounds a chunk's batch.
    """

    base: str
    base_data: dict[str, Any]
    base_text: str
    mode: str
    samples: int | None
    seed: int
    chunk_size: int | None
    axes: tuple[Axis, ...]
    runs: list[dict[str, Any]]
    source: str
    run_bytes: int = 0

    @property
    def keys(self) -> list[str]:
        """The varied dotted keys, in file order."""
        return [a.key for a in self.axes]

    @property
    def fingerprint(self) -> str:
        """Identifies the sweep (its file, its base scenario and the shoal version)."""
        digest = hashlib.sha256()
        for part in (self.source, self.base_text, __version__):
            digest.update(part.encode("utf-8"))
            digest.update(b"\0")
        return digest.hexdigest()[:16]

    def scenario_data(self, run: int) -> dict[str, Any]:
        """Run ``run``'s scenario as parsed TOML.

        Parameters
        ----------
        run : int
            The run's index, 0-based.
        """
        return apply_values(self.base_data, self.runs[run])


def apply_values(base: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """The base scenario's TOML with each dotted key set to its value (base untouched).

    Only the tables on each key's path are copied; the others are the base's own, shared
    (nothing that reads a scenario's data changes it).

    Parameters
    ----------
    base : dict
        The base scenario as parsed TOML.
    values : dict
        Dotted key -> value.
    """
    data = dict(base)
    for key, value in values.items():
        parts = key.split(".")
        node = data
        for part in parts[:-1]:  # the tables on the key's path copied, the rest shared
            child = node.get(part)
            child = dict(child) if isinstance(child, dict) else {}
            node[part] = child
            node = child
        if parts[0] == "initial" and len(parts) > 1:
            section = data["initial"]
            if parts[1] == "random":
                section.pop("position", None)
                section.pop("velocity", None)
            elif parts[1] in ("position", "velocity"):
                section.pop("random", None)
        node[parts[-1]] = copy.deepcopy(value)
    return data


# ---------------------------------------------------------------------------- checks
