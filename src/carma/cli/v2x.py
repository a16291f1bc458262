"""``carma v2x decode|encode``: J2735 UPER frames <-> the JSON form.

    carma v2x decode 001425...            # one JSON object per frame
    carma v2x decode - < frames.hex       # hex frames, one a line
    carma v2x encode frame.json           # uppercase hex, one line per frame
    carma v2x decode - | carma v2x encode -   # gives the input back

``--asn PATH`` (or ``CARMA_J2735_ASN``) names the user's own SAE J2735 ASN.1 file(s) for
message types outside the bundled subset.  A frame that fails prints one line
``error: [line N: ]<field path>: <reason> (at bit B)`` and the command exits 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, Iterable, Iterator, TextIO

from carma.environment.v2x import ENV_ASN, CodecError, EncodeError, J2735Codec, V2xError


def register(sub: Any) -> None:
    """Add the ``v2x`` verb to the ``carma`` parser."""
    parser = sub.add_parser("v2x", help="decode and encode SAE J2735 UPER frames (JSON form)")
    verbs = parser.add_subparsers(dest="v2x_verb", metavar="ACTION", required=True)
    dec = verbs.add_parser("decode", help="hex frames -> one JSON object per frame")
    dec.add_argument("frames", nargs="+", metavar="HEX", help="hex frame(s), or - to read hex lines from stdin")
    dec.add_argument("--pretty", action="store_true", help="indent the JSON")
    _add_asn(dec)
    dec.set_defaults(func=run_decode)
    enc = verbs.add_parser("encode", help="JSON frame(s) -> uppercase hex, one line per frame")
    enc.add_argument("source", metavar="FILE", help="JSON file (an object, an array or JSON lines), or -")
    _add_asn(enc)
    enc.set_defaults(func=run_encode)


def _add_asn(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--asn",
        action="append",
        metavar="PATH",
        help=f"your SAE J2735 ASN.1 file for other message types (default ${ENV_ASN})",
    )


def _codec(args: argparse.Namespace) -> J2735Codec:
    if args.asn:
        return J2735Codec(args.asn)
    return J2735Codec.from_environment(os.environ)


def _hex_inputs(frames: list[str], stdin: TextIO) -> Iterator[tuple[int | None, str]]:
    for item in frames:
        if item == "-":
            for number, line in enumerate(stdin, start=1):
                text = line.strip()
                if text and not text.startswith("#"):
                    yield number, text
        else:
            yield None, item


def run_decode(args: argparse.Namespace, stdin: TextIO | None = None, stdout: TextIO | None = None) -> int:
    """Print one JSON object per frame; exit 2 if any frame fails (each failure one line)."""
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    codec = _codec(args)
    failures = _each(
        ((n, lambda text=text: codec.decode_hex(text)) for n, text in _hex_inputs(args.frames, stdin)),
        lambda frame: json.dumps(frame, indent=2 if args.pretty else None),
        stdout,
    )
    return 2 if failures else 0


def run_encode(args: argparse.Namespace, stdin: TextIO | None = None, stdout: TextIO | None = None) -> int:
    """Print each JSON frame as uppercase hex; exit 2 if any frame fails."""
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    if args.source == "-":
        text = stdin.read()
    else:
        try:
            with open(args.source, encoding="utf-8") as handle:
                text = handle.read()
        except OSError as exc:
            raise V2xError(f"cannot read {args.source}: {exc.strerror}") from exc
    codec = _codec(args)
    failures = _each(
        ((n, lambda frame=frame: _encode_one(codec, frame)) for n, frame in _json_frames(text)),
        lambda hex_text: hex_text,
        stdout,
    )
    return 2 if failures else 0


#: Deeper JSON than this is no J2735 frame (the deepest bundled message nests about 20 levels).
MAX_JSON_DEPTH = 64


def _loads(text: str) -> Any:
    """``json.loads`` that reports too-deep nesting as a one-line error, not a RecursionError."""
    try:
        value = json.loads(text)
    except RecursionError:
        return _BadJson(f"JSON is nested more than {MAX_JSON_DEPTH} levels deep")
    if _depth_exceeds(value, MAX_JSON_DEPTH):
        return _BadJson(f"JSON is nested more than {MAX_JSON_DEPTH} levels deep")
    return value


def _depth_exceeds(value: Any, limit: int) -> bool:
    """True if ``value`` nests lists/objects deeper than ``limit`` (iterative: no recursion)."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (list, dict)):
            if depth > limit:
                return True
            stack.extend((child, depth + 1) for child in (item.values() if isinstance(item, dict) else item))
    return False


def _json_frames(text: str) -> Iterator[tuple[int | None, Any]]:
    """The text as one JSON value (an array gives one frame per item) or as JSON lines."""
    try:
        whole = _loads(text)
    except json.JSONDecodeError:
        yield from _json_lines(text)
        return
    if isinstance(whole, _BadJson) and "\n" in text.strip():
        yield from _json_lines(text)  # several lines: judge each on its own
    elif isinstance(whole, list):
        for i, frame in enumerate(whole):
            yield i + 1, frame
    else:
        yield None, whole


def _json_lines(text: str) -> Iterator[tuple[int, Any]]:
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            yield number, _loads(line)
        except json.JSONDecodeError as exc:
            yield number, _BadJson(f"not JSON: {exc.msg} at column {exc.colno}")


def _encode_one(codec: J2735Codec, frame: Any) -> str:
    if isinstance(frame, _BadJson):
        raise EncodeError(frame.reason)
    return codec.encode_hex(frame)


class _BadJson:
    def __init__(self, reason: str) -> None:
        self.reason = reason


def _each(jobs: Iterable[tuple[int | None, Any]], render: Any, stdout: TextIO) -> int:
    failures = 0
    for number, job in jobs:
        where = f"line {number}: " if number is not None else ""
        try:
            result = job()
        except CodecError as exc:
            failures += 1
            print(f"error: {where}{exc}", file=sys.stderr)
            continue
        print(render(result), file=stdout)
    return failures
