"""UPER bit I/O: the bit writer and reader, length determinants and whole-number primitives.

Part of :mod:`carma.environment.v2x.uper` (X.691 unaligned PER).
"""

from __future__ import annotations

from typing import Any, Callable

from carma.environment.v2x.errors import DecodeError, EncodeError

Encoder = Callable[["BitWriter", Any], None]
Decoder = Callable[["BitReader"], Any]


class BitWriter:
    """Accumulates bits MSB first in one Python integer."""

    __slots__ = ("acc", "nbits")

    def __init__(self) -> None:
        self.acc = 0
        self.nbits = 0

    def write(self, value: int, nbits: int) -> None:
        """Append the low ``nbits`` bits of ``value`` (caller guarantees the range)."""
        self.acc = (self.acc << nbits) | value
        self.nbits += nbits

    def write_bytes(self, data: bytes) -> None:
        """Append whole octets (not aligned: UPER never aligns)."""
        if data:
            n = len(data) * 8
            self.acc = (self.acc << n) | int.from_bytes(data, "big")
            self.nbits += n

    def to_bytes(self) -> bytes:
        """The bits padded with zeros to a whole number of octets (at least one)."""
        pad = (-self.nbits) % 8
        total = self.nbits + pad
        if total == 0:
            return b"\x00"
        return (self.acc << pad).to_bytes(total // 8, "big")


class BitReader:
    """Reads bits MSB first from ``data``; ``base`` is the offset of ``data`` in the frame."""

    __slots__ = ("big", "total", "pos", "base")

    def __init__(self, data: bytes, base: int = 0) -> None:
        self.big = int.from_bytes(data, "big")
        self.total = len(data) * 8
        self.pos = 0
        self.base = base

    def read(self, nbits: int) -> int:
        """Read ``nbits`` bits as an unsigned integer."""
        end = self.pos + nbits
        if end > self.total:
            raise DecodeError(
                f"frame ends after {self.total} bits, {nbits} more needed", self.base + self.pos
            )
        self.pos = end
        return (self.big >> (self.total - end)) & ((1 << nbits) - 1)

    def read_bytes(self, count: int) -> bytes:
        """Read ``count`` whole octets."""
        if count == 0:
            return b""
        return self.read(count * 8).to_bytes(count, "big")

    def offset(self) -> int:
        """The current absolute bit offset in the frame."""
        return self.base + self.pos


# ------------------------------------------------------------------ primitive helpers


def _bits_for(span: int) -> int:
    """Bits needed for a constrained whole number with ``span`` = ub - lb."""
    return span.bit_length()


def write_length(w: BitWriter, n: int) -> None:
    """Unconstrained length determinant (X.691 11.9.3.5..8, no fragmentation)."""
    if n < 128:
        w.write(n, 8)
    elif n < 16384:
        w.write(0x8000 | n, 16)
    else:
        raise EncodeError(f"length {n} needs fragmentation, which is not supported")


def read_length(r: BitReader) -> int:
    """Read an unconstrained length determinant."""
    first = r.read(8)
    if first < 128:
        return first
    if first < 192:
        return ((first & 0x3F) << 8) | r.read(8)
    raise DecodeError("fragmented length determinant is not supported", r.offset() - 8)


def write_small(w: BitWriter, n: int) -> None:
    """Normally small non-negative whole number (X.691 11.6)."""
    if n < 64:
        w.write(n, 7)
    else:
        w.write(1, 1)
        octets = max(1, (n.bit_length() + 7) // 8)
        write_length(w, octets)
        w.write(n, octets * 8)


def read_small(r: BitReader) -> int:
    """Read a normally small non-negative whole number."""
    if r.read(1) == 0:
        return r.read(6)
    octets = read_length(r)
    return r.read(octets * 8)


def _write_unconstrained_int(w: BitWriter, value: int) -> None:
    octets = max(1, (value.bit_length() + 8) // 8) if value >= 0 else max(1, ((~value).bit_length() + 8) // 8)
    write_length(w, octets)
    w.write(value & ((1 << (octets * 8)) - 1), octets * 8)


def _read_unconstrained_int(r: BitReader) -> int:
    octets = read_length(r)
    if octets == 0:
        raise DecodeError("integer with zero octets", r.offset())
    raw = r.read(octets * 8)
    if raw >> (octets * 8 - 1):
        raw -= 1 << (octets * 8)
    return raw


def _write_semi_int(w: BitWriter, offset_value: int) -> None:
    octets = max(1, (offset_value.bit_length() + 7) // 8)
    write_length(w, octets)
    w.write(offset_value, octets * 8)


def _read_semi_int(r: BitReader) -> int:
    octets = read_length(r)
    if octets == 0:
        raise DecodeError("integer with zero octets", r.offset())
    return r.read(octets * 8)
