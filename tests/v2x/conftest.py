"""Shared fixtures of the V2X tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from carma.environment.v2x import J2735Codec

VECTORS_PATH = Path("/work/shared/interop/j2735_vectors.json")


def load_vectors() -> list[dict[str, Any]]:
    """The shared golden vectors (empty when the shared folder is absent)."""
    if not VECTORS_PATH.is_file():
        return []
    return json.loads(VECTORS_PATH.read_text())


@pytest.fixture(scope="session")
def codec() -> J2735Codec:
    return J2735Codec()
