"""Round trips of generated valid messages of every supported type, and fuzzing."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from carma.environment.v2x import DecodeError, J2735Codec, MESSAGE_TYPES

from .conftest import load_vectors
from .strategies import value_strategy

CODEC = J2735Codec()
TYPES = sorted(MESSAGE_TYPES.items())
PART_II = ["VehicleSafetyExtensions", "SpecialVehicleExtensions", "SupplementalVehicleExtensions"]


@pytest.mark.parametrize(("message_id", "type_name"), TYPES, ids=[name for _, name in TYPES])
def test_generated_frames_round_trip(message_id: int, type_name: str) -> None:
    strategy = value_strategy(CODEC.schema, CODEC.schema.node(type_name))

    @settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
    @given(strategy)
    def check(value: Any) -> None:
        frame = {"messageId": message_id, "value": value}
        data = CODEC.encode(frame)
        assert CODEC.decode(data) == frame
        assert CODEC.encode(CODEC.decode(data)) == data

    check()


@pytest.mark.parametrize("type_name", PART_II)
def test_generated_part_ii_content_round_trips(type_name: str) -> None:
    strategy = value_strategy(CODEC.schema, CODEC.schema.node(type_name))

    @settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
    @given(strategy)
    def check(value: Any) -> None:
        data = CODEC.encode_type(type_name, value)
        assert CODEC.decode_type(type_name, data) == value

    check()


def _seed_frames() -> list[bytes]:
    frames = [bytes.fromhex(v["hex"]) for v in load_vectors()]
    return frames or [bytes.fromhex("001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0")]


def _mutations(rng: np.random.Generator, seeds: list[bytes], count: int) -> list[bytes]:
    out: list[bytes] = []
    for i in range(count):
        base = bytearray(seeds[i % len(seeds)])
        kind = i % 5
        if kind == 0:  # truncation
            out.append(bytes(base[: int(rng.integers(0, len(base)))]))
        elif kind == 1:  # bit flips
            for _ in range(int(rng.integers(1, 4))):
                pos = int(rng.integers(0, len(base) * 8))
                base[pos // 8] ^= 0x80 >> (pos % 8)
            out.append(bytes(base))
        elif kind == 2:  # wrong open-type length
            if len(base) > 3:
                base[2] = int(rng.integers(0, 256))
            out.append(bytes(base))
        elif kind == 3:  # random bytes behind a plausible header
            tail = rng.bytes(int(rng.integers(0, 60)))
            out.append(bytes(base[:3]) + tail)
        else:  # pure noise
            out.append(rng.bytes(int(rng.integers(0, 80))))
    return out


def test_fuzzed_frames_raise_only_decode_error() -> None:
    rng = np.random.default_rng(2735)
    frames = _mutations(rng, _seed_frames(), 10_000)
    decoded = failed = 0
    for data in frames:
        try:
            frame = CODEC.decode(data)
        except DecodeError:
            failed += 1
            continue
        decoded += 1
        CODEC.encode(frame)  # what decodes must re-encode without error
    assert decoded + failed == 10_000
    assert failed > 1000


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.binary(max_size=64))
def test_random_bytes_raise_only_decode_error(data: bytes) -> None:
    try:
        CODEC.decode(data)
    except DecodeError:
        pass
