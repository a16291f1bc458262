"""Dotted field paths into the JSON form of a frame.

A path is relative to the frame's ``value`` (``coreData.secMark``,
``intersections[0].states[0].signalGroup``); ``messageId`` names the frame's id;
``len(PATH)`` is the length of a list; a path steps straight over an open-type carrier
(``partII-Value``, ``regExtValue``) into its decoded content, so
``partII[0].pathHistory.crumbData[0].latOffset`` works.  ``has_partII`` is true when a
BSM carries part II content.
"""

from __future__ import annotations

import re
from typing import Any

from carma.environment.v2x.errors import CodecError

_CARRIERS = ("partII-Value", "regExtValue")
_STEP = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def split_path(path: str) -> list[str | int]:
    """``a.b[2].c`` -> ``["a", "b", 2, "c"]``."""
    steps: list[str | int] = []
    pos = 0
    while pos < len(path):
        if path[pos] == ".":
            pos += 1
            continue
        match = _STEP.match(path, pos)
        if match is None:
            raise CodecError(f"malformed path {path!r} at character {pos}")
        steps.append(match.group(1) if match.group(1) is not None else int(match.group(2)))
        pos = match.end()
    return steps


def get_path(frame: dict[str, Any], path: str) -> Any:
    """The value at ``path`` in a decoded frame (see the module docstring)."""
    if path == "messageId":
        return frame["messageId"]
    if path == "has_partII":
        value = frame.get("value")
        return isinstance(value, dict) and "partII" in value
    if path.startswith("len(") and path.endswith(")"):
        return len(get_path(frame, path[4:-1]))
    node: Any = frame["value"]
    walked: list[str] = ["value"]
    for step in split_path(path):
        if isinstance(step, int):
            if not isinstance(node, list) or step >= len(node):
                raise CodecError(f"no element [{step}]", walked)
            node = node[step]
            walked.append(f"[{step}]")
            continue
        while isinstance(node, dict) and step not in node:
            carrier = next((c for c in _CARRIERS if isinstance(node.get(c), dict)), None)
            if carrier is None:
                break
            node = node[carrier]
            walked.append(carrier)
        if not isinstance(node, dict) or step not in node:
            raise CodecError(f"no field {step!r}", walked)
        node = node[step]
        walked.append(step)
    return node
