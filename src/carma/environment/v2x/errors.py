"""Errors of the V2X message package.

Every codec failure names the dotted field path (ASN.1 field names, list indices in
brackets) and, on decode, the bit offset in the frame where it was detected.
"""

from __future__ import annotations

from carma.core.errors import CarmaError


class V2xError(CarmaError):
    """Base of the V2X package's errors."""

    exit_code = 2


class SchemaError(V2xError):
    """An ASN.1 schema could not be loaded or uses a construct the codec does not support."""


class CodecError(V2xError):
    """A value could not be encoded or a frame could not be decoded.

    ``path`` is the list of field names and ``[index]`` steps from the top of the value
    to the failing field; ``reason`` says what is wrong.
    """

    def __init__(self, reason: str, path: list[str] | None = None) -> None:
        self.reason = reason
        self.path: list[str] = list(path or [])
        super().__init__(reason)

    def path_text(self) -> str:
        """The dotted path, e.g. ``value.coreData.speed`` or ``value.partII[0]``."""
        out = ""
        for step in self.path:
            if step.startswith("["):
                out += step
            else:
                out += ("." if out else "") + step
        return out or "<top>"

    def __str__(self) -> str:  # noqa: D105 - message format is the contract
        return f"{self.path_text()}: {self.reason}"


class DecodeError(CodecError):
    """A frame could not be decoded; ``bit_offset`` is where in the input it failed."""

    def __init__(self, reason: str, bit_offset: int = 0, path: list[str] | None = None) -> None:
        self.bit_offset = bit_offset
        super().__init__(reason, path)

    def __str__(self) -> str:  # noqa: D105
        return f"{self.path_text()}: {self.reason} (at bit {self.bit_offset})"


class EncodeError(CodecError):
    """A value breaks a constraint of its type or does not match the schema."""


class ConversionError(V2xError):
    """A raw J2735 value could not be converted to the internal SI form, or back."""
