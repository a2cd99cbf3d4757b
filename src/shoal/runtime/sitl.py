"""``shoal sitl``: the fleet as processes, one :class:`Agent` per vehicle, and a sea.

The sea (this process) integrates the hulls with the engine and carries the frames under
the scenario's channel (:mod:`shoal.runtime.sea`); each vehicle is a process of its own
over UDP on 127.0.0.1 (:mod:`shoal.runtime.udp`) that knows the scenario, its number, the
fleet's key and nothing else. In lockstep the simulated clock waits for every answer;
with ``realtime`` it keeps to the wall clock. A ``--kill K@T`` ends vehicle K's process at
T: the sea stops carrying its frames and, from T on, masks its samples as a ``lose`` event
does; the others leave it out of their sums when it falls silent. The fleet's key is drawn
afresh for every run.
"""

from __future__ import annotations

import dataclasses
import math
import re
import secrets
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from shoal.channels.tdma import Tdma
from shoal.errors import ArgumentError, ScenarioError
from shoal.graph.events import check_events, topology_links
from shoal.mission.design_result import Design
from shoal.mission.simulation import simulate
from shoal.runtime.agent_safety import runtime_filter
from shoal.runtime.fleet_rules import check_runtime_scenario
from shoal.runtime.sea import SeaFleet
from shoal.runtime.udp import UdpFleet
from shoal.scenario.load import Scenario
from shoal.sim.protocol import EdgeList, formation_control

#: Most vehicles (each a process) a SITL run starts.
MAX_VEHICLES = 64
#: Most garbage datagrams per simulated second per port.
MAX_FUZZ_RATE = 1000.0
#: Frames carry time in milliseconds: ticks and slots must fall on whole ones.
TIME_QUANTUM = 1e-3


def parse_kill(text: str) -> tuple[int, float]:
    """``K@T`` as (vehicle K, from 1; time T, s).

    Parameters
    ----------
    text : str
    """
    match = re.fullmatch(r"\s*(\d+)\s*@\s*([0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*", text)
    if match is None:
        raise ArgumentError(f"--kill {text!r}: expected VEHICLE@TIME, such as 3@20")
    return int(match.group(1)), float(match.group(2))


def check_sitl(
    scenario: Scenario, kills: list[tuple[int, float]], fuzz: float, realtime: float | None
) -> Scenario:
    """Refuse what a SITL run cannot be, up front; the scenario with its kills as events.

    Parameters
    ----------
    scenario : Scenario
    kills : list of (int, float)
        (vehicle from 1, time) of each ``--kill``.
    fuzz : float
        Garbage datagrams per simulated second to every port.
    realtime : float or None
        Simulated seconds per wall second.
    """
    check_runtime_scenario(scenario)
    period = scenario.controller_period
    if period is None:
        raise ScenarioError("controller.period", "sitl runs sampled controllers: give a period")
    times = {"controller.period": period}
    if isinstance(scenario.channel, Tdma):
        times["channel.slot"] = scenario.channel.slot
    for where, value in times.items():
        if abs(value / TIME_QUANTUM - round(value / TIME_QUANTUM)) > 1e-6:
            raise ScenarioError(
                where,
                f"{value:g} s is not a whole number of milliseconds "
                "(frames carry their time in ms)",
            )
    if scenario.n_agents > MAX_VEHICLES:
        raise ScenarioError(
            "topology",
            f"{scenario.n_agents} vehicles, more than the {MAX_VEHICLES} processes sitl starts",
        )
    if not (math.isfinite(fuzz) and 0.0 <= fuzz <= MAX_FUZZ_RATE):
        raise ArgumentError(f"--fuzz {fuzz:g}: expected 0 to {MAX_FUZZ_RATE:g} per second")
    if realtime is not None and not (math.isfinite(realtime) and realtime > 0):
        raise ArgumentError(f"--realtime {realtime:g}: expected a positive factor")
    if scenario.safety is not None and kills:
        raise ArgumentError(
            "--kill with a [safety] filter: the others would keep the lost vehicle's last frame "
            "as if it were still there (simulate refuses [[events]] with sensing = messages too)"
        )
    if not kills:  # the file's own events and switching, which every vehicle follows
        return scenario
    if scenario.events.events or scenario.events.start_cut:
        raise ArgumentError(
            "--kill with the file's own [[events]] or [switching]: give the loss as a lose "
            "event in the file instead"
        )
    rows = [(t, "lose", k, "keep-slots") for k, t in kills]
    events = check_events(
        rows,
        topology_links(scenario.topology),
        scenario.n_agents,
        scenario.simulation.duration,
        "--kill",
    )
    return dataclasses.replace(scenario, events=events)


def run_sitl(
    source: str,
    scenario: Scenario,
    certificate: Design,
    kills: list[tuple[int, float]],
    fuzz: float = 0.0,
    realtime: float | None = None,
    silence: float | None = None,
) -> tuple[xr.Dataset, dict[str, Any]]:
    """Run the fleet as processes; the result Dataset and the run's ``sitl`` record.

    Parameters
    ----------
    source : str
        The scenario as each vehicle's process loads it (a file path or a packaged name).
    scenario : Scenario
        The scenario :func:`check_sitl` returned (kills as events).
    certificate : Design
        Its design.
    kills : list of (int, float)
        As :func:`check_sitl`.
    fuzz, realtime : float
        As :func:`check_sitl`.
    silence : float, optional
        The agents' silence (s; their default when None).
    """
    if certificate.safety is not None:  # refused here, not in every vehicle's process
        runtime_filter(scenario, certificate.safety.safety, 0)
    _warm_protocol(scenario.dimension)
    path = Path(source)
    source = str(path.resolve()) if path.is_file() else source
    with UdpFleet(source, scenario.n_agents, secrets.token_bytes(16), silence, fuzz) as fleet:
        sea = SeaFleet(scenario, fleet, {k - 1: t for k, t in kills}, realtime)
        ds = simulate(scenario, certificate=certificate, remote=sea)
    # a killed vehicle's count is the one its last answer gave
    refused_by_vehicles = sum(
        fleet.farewell.get(i, sea.refused.get(i, 0)) for i in range(scenario.n_agents)
    )
    record = {
        "vehicles": scenario.n_agents,
        "transport": "udp 127.0.0.1, one process per vehicle",
        "clock": "lockstep" if realtime is None else f"{realtime:g} x the wall clock",
        "frames_sent": sea.frames_sent,
        "frames_delivered": sea.frames_delivered,
        "kills": [{"vehicle": k, "time": t} for k, t in kills],
        "fuzz": {
            "rate": fuzz,
            "sent": fleet.fuzz_sent,
            "refused_by_vehicles": refused_by_vehicles,
            "refused_by_sea": fleet.refused,
        },
        "latest_behind_wall_clock_s": sea.late,
    }
    return ds, record


def _warm_protocol(n_axes: int) -> None:
    """Compile (or load) the protocol kernel here before the vehicles' processes start.

    They then read one finished cache instead of all compiling into it at once.
    """
    from shoal.graph.topology import Topology

    edges = EdgeList.from_topology(Topology.from_adjacency([[0.0, 0.0], [1.0, 0.0]]))
    zero = np.zeros((2, n_axes))
    formation_control(zero, zero, None, None, edges, np.zeros(2), np.zeros(2), zero)
