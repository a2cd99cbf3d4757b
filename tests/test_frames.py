"""Frames for acoustic modems: size, the one codec, corruption, forgery and replay refused."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shoal
from shoal.channels.packet_loss import Quantizer
from shoal.runtime import Frame, FrameGuard
from shoal.runtime.frames import FIELD_BITS, POSITION_SPAN, VELOCITY_SPAN, crc16

KEY = b"fleet key of the survey"


def frame(k=3, t=12.345):
    return Frame(k, t, (1234.5678, -98.7654321), (1.25, -0.3333333))


def test_a_planar_frame_fits_one_micro_modem_rate_zero_frame():
    assert len(frame().encode()) == 24
    assert len(frame().encode(KEY)) == 32  # the Micro-Modem's rate-0 frame
    assert len(Frame(1, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)).encode(KEY)) == 40


def test_crc_is_the_ccitt_false_check_value():
    assert crc16(b"123456789") == 0x29B1  # the standard check value of CRC-16/CCITT-FALSE


@pytest.mark.parametrize("key", [None, KEY])
def test_decoding_gives_the_tdma_quantiser_to_the_bit(key):
    # the simulation's codec and the frame's are one: decode(encode(v)) is Quantizer.apply
    rng = np.random.default_rng(1)
    codec = Quantizer(FIELD_BITS, POSITION_SPAN, VELOCITY_SPAN)
    for _ in range(500):
        p = rng.normal(0, 3e4, 2) * rng.choice([1e-6, 1.0, 10.0])  # some past the span
        v = rng.normal(0, 30, 2) * rng.choice([1e-6, 1.0, 10.0])
        t = round(float(rng.uniform(0, 1e6)), 3)
        got = Frame.decode(Frame(7, t, tuple(p), tuple(v)).encode(key), key)
        assert got.vehicle == 7 and got.time == t
        assert np.array_equal(got.position, codec.apply(p, POSITION_SPAN))
        assert np.array_equal(got.velocity, codec.apply(v, VELOCITY_SPAN))
    assert codec.step(POSITION_SPAN) < 1e-4 and codec.step(VELOCITY_SPAN) < 1e-7


@pytest.mark.parametrize("key", [None, KEY])
def test_every_single_and_double_bit_flip_is_rejected(key):
    data = frame().encode(key)
    bits = 8 * len(data)
    for i in range(bits):
        flipped = bytearray(data)
        flipped[i // 8] ^= 1 << (i % 8)
        with pytest.raises(shoal.FrameError):
            Frame.decode(bytes(flipped), key)
    rng = np.random.default_rng(2)
    for _ in range(2000):  # two bits
        i, j = rng.choice(bits, 2, replace=False)
        flipped = bytearray(data)
        flipped[i // 8] ^= 1 << (i % 8)
        flipped[j // 8] ^= 1 << (j % 8)
        with pytest.raises(shoal.FrameError):
            Frame.decode(bytes(flipped), key)


def test_random_bytes_are_rejected_with_frame_error_only():
    # a third of them with a signed planar head and the right size, so that they reach the
    # CRC and the tag (a random string passes the CRC once in 65536, the tag once in 2^64)
    rng = np.random.default_rng(3)
    for k in range(10_000):
        size = (32, 24, int(rng.integers(0, 65)))[k % 3]
        data = bytearray(rng.integers(0, 256, size, dtype=np.uint8).tobytes())
        if k % 3 == 0:
            data[0] = 0x16  # version 1, signed, two axes
        with pytest.raises(shoal.FrameError):
            Frame.decode(bytes(data), KEY if k % 3 == 0 or k % 2 else None)


def test_a_frame_from_outside_the_fleet_is_rejected():
    signed = frame().encode(KEY)
    with pytest.raises(shoal.FrameError, match="tag mismatch"):
        Frame.decode(signed, b"another fleet")
    with pytest.raises(shoal.FrameError, match="no key"):
        Frame.decode(signed)
    with pytest.raises(shoal.FrameError, match="not signed"):
        Frame.decode(frame().encode(), KEY)
    # a forger who recomputes the CRC still lacks the tag
    body = bytearray(signed[:-2])
    body[7] ^= 0x01
    forged = bytes(body) + crc16(bytes(body)).to_bytes(2, "big")
    with pytest.raises(shoal.FrameError, match="tag mismatch"):
        Frame.decode(forged, KEY)


def test_a_replayed_or_older_frame_is_rejected():
    guard = FrameGuard(KEY)
    first = frame(t=10.0).encode(KEY)
    assert guard.accept(first).time == 10.0
    with pytest.raises(shoal.FrameError, match="a replay"):
        guard.accept(first)
    with pytest.raises(shoal.FrameError, match="a replay"):
        guard.accept(frame(t=9.5).encode(KEY))
    assert guard.accept(frame(t=10.5).encode(KEY)).time == 10.5
    assert guard.accept(frame(k=4, t=10.0).encode(KEY)).vehicle == 4  # another sender's own clock
    assert guard.rejected == 2


@pytest.mark.parametrize(
    ("bad", "what"),
    [
        (Frame(0, 1.0, (0.0, 0.0), (0.0, 0.0)), "vehicle 0"),
        (Frame(256, 1.0, (0.0, 0.0), (0.0, 0.0)), "vehicle 256"),
        (Frame(1, -1.0, (0.0, 0.0), (0.0, 0.0)), "outside"),
        (Frame(1, 1.0, (float("nan"), 0.0), (0.0, 0.0)), "not finite"),
        (Frame(1, 1.0, (0.0, 0.0), (0.0,)), "1 velocity"),
    ],
)
def test_a_frame_that_cannot_be_sent_is_refused(bad, what):
    with pytest.raises(shoal.FrameError, match=what):
        bad.encode()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=80), st.sampled_from([None, KEY]))
def test_decode_of_any_bytes_returns_a_frame_or_raises_frame_error(data, key):
    try:
        got = Frame.decode(data, key)
    except shoal.FrameError:
        return
    assert isinstance(got, Frame)  # only a well-formed frame of this fleet gets here


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 255), st.integers(0, 2**32 - 1), st.lists(finite, min_size=4, max_size=4))
def test_any_sendable_frame_comes_back_as_quantised(vehicle, millis, values):
    sent = Frame(vehicle, millis / 1000.0, tuple(values[:2]), tuple(values[2:]))
    got = Frame.decode(sent.encode(KEY), KEY)
    codec = Quantizer(FIELD_BITS, POSITION_SPAN, VELOCITY_SPAN)
    assert (got.vehicle, got.time) == (vehicle, millis / 1000.0)
    assert np.array_equal(got.position, codec.apply(np.array(values[:2]), POSITION_SPAN))
    assert np.array_equal(got.velocity, codec.apply(np.array(values[2:]), VELOCITY_SPAN))


@pytest.mark.parametrize("bits", [8, 24, 31])
def test_a_channels_coarser_codec_decodes_to_its_own_quantiser(bits):
    # a frame standing for a TDMA packet carries the channel's fields: decode gives the
    # channel's Quantizer.apply to the bit, clipping at +-span included
    rng = np.random.default_rng(bits)
    codec = Quantizer(bits, 300.0, 8.0)
    for _ in range(300):
        p = rng.normal(0, 200, 2) * rng.choice([1e-3, 1.0, 3.0])
        v = rng.normal(0, 5, 2) * rng.choice([1e-3, 1.0, 3.0])
        got = Frame.decode(Frame(2, 1.5, tuple(p), tuple(v)).encode(KEY, codec), KEY, codec)
        assert np.array_equal(got.position, codec.apply(p, 300.0))
        assert np.array_equal(got.velocity, codec.apply(v, 8.0))


def test_a_code_past_a_coarse_codecs_span_and_fields_too_wide_are_refused():
    wide = Frame(2, 1.5, (299.0, 0.0), (0.0, 0.0)).encode(None)  # default 31-bit codes
    with pytest.raises(shoal.FrameError, match="past its span"):
        Frame.decode(wide, None, Quantizer(8, 1e5, 100.0))  # a code of 2^30 is past 2^7
    with pytest.raises(shoal.FrameError, match="1 to 31"):
        frame().encode(None, Quantizer(48, 1e5, 100.0))


def test_the_crc_is_the_bitwise_ccitt_false_register():
    # the library's crc_hqx against the shift register written out, on random strings
    def register(data):
        crc = 0xFFFF
        for byte in data:
            crc ^= byte << 8
            for _ in range(8):
                crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        return crc

    rng = np.random.default_rng(5)
    for size in (0, 1, 22, 30, 64):
        data = rng.integers(0, 256, size).astype(np.uint8).tobytes()
        assert crc16(data) == register(data)
