"""Seeded random streams: one root seed, an independent named sub-stream per component.

Streams are derived from the root seed and a stable hash of the component's name (not
from the order in which components ask), so adding a vehicle or a radio link does not
change the noise any other component sees.
"""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["RngStreams"]


class RngStreams:
    """Factory of named, reproducible :class:`numpy.random.Generator` sub-streams.

    ``RngStreams(seed).stream("flow/0")`` always returns a generator in the same state for
    the same seed and name; different names give statistically independent streams
    (``SeedSequence`` spawn keys).
    """

    def __init__(self, seed: int) -> None:
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self._seed = int(seed)
        self._streams: dict[str, np.random.Generator] = {}

    @property
    def seed(self) -> int:
        return self._seed

    def stream(self, name: str) -> np.random.Generator:
        """The generator for ``name`` (created on first use, then the same object)."""
        gen = self._streams.get(name)
        if gen is None:
            key = zlib.crc32(name.encode("utf-8"))
            seq = np.random.SeedSequence(entropy=self._seed, spawn_key=(key,))
            gen = np.random.Generator(np.random.PCG64(seq))
            self._streams[name] = gen
        return gen
