"""The ``[channel]`` table of ``kind = "tdma"``: its schema and what it builds.

Slots (``slot``, or ``packet_bytes`` / ``bit_rate`` plus ``guard``), ``order``,
``information``, ``hold``; losses (``loss``, ``loss_probability``, ``burst_start``,
``burst_end``, ``loss_in_burst``, ``loss_outside_burst``, ``max_range``, ``range_model`` and
the sonar-equation keys); quantisation (``quantize``, ``header_bytes``, ``position_span``,
``velocity_span``); ``seed``. :mod:`shoal.channels.packet_loss` says what each means.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from shoal.channels.packet_loss import LossKind, LossModel, Quantizer, RangeCurve, RangeModel
from shoal.errors import ScenarioError
from shoal.limits import MAX_DURATION
from shoal.options import STRICT, validated

#: A probability: finite, in [0, 1].
PROBABILITY = Field(default=None, ge=0.0, le=1.0, allow_inf_nan=False)
#: Keys of the sonar equation (``range_model = "transmission-loss"`` only).
SONAR_KEYS = (
    "source_level",
    "noise_level",
    "frequency",
    "spreading",
    "snr_threshold",
    "snr_width",
)


class TdmaOptions(BaseModel):
    """``[channel]`` with ``kind = "tdma"``."""

    model_config = STRICT
    slot: float | None = Field(default=None, gt=0, le=MAX_DURATION, allow_inf_nan=False)
    packet_bytes: int | None = Field(default=None, gt=0, le=1_000_000)
    bit_rate: float | None = Field(default=None, gt=0, le=1e9, allow_inf_nan=False)
    guard: float = Field(default=0.0, ge=0, le=MAX_DURATION, allow_inf_nan=False)
    order: list[int] | None = None
    information: Literal["messages", "relative"] = "messages"
    hold: Literal["zero-order", "first-order"] = "zero-order"
    loss: Literal["none", "independent", "gilbert-elliott"] = "none"
    loss_probability: float | None = PROBABILITY
    burst_start: float | None = PROBABILITY
    burst_end: float | None = PROBABILITY
    loss_in_burst: float | None = PROBABILITY
    loss_outside_burst: float | None = PROBABILITY
    max_range: float | None = Field(default=None, gt=0, le=1e7, allow_inf_nan=False)
    range_model: Literal["cutoff", "linear", "transmission-loss"] | None = None
    source_level: float = Field(default=185.0, ge=0, le=300, allow_inf_nan=False)
    noise_level: float = Field(default=90.0, ge=0, le=300, allow_inf_nan=False)
    frequency: float = Field(default=25.0, gt=0, le=1000, allow_inf_nan=False)
    spreading: float = Field(default=1.5, ge=0.5, le=3.0, allow_inf_nan=False)
    snr_threshold: float = Field(default=10.0, ge=-100, le=100, allow_inf_nan=False)
    snr_width: float = Field(default=2.0, gt=0, le=100, allow_inf_nan=False)
    quantize: bool = False
    header_bytes: int = Field(default=4, ge=0, le=1_000_000)
    position_span: float | None = Field(default=None, ge=1e-3, le=1e9, allow_inf_nan=False)
    velocity_span: float | None = Field(default=None, ge=1e-6, le=1e6, allow_inf_nan=False)
    seed: int = Field(default=0, ge=0, le=2**63 - 1)


def slot_length(spec: TdmaOptions) -> float:
    """The slot (s): given, or the packet's time on air at the bit rate, plus the guard.

    Parameters
    ----------
    spec : TdmaOptions
        The validated table.
    """
    if spec.slot is not None:
        if spec.bit_rate is not None:
            raise ScenarioError("channel.slot", "give slot or packet_bytes and bit_rate, not both")
        if spec.packet_bytes is not None and not spec.quantize:
            raise ScenarioError(
                "channel.packet_bytes",
                "with slot given it only sizes the quantised fields (quantize = true); "
                "to size the slot, give bit_rate instead of slot",
            )
        return spec.slot + spec.guard
    if spec.packet_bytes is not None and spec.bit_rate is not None:
        slot = 8.0 * spec.packet_bytes / spec.bit_rate + spec.guard
        if not slot <= MAX_DURATION:
            raise ScenarioError(
                "channel.bit_rate",
                f"{spec.bit_rate:.4g} bit/s gives a {slot:.4g} s slot for {spec.packet_bytes} "
                f"bytes, longer than any run ({MAX_DURATION:.4g} s): raise bit_rate",
            )
        return slot
    raise ScenarioError(
        "channel.slot", "required (or packet_bytes and bit_rate, from which it follows)"
    )


def _refuse_unused(spec: TdmaOptions, keys: tuple[str, ...], why: str) -> None:
    """A key given that does not apply is an error naming it."""
    for key in keys:
        if key in spec.model_fields_set:
            raise ScenarioError(f"channel.{key}", f"does not apply: {why}")


def loss_model(spec: TdmaOptions) -> LossModel:
    """The losses the table asks for (none by default).

    Parameters
    ----------
    spec : TdmaOptions
        The validated table.
    """
    burst_keys = ("burst_start", "burst_end", "loss_in_burst", "loss_outside_burst")
    if spec.loss != LossKind.INDEPENDENT:
        _refuse_unused(spec, ("loss_probability",), f'loss = "{spec.loss}"')
    if spec.loss != LossKind.GILBERT_ELLIOTT:
        _refuse_unused(spec, burst_keys, f'loss = "{spec.loss}"')
    if spec.max_range is None:
        _refuse_unused(spec, ("range_model",), "no max_range")
    if spec.range_model != RangeCurve.TRANSMISSION_LOSS:
        _refuse_unused(spec, SONAR_KEYS, 'only with range_model = "transmission-loss"')
    fields: dict[str, Any] = {"kind": LossKind(spec.loss), "seed": spec.seed}
    if spec.loss == LossKind.INDEPENDENT:
        if spec.loss_probability is None:
            raise ScenarioError("channel.loss_probability", 'required with loss = "independent"')
        fields["probability"] = spec.loss_probability
    elif spec.loss == LossKind.GILBERT_ELLIOTT:
        for key in ("burst_start", "burst_end"):
            if getattr(spec, key) is None:
                raise ScenarioError(f"channel.{key}", 'required with loss = "gilbert-elliott"')
        fields.update(
            burst_start=spec.burst_start,
            burst_end=spec.burst_end,
            loss_in_burst=1.0 if spec.loss_in_burst is None else spec.loss_in_burst,
            loss_outside_burst=(
                0.0 if spec.loss_outside_burst is None else spec.loss_outside_burst
            ),
        )
    if spec.max_range is not None:
        fields["range_model"] = RangeModel(
            spec.max_range,
            RangeCurve(spec.range_model or RangeCurve.CUTOFF),
            *(getattr(spec, key) for key in SONAR_KEYS),
        )
    return LossModel(**fields)


def quantizer(spec: TdmaOptions, n_axes: int) -> Quantizer | None:
    """The packet's fixed-point fields, when ``quantize = true``.

    Parameters
    ----------
    spec : TdmaOptions
        The validated table.
    n_axes : int
        Axes of the formation.
    """
    if not spec.quantize:
        _refuse_unused(spec, ("header_bytes", "position_span", "velocity_span"), "quantize = false")
        return None
    for key in ("packet_bytes", "position_span", "velocity_span"):
        if getattr(spec, key) is None:
            raise ScenarioError(f"channel.{key}", "required with quantize = true")
    assert spec.packet_bytes is not None
    assert spec.position_span is not None and spec.velocity_span is not None
    q = Quantizer.for_packet(
        spec.packet_bytes, spec.header_bytes, n_axes, spec.position_span, spec.velocity_span
    )
    if q.bits < 1:
        raise ScenarioError(
            "channel.packet_bytes",
            f"{spec.packet_bytes} bytes less a {spec.header_bytes}-byte header leave no bit "
            f"for {2 * n_axes} values",
        )
    return q


def validated_tdma(options: dict, context: Any) -> tuple[TdmaOptions, float, tuple[int, ...]]:
    """The validated table, its slot (s) and its 0-based order.

    Parameters
    ----------
    options : dict
        The ``[channel]`` table without its ``kind`` key.
    context : BuildContext
        Fleet size, axes and duration.
    """
    spec = validated(TdmaOptions, options, "channel")
    slot = slot_length(spec)
    n = context.n_agents
    order = list(range(1, n + 1)) if spec.order is None else spec.order
    if sorted(order) != list(range(1, n + 1)):
        raise ScenarioError(
            "channel.order",
            f"must be a permutation of 1..{n} (each vehicle one slot), got {order}",
        )
    return spec, slot, tuple(k - 1 for k in order)
