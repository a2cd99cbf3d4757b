"""What happens to a packet on its way: losses (independent, bursty, by range) and quantisation.

Every draw is a counter-based hash of (seed, stream, run, edge, packet number), so a run's
losses depend only on its seed and its index in the batch, never on the batch's size or on
the order in which packets are processed: one run of a batch of 100 loses exactly the packets
it loses alone.

Loss models (per edge, per packet of the edge's sender):

- ``independent``: each packet is lost with probability p.
- ``gilbert-elliott``: each edge is in a good or a bad (burst) state, a two-state Markov
  chain stepped once per packet (good -> bad with probability ``burst_start``, bad -> good
  with ``burst_end``); a packet is lost with ``loss_outside_burst`` in the good state and
  ``loss_in_burst`` in the bad one. The mean burst lasts 1 / burst_end packets and the
  long-run loss rate is (b loss_in + s loss_out) / (s + b) with s = burst_end, b = burst_start.
- a range limit (``max_range``, m) on top of either: beyond it a packet never arrives;
  within it the success probability is 1 (``cutoff``), falls linearly to 0 at the maximum
  range (``linear``, as the simple acoustic model of MBARI's LRAUV Gazebo plugins does), or
  follows the sonar equation (``transmission-loss``): SNR = SL - TL(d) - NL with
  TL(d) = 10 k log10(d) + alpha(f) d / 1000 (k = ``spreading``: 1 cylindrical, 2 spherical,
  1.5 practical) and Thorp's absorption alpha(f) = 0.11 f^2/(1+f^2) + 44 f^2/(4100+f^2)
  + 2.75e-4 f^2 + 0.003 dB/km (f in kHz), and a logistic success curve
  1 / (1 + exp(-(SNR - snr_threshold) / snr_width)).

Quantisation (``quantize = true``): the packet carries every axis's position and velocity
in a fixed-point field of b bits each, b = floor(8 (packet_bytes - header_bytes) / (2 axes))
(the header carries the time stamp and the address), over +-``position_span`` (m) and
+-``velocity_span`` (m/s): the value sent is q round(v / q), q = 2 span / 2^b, clipped to the
span.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np


class LossKind(StrEnum):
    """Which packets are lost, apart from range: none, independently, or in bursts."""

    NONE = "none"
    INDEPENDENT = "independent"
    GILBERT_ELLIOTT = "gilbert-elliott"


class RangeCurve(StrEnum):
    """How the chance of a packet falls with range (module docstring)."""

    CUTOFF = "cutoff"
    LINEAR = "linear"
    TRANSMISSION_LOSS = "transmission-loss"


#: Hash streams, one per kind of draw.
STREAM_BURST, STREAM_LOSS, STREAM_RANGE = 1, 2, 3

_MASK = np.uint64(0xFFFFFFFFFFFFFFFF)


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser (Steele, Lea and Flood 2014), on uint64 arrays."""
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def uniform(seed: int, stream: int, run: np.ndarray, edge: np.ndarray, packet: int) -> np.ndarray:
    """Uniform draws in [0, 1), one per broadcast (run, edge) pair, from a counter hash.

    Parameters
    ----------
    seed : int
        The channel's seed (``channel.seed``).
    stream : int
        Which kind of draw (:data:`STREAM_LOSS`, ...).
    run : numpy.ndarray
        Run indices in the batch, broadcastable against ``edge``.
    edge : numpy.ndarray
        Edge indices.
    packet : int
        The sender's packet number (its broadcasts so far).
    """
    golden = np.uint64(0x9E3779B97F4A7C15)
    with np.errstate(over="ignore"):
        z = _mix(np.uint64(seed) * golden + np.uint64(stream))
        z = _mix(z ^ (np.asarray(run, dtype=np.uint64) * golden))
        z = _mix(z ^ (np.asarray(edge, dtype=np.uint64) * golden + np.uint64(packet)))
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def thorp_absorption(frequency_khz: float) -> float:
    """Thorp's absorption coefficient (dB/km) at ``frequency_khz``.

    Parameters
    ----------
    frequency_khz : float
        The carrier frequency (kHz).
    """
    f2 = frequency_khz**2
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003


@dataclass(frozen=True)
class RangeModel:
    """Success probability by distance (module docstring).

    Attributes
    ----------
    max_range : float
        Beyond it (m) nothing arrives.
    model : RangeCurve
        ``cutoff``, ``linear`` or ``transmission-loss``.
    source_level, noise_level : float
        SL (dB re 1 uPa at 1 m) and NL in the band (dB re 1 uPa), for ``transmission-loss``.
    frequency : float
        Carrier frequency (kHz).
    spreading : float
        The spreading exponent k.
    snr_threshold, snr_width : float
        The SNR (dB) of a 50 % success, and the logistic curve's width (dB).
    """

    max_range: float
    model: RangeCurve = RangeCurve.CUTOFF
    source_level: float = 185.0
    noise_level: float = 90.0
    frequency: float = 25.0
    spreading: float = 1.5
    snr_threshold: float = 10.0
    snr_width: float = 2.0

    def success(self, distance: np.ndarray) -> np.ndarray:
        """The probability that a packet sent over ``distance`` (m) arrives.

        Parameters
        ----------
        distance : numpy.ndarray
            Sender-receiver distances (m).
        """
        d = np.asarray(distance, dtype=float)
        inside = d <= self.max_range
        if self.model == RangeCurve.CUTOFF:
            return inside.astype(float)
        if self.model == RangeCurve.LINEAR:
            return np.where(inside, 1.0 - d / self.max_range, 0.0)
        tl = (
            10.0 * self.spreading * np.log10(np.maximum(d, 1.0))
            + thorp_absorption(self.frequency) * d / 1000.0
        )
        snr = self.source_level - tl - self.noise_level
        curve = 0.5 * (1.0 + np.tanh(0.5 * (snr - self.snr_threshold) / self.snr_width))
        return np.where(inside, curve, 0.0)


