"""The memory a simulation needs, counted before it runs, against what the process may use.

A run holds its output arrays, and a channel with memory holds more: a constant or
per-edge delay keeps the senders' errors at every step end (16 bytes per agent, axis and
step: the commands at the output times are formed from it after the run), a TDMA channel
keeps every packet it sent (16 bytes per edge and axis, and its delivery flag) and writes
per-edge outputs (the held errors, their age and the packet counts, 40 bytes per edge and
axis per output time). The process may use the memory available
(``MemAvailable`` of ``/proc/meminfo``) and, under a resource limit (``ulimit -v``), what
that limit leaves beside the address space already mapped. A run that would not fit is
refused with the figures and the key to change, not stopped by "out of memory" after its
work.
"""

from __future__ import annotations

import math
import resource
from pathlib import Path

from shoal.errors import ScenarioError
from shoal.scenario.load import Scenario

#: Of the memory the process may use, a run may take this share (numpy's temporaries,
#: the figures and the files written need the rest).
USABLE_SHARE = 0.7


def _meminfo_bytes(path: str, key: str) -> int | None:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def memory_allowed() -> int | None:
    """Bytes this process may still allocate: available memory, and the ``RLIMIT_AS`` room.

    None when neither is known (not Linux, no limit).
    """
    bounds = []
    available = _meminfo_bytes("/proc/meminfo", "MemAvailable")
    if available is not None:
        bounds.append(available)
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        mapped = _meminfo_bytes("/proc/self/status", "VmSize") or 0
        bounds.append(max(0, soft - mapped))
    return min(bounds) if bounds else None


def run_bytes(scenario: Scenario, output_bytes: int) -> dict[str, int]:
    """The run's memory by part: output, and the channel's history and per-edge outputs.

    Parameters
    ----------
    scenario : Scenario
        The scenario to be simulated.
    output_bytes : int
        The output arrays' bytes (:func:`shoal.mission.simulation.estimated_output_bytes`).
    """
    sim, channel = scenario.simulation, scenario.channel
    steps = math.ceil(sim.duration / sim.dt) + 1
    outputs = math.floor(sim.duration / sim.output_dt + 1e-9) + 1
    agents, axes = scenario.n_agents, scenario.dimension
    edges = int(scenario.topology.edges[0].size)
    parts = {"output": output_bytes}
    parts.update(channel.memory_parts(steps, sim.duration, agents, axes, edges, outputs))
    return parts


def check_run_memory(scenario: Scenario, output_bytes: int) -> None:
    """Refuse, before any work, a run whose memory would pass what the process may use.

    Parameters
    ----------
    scenario : Scenario
        The scenario to be simulated.
    output_bytes : int
        The output arrays' bytes.
    """
    allowed = memory_allowed()
    if allowed is None:
        return
    parts = run_bytes(scenario, output_bytes)
    needed = sum(parts.values())
    if needed <= USABLE_SHARE * allowed:
        return
    biggest = max(parts, key=parts.__getitem__)
    way_out = {
        "delay history": ("simulation.duration", "shorten duration, raise dt or use fewer agents"),
        "packet history": ("simulation.duration", "shorten duration or lengthen the slot"),
        "per-edge outputs": ("simulation.output_dt", "raise output_dt or shorten duration"),
        "output": ("simulation.output_dt", "raise output_dt or shorten duration"),
    }[biggest]
    detail = ", ".join(f"{name} {size / 2**30:.3g} GiB" for name, size in parts.items())
    raise ScenarioError(
        way_out[0],
        f"the run needs about {needed / 2**30:.3g} GiB ({detail}) and the process may use "
        f"{allowed / 2**30:.3g} GiB (of which a run takes {USABLE_SHARE:.0%}): {way_out[1]}",
    )
