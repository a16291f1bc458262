"""Shared fixtures of the V2X tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from carma.environment.v2x import J2735Codec

# shared/ sits beside the repository (CI) or at /work/shared (developer machines).
_CANDIDATES = [
    Path(__file__).resolve().parents[3] / "shared" / "interop" / "j2735_vectors.json",
    Path("/work/shared/interop/j2735_vectors.json"),
]


def load_vectors() -> list[dict[str, Any]]:
    """The shared golden vectors (empty when the shared folder is absent)."""
    for path in _CANDIDATES:
        if path.is_file():
            return json.loads(path.read_text())
    return []


@pytest.fixture(scope="session")
def codec() -> J2735Codec:
    return J2735Codec()