@dataclass(frozen=True)
class LossModel:
    """Which packets are lost (module docstring).

    Attributes
    ----------
    kind : LossKind
        ``none``, ``independent`` or ``gilbert-elliott``.
    probability : float
        p of ``independent``.
    burst_start, burst_end : float
        Gilbert-Elliott's good -> bad and bad -> good probabilities per packet.
    loss_in_burst, loss_outside_burst : float
        Loss probabilities in the bad and the good state.
    seed : int
        The seed of every draw.
    range_model : RangeModel or None
        A range limit on top (None: no limit).
    """

    kind: LossKind = LossKind.NONE
    probability: float = 0.0
    burst_start: float = 0.0
    burst_end: float = 1.0
    loss_in_burst: float = 1.0
    loss_outside_burst: float = 0.0
    seed: int = 0
    range_model: RangeModel | None = None

    @property
    def lossless(self) -> bool:
        """Whether every packet arrives."""
        return self.kind == LossKind.NONE and self.range_model is None

    @property
    def mean_loss(self) -> float:
        """The long-run fraction of packets lost by the loss model (range aside)."""
        if self.kind == LossKind.INDEPENDENT:
            return self.probability
        if self.kind == LossKind.GILBERT_ELLIOTT:
            s, b = self.burst_end, self.burst_start
            if s + b == 0.0:
                return self.loss_outside_burst
            return (b * self.loss_in_burst + s * self.loss_outside_burst) / (s + b)
        return 0.0

    def received(
        self,
        run: np.ndarray,
        edges: np.ndarray,
        packet: int,
        burst: np.ndarray | None,
        distance: np.ndarray | None,
    ) -> np.ndarray:
        """Which of a broadcast's edges get the packet; steps the burst states in place.

        Parameters
        ----------
        run : numpy.ndarray
            Run indices, (runs, 1) (or () for a single run).
        edges : numpy.ndarray
            The sender's edges, (E_j,).
        packet : int
            The sender's packet number.
        burst : numpy.ndarray or None
            Gilbert-Elliott states of every (run, edge) of the graph, True in a burst
            (None for other models).
        distance : numpy.ndarray or None
            Sender-receiver distances (runs, E_j) (m), for a range limit.

        Returns
        -------
        numpy.ndarray
            Boolean (runs, E_j) (or (E_j,)).
        """
        shape = np.broadcast_shapes(np.shape(run), edges.shape)
        draw = uniform(self.seed, STREAM_LOSS, run, edges, packet)
        if self.kind == LossKind.INDEPENDENT:
            got = draw >= self.probability
        elif self.kind == LossKind.GILBERT_ELLIOTT:
            assert burst is not None
            step = uniform(self.seed, STREAM_BURST, run, edges, packet)
            was = burst[..., edges]
            now = np.where(was, step >= self.burst_end, step < self.burst_start)
            burst[..., edges] = now
            got = draw >= np.where(now, self.loss_in_burst, self.loss_outside_burst)
        else:
            got = np.ones(shape, dtype=bool)
        if self.range_model is not None and distance is not None:
            chance = self.range_model.success(distance)
            got = got & (uniform(self.seed, STREAM_RANGE, run, edges, packet) < chance)
        return np.broadcast_to(got, shape)


#: Fields wider than this many bits are as fine as a double's mantissa: the quantum is
#: computed from this many (2^-51 of the span), so a huge packet never overflows 2^bits.
EXACT_FIELD_BITS = 52


@dataclass(frozen=True)
class Quantizer:
    """Fixed-point fields of a packet (module docstring).

    Attributes
    ----------
    bits : int
        Bits per value.
    position_span, velocity_span : float
        The fields cover +-span (m, m/s).
    """

    bits: int
    position_span: float
    velocity_span: float

    @classmethod
    def for_packet(
        cls,
        packet_bytes: int,
        header_bytes: int,
        n_axes: int,
        position_span: float,
        velocity_span: float,
    ) -> Quantizer:
        """The quantiser that fits position and velocity of ``n_axes`` axes in the payload.

        Parameters
        ----------
        packet_bytes, header_bytes : int
            The packet's size and the part not carrying the state.
        n_axes : int
            Axes of the formation.
        position_span, velocity_span : float
            The fields' spans (m, m/s).
        """
        bits = 8 * (packet_bytes - header_bytes) // (2 * n_axes)
        return cls(int(bits), position_span, velocity_span)

    def step(self, span: float) -> float:
        """The quantum q = 2 span / 2^bits of a field.

        Parameters
        ----------
        span : float
            The field's span.
        """
        return 2.0 * span / math.ldexp(1.0, min(self.bits, EXACT_FIELD_BITS))

    def apply(self, value: np.ndarray, span: float) -> np.ndarray:
        """``value`` as the receiver reads it: rounded to the quantum, clipped to the span.

        Parameters
        ----------
        value : numpy.ndarray
            What the sender measured.
        span : float
            The field's span.
        """
        q = self.step(span)
        with np.errstate(over="ignore"):  # a value far past a tiny span is clipped to it
            return np.clip(q * np.round(np.asarray(value) / q), -span, span)
