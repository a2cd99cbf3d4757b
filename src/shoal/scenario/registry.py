"""The registries of vehicle and channel kinds: a new kind is one class and one line here.

A ``[vehicle]`` table's ``model`` and a ``[channel]`` table's ``kind`` name an entry; the
entry's options schema checks the rest of the table and its builder makes the value. The
integrators' registry is :data:`shoal.sim.integrators.INTEGRATORS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, create_model

from shoal.channels.delay import Delay, DelayOptions
from shoal.channels.edge_delay import EdgeDelay, EdgeDelayOptions
from shoal.channels.event_triggered import EventTriggered, EventTriggeredOptions
from shoal.channels.ideal import Ideal, IdealOptions
from shoal.channels.tdma import Tdma
from shoal.channels.tdma_options import TdmaOptions
from shoal.errors import ScenarioError
from shoal.vehicles import DoubleIntegrator, Vehicle
from shoal.vehicles.auv_scenario import AUVOptions, auv_from_scenario
from shoal.vehicles.base import BuildContext
from shoal.vehicles.double_integrator import DoubleIntegratorOptions
from shoal.vehicles.lagged_double_integrator import LaggedDoubleIntegrator, LaggedOptions
from shoal.vehicles.torpedo_scenario import TorpedoOptions, torpedo_from_scenario
from shoal.vehicles.unicycle import Unicycle, UnicycleOptions


@dataclass(frozen=True)
class Kind:
    """A registry entry: a kind's options schema and its builder.

    Attributes
    ----------
    options : type of pydantic.BaseModel
        The kind's options schema (its keys of the table).
    build : callable
        ``build(options, context)`` returns the value.
    """

    options: type[BaseModel]
    build: Callable[[dict[str, Any], BuildContext], Any]


#: Vehicle kinds by their ``vehicle.model`` name: a new kind is one file and one line here.
VEHICLES: dict[str, Kind] = {
    "double-integrator": Kind(DoubleIntegratorOptions, DoubleIntegrator.from_scenario),
    "auv3dof": Kind(AUVOptions, auv_from_scenario),
    "lagged-double-integrator": Kind(LaggedOptions, LaggedDoubleIntegrator.from_scenario),
    "torpedo": Kind(TorpedoOptions, torpedo_from_scenario),
    "unicycle": Kind(UnicycleOptions, Unicycle.from_scenario),
}
#: The kind of a ``[vehicle]`` table without a ``model`` key.
DEFAULT_VEHICLE = "double-integrator"

#: Channel kinds by their ``channel.kind`` name: a new kind is one file and one line here.
CHANNELS: dict[str, Kind] = {
    "ideal": Kind(IdealOptions, Ideal.from_scenario),
    "delay": Kind(DelayOptions, Delay.from_scenario),
    "edge-delay": Kind(EdgeDelayOptions, EdgeDelay.from_scenario),
    "tdma": Kind(TdmaOptions, Tdma.from_scenario),
    "event-triggered": Kind(EventTriggeredOptions, EventTriggered.from_scenario),
}


def _registered(
    registry: dict[str, Kind], table: dict[str, Any], section: str, key: str, default: str
) -> Kind:
    """The entry that ``table[key]`` names (``default`` when absent), else a ScenarioError."""
    name = table.get(key, default)
    if not isinstance(name, str) or name not in registry:
        raise ScenarioError(
            f"{section}.{key}", f"unknown {key} {name!r} (known: {', '.join(registry)})"
        )
    return registry[name]


def _build(
    registry: dict[str, Kind],
    table: dict[str, Any],
    section: str,
    key: str,
    default: str,
    context: BuildContext,
) -> Any:
    """Build a section's value by the kind its ``key`` names, from the rest of its table."""
    kind = _registered(registry, table, section, key, default)
    return kind.build({k: v for k, v in table.items() if k != key}, context)


def vehicle_kind(table: dict[str, Any]) -> Kind:
    """The registry entry a ``[vehicle]`` table names (the double integrator by default).

    Parameters
    ----------
    table : dict
        The ``[vehicle]`` table (may be empty).
    """
    return _registered(VEHICLES, table, "vehicle", "model", DEFAULT_VEHICLE)


def vehicle_table_model(table: dict[str, Any]) -> type[BaseModel]:
    """The schema of a whole ``[vehicle]`` table: ``model`` plus its kind's options.

    Parameters
    ----------
    table : dict
        The ``[vehicle]`` table (may be empty).
    """
    names = tuple(VEHICLES)
    return create_model(
        "VehicleTable",
        __base__=vehicle_kind(table).options,
        model=(Literal[names], DEFAULT_VEHICLE),  # type: ignore[valid-type]
    )


def channel_table_model(table: dict[str, Any]) -> type[BaseModel]:
    """The schema of a whole ``[channel]`` table: ``kind`` plus its kind's options.

    Parameters
    ----------
    table : dict
        The ``[channel]`` table (may be empty).
    """
    return create_model(
        "ChannelTable",
        __base__=_registered(CHANNELS, table, "channel", "kind", "ideal").options,
        kind=(Literal[tuple(CHANNELS)], "ideal"),  # type: ignore[valid-type]
    )


def build_vehicle(table: dict[str, Any], context: BuildContext) -> Vehicle:
    """The ``[vehicle]`` table's model, built by its kind (the double integrator by default).

    Parameters
    ----------
    table : dict
        The ``[vehicle]`` table (may be empty).
    context : BuildContext
        Fleet size, axes, duration and environment.
    """
    return _build(VEHICLES, table, "vehicle", "model", DEFAULT_VEHICLE, context)


def build_channel(table: dict[str, Any], context: BuildContext) -> Any:
    """The ``[channel]`` table's channel, built by its kind (ideal links by default).

    Parameters
    ----------
    table : dict
        The ``[channel]`` table (may be empty).
    context : BuildContext
        Fleet size, axes, duration and environment.
    """
    return _build(CHANNELS, table, "channel", "kind", "ideal", context)
