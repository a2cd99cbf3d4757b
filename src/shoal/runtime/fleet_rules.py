"""What the runtime runs, and the settings a fleet of agents shares (docs/runtime.md).

The links it hears its neighbours over (frames held to the next), how long a neighbour may
be silent, and the frames' codec sized to the mission.
"""

from __future__ import annotations

import math

import numpy as np

from shoal.certify.links import Hold, Information
from shoal.channels.ideal import Ideal
from shoal.channels.packet_loss import Quantizer
from shoal.channels.tdma import Tdma
from shoal.errors import ScenarioError
from shoal.runtime.frames import FIELD_BITS, VELOCITY_SPAN
from shoal.scenario.load import Scenario

#: Most output-time samples of the formation read to size the frames' position span.
SPAN_SAMPLES = 10_000


def check_runtime_scenario(scenario: Scenario) -> None:
    """Refuse what the runtime does not run: links other than frames held to the next.

    Parameters
    ----------
    scenario : Scenario
    """
    channel = scenario.channel
    frames = isinstance(channel, Ideal) or (
        isinstance(channel, Tdma)
        and channel.information == Information.MESSAGES
        and channel.hold == Hold.ZERO_ORDER
    )
    if not frames:
        raise ScenarioError(
            "channel",
            f"the runtime hears its neighbours by frames, held to the next: ideal links or "
            f"tdma messages with a zero-order hold, not {channel.describe()}",
        )


def default_silence(scenario: Scenario) -> float:
    """How long a neighbour may be silent before it leaves the sum (s).

    Over ideal links every neighbour's frame comes at every tick: half a period (a tick
    without one drops it, as a ``lose`` event does there). Over TDMA a neighbour is heard
    once a round at best and losses are part of the design: never.

    Parameters
    ----------
    scenario : Scenario
    """
    period = scenario.controller_period
    if isinstance(scenario.channel, Ideal) and period is not None:
        return 0.5 * period
    return math.inf


def fleet_codec(scenario: Scenario) -> Quantizer:
    """The frames' fields for this fleet: the TDMA channel's own, or 31 bits sized to it.

    With ``quantize = true`` a frame stands for the channel's packet: its bits (at most 31)
    and spans, so the runtime reads what the simulated receivers read. Otherwise 31 bits
    over a position span sized to the mission, the power of two at least four times the
    farthest the formation goes plus the largest initial error (at least 1 m), and 100 m/s.

    Parameters
    ----------
    scenario : Scenario
    """
    channel = scenario.channel
    if isinstance(channel, Tdma) and channel.quantizer is not None:
        if channel.quantizer.bits > FIELD_BITS:
            raise ScenarioError(
                "channel.packet_bytes",
                f"{channel.quantizer.bits}-bit fields; a frame carries at most {FIELD_BITS}",
            )
        return channel.quantizer
    sim = scenario.simulation
    samples = min(SPAN_SAMPLES, int(sim.duration / sim.output_dt) + 1)
    m = scenario.formation.evaluate(np.linspace(0.0, sim.duration, samples))
    reach = float(np.max(np.abs(m.position)))
    start = scenario.formation.evaluate(0.0)
    reach += float(np.max(np.abs(scenario.initial_position - start.position))) + 1.0
    return Quantizer(FIELD_BITS, math.ldexp(1.0, math.ceil(math.log2(4.0 * reach))), VELOCITY_SPAN)


__all__ = ["SPAN_SAMPLES", "check_runtime_scenario", "default_silence", "fleet_codec"]
