"""Sea currents: an earth-fixed current, constant or with a seeded Gauss-Markov speed.

Also the ``[environment]`` section of a scenario that describes it. The current acts on a hull (the 3-DOF AUV's relative velocity nu_r = nu - nu_c); a vehicle
kind that has no hull refuses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, Field

from shoal.errors import ScenarioError
from shoal.limits import MAX_STATE
from shoal.options import SEED, STRICT


@dataclass(frozen=True)
class GaussMarkov:
    """First-order Gauss-Markov current speed V' + mu V = w, clipped to [low, high].

    Realised once on a grid of ``step`` seconds (seeded) and interpolated linearly, so the
    speed is continuous and its rate piecewise constant (Fossen 2011, ch. 8).

    Attributes
    ----------
    mu : float
        Inverse time constant (1/s).
    sigma : float
        Standard deviation of the driving white noise.
    seed : int
        Its generator's seed.
    low, high : float
        The speed's clip range (m/s).
    step : float
        The realisation's grid (s).
    """

    mu: float
    sigma: float
    seed: int
    low: float = 0.0
    high: float = 1.0
    step: float = 0.5


@dataclass(frozen=True, eq=False)
class Current:
    """An earth-fixed current of speed V_c (m/s) towards ``direction`` (radians from north).

    Parameters
    ----------
    speed : float
        The (initial) speed.
    direction : float
        beta_c, radians from north (x) towards east (y).
    gauss_markov : GaussMarkov, optional
        Makes the speed a seeded random process.
    horizon : float
        Seconds to realise the random process over.
    """

    speed: float
    direction: float
    gauss_markov: GaussMarkov | None = None
    horizon: float = 60.0
    _grid: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        gm = self.gauss_markov
        if gm is None:
            return
        n = int(np.ceil(self.horizon / gm.step)) + 2
        rng = np.random.default_rng(gm.seed)
        speeds = np.empty(n)
        speeds[0] = self.speed
        noise = rng.normal(size=n - 1) * gm.sigma * np.sqrt(gm.step)
        for k in range(n - 1):
            speeds[k + 1] = np.clip(
                speeds[k] - gm.mu * speeds[k] * gm.step + noise[k], gm.low, gm.high
            )
        object.__setattr__(self, "_grid", (np.arange(n) * gm.step, speeds))

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        """Earth-frame current velocity [V_cx, V_cy] at ``t``, shaped (..., 2).

        Parameters
        ----------
        t : float or numpy.ndarray
            Time or times (s).
        """
        speed = self.speed_at(t)
        return np.stack([speed * np.cos(self.direction), speed * np.sin(self.direction)], axis=-1)

    def speed_at(self, t: float | np.ndarray) -> np.ndarray:
        """The current speed V_c(t) (m/s).

        Parameters
        ----------
        t : float or numpy.ndarray
            Time or times (s).
        """
        if self._grid is None:
            return np.full(np.shape(t), self.speed, dtype=float)
        return np.interp(t, *self._grid)

    def acceleration(self, t: float | np.ndarray) -> np.ndarray:
        """d/dt of the earth-frame current velocity (piecewise constant for Gauss-Markov).

        Parameters
        ----------
        t : float or numpy.ndarray
            Time or times (s).
        """
        if self._grid is None:
            return np.zeros((*np.shape(t), 2))
        grid, speeds = self._grid
        k = np.clip(np.searchsorted(grid, t, side="right") - 1, 0, grid.size - 2)
        rate = (speeds[k + 1] - speeds[k]) / (grid[k + 1] - grid[k])
        return np.stack([rate * np.cos(self.direction), rate * np.sin(self.direction)], axis=-1)


class GaussMarkovSpec(BaseModel):
    """``environment.current.gauss_markov``."""

    model_config = STRICT
    mu: float = Field(ge=0, allow_inf_nan=False)
    sigma: float = Field(ge=0, allow_inf_nan=False)
    seed: int = SEED
    min: float = Field(default=0.0, ge=0, allow_inf_nan=False)
    max: float = Field(default=1.0, gt=0, allow_inf_nan=False)


class CurrentSpec(BaseModel):
    """``environment.current``: speed (m/s) and direction (degrees from north)."""

    model_config = STRICT
    speed: float = Field(ge=0, le=MAX_STATE, allow_inf_nan=False)
    direction: float = Field(ge=-1e6, le=1e6, allow_inf_nan=False)
    gauss_markov: GaussMarkovSpec | None = None


class EnvironmentSpec(BaseModel):
    """``[environment]``."""

    model_config = STRICT
    current: CurrentSpec | None = None
    current_feedforward: bool = False


def current_from(spec: EnvironmentSpec, duration: float) -> Current | None:
    """The scenario's current (None for still water), realised over ``duration`` seconds.

    Parameters
    ----------
    spec : EnvironmentSpec
        The validated ``[environment]`` table.
    duration : float
        The run's duration (s): the Gauss-Markov speed is realised over it.

    Raises
    ------
    ScenarioError
        For inconsistent Gauss-Markov bounds, or feed-forward without a current.
    """
    if spec.current is None:
        if spec.current_feedforward:
            raise ScenarioError("environment.current_feedforward", "needs environment.current")
        return None
    c = spec.current
    gm = None
    if c.gauss_markov is not None:
        g = c.gauss_markov
        if g.max <= g.min:
            raise ScenarioError(
                "environment.current.gauss_markov.max", f"must exceed min ({g.min}), got {g.max}"
            )
        if not g.min <= c.speed <= g.max:
            raise ScenarioError(
                "environment.current.speed",
                f"must lie in [min, max] = [{g.min}, {g.max}], got {c.speed}",
            )
        gm = GaussMarkov(g.mu, g.sigma, g.seed, g.min, g.max)
    return Current(c.speed, math.radians(c.direction), gm, horizon=duration)
