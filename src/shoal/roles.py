"""Roles of a vehicle's dataset variables: how metrics, plots and the sweep find them.

A vehicle model declares its extra dataset variables (``extra_outputs``: name -> (dims,
values, attributes)); a variable that metrics or plots should use carries a ``role``
attribute, and the actuator effort carries ``channels``, its channel labels with units
(``"surge (N), sway (N), yaw (N m)"``). Nothing downstream knows a variable's name.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: The heading angle (rad), (time, agent): hulls are drawn along it.
HEADING = "heading"
#: The effort the actuators apply, (time, agent, channel).
ACTUATOR = "actuator"
#: 1 where an actuator channel is at its limit, (time, agent, channel).
SATURATION = "actuator_saturation"
#: The velocity conjugate to the actuator effort (effort . velocity is power).
ACTUATOR_VELOCITY = "actuator_velocity"
#: The sea current's earth-frame velocity (time, axis): figures draw it as an arrow.
CURRENT = "current"


def in_dataset(ds: Any, role: str) -> str | None:
    """The name of the Dataset variable with ``role``, or None.

    Parameters
    ----------
    ds : xarray.Dataset
        A result.
    role : str
        One of the roles of this module.
    """
    for name, variable in ds.data_vars.items():
        if variable.attrs.get("role") == role:
            return str(name)
    return None


def in_outputs(outputs: Mapping[str, tuple], role: str) -> str | None:
    """The name of the declared output (name -> (dims, values, attributes)) with ``role``.

    Parameters
    ----------
    outputs : mapping
        A vehicle's extra outputs: name -> (dims, values, attributes).
    role : str
        One of the roles of this module.
    """
    for name, (_, _, attrs) in outputs.items():
        if attrs.get("role") == role:
            return name
    return None


def channel_labels(attrs: Mapping[str, Any], count: int) -> list[str]:
    """The channel labels of an actuator variable ("surge (N)", ...), numbered if absent.

    Parameters
    ----------
    attrs : mapping
        The variable's attributes.
    count : int
        Its number of channels.
    """
    labels = [p.strip() for p in str(attrs.get("channels", "")).split(",") if p.strip()]
    return labels if len(labels) == count else [f"channel {k + 1}" for k in range(count)]


def channel_name(label: str) -> str:
    """A channel label without its units: "surge (N)" -> "surge".

    Parameters
    ----------
    label : str
        A channel label such as ``surge (N)``.
    """
    return label.split(" (")[0].strip()
