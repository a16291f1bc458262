"""Golden vectors from other V2X projects: decode every expected field, re-encode exactly."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from carma.environment.v2x import get_path

from .conftest import load_vectors

EXTRA_PATH = Path(__file__).parent / "data" / "extra_vectors.json"
# The shared golden vectors, plus public vectors the team checked by hand (data/extra_vectors.json).
VECTORS = load_vectors() + json.loads(EXTRA_PATH.read_text())
FIELD_CASES = [
    pytest.param(v["hex"], path, expected, id=f"{i}-{v['type']}-{path}")
    for i, v in enumerate(VECTORS)
    for path, expected in v["expected"].items()
]


@pytest.mark.parametrize("hex_text", [v["hex"] for v in VECTORS], ids=[f"{i}-{v['type']}" for i, v in enumerate(VECTORS)])
def test_vector_round_trips_to_identical_bytes(codec: Any, hex_text: str) -> None:
    data = bytes.fromhex(hex_text)
    assert codec.encode(codec.decode(data)) == data


@pytest.mark.parametrize(("hex_text", "path", "expected"), FIELD_CASES)
def test_vector_field_matches(codec: Any, hex_text: str, path: str, expected: Any) -> None:
    frame = codec.decode(bytes.fromhex(hex_text))
    assert get_path(frame, path) == expected
