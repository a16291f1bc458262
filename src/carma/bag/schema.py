"""``ros2msg`` schema text for MCAP: a type's full ``.msg`` text with its dependencies.

The layout is rosbag2's and Foxglove's: the top-level type's definition, then for every
message type it uses (depth first, each once) a line of 80 ``=``, a line
``MSG: <package>/<Type>`` and that type's definition.  Types defined in this repository
(``carma/msgs/<package>/msg/*.msg``) are written as their files are, comments included,
so a recording documents its own fields and units; standard types (``std_msgs``,
``builtin_interfaces``, ...) come from rosbags' ROS 2 type store.
"""

from __future__ import annotations

from functools import cache
from importlib import resources

from carma import msgs

__all__ = ["SEPARATOR", "ros2msg_schema"]

SEPARATOR = "=" * 80


def _source_text(typename: str) -> str | None:
    """The shipped ``.msg`` file's text for ``pkg/msg/Name``, or None for a type we do not ship."""
    package, kind, short = typename.split("/")
    try:
        entry = resources.files(msgs.__name__) / package / kind / f"{short}.msg"
        if entry.is_file():
            return entry.read_text(encoding="utf-8")
    except (FileNotFoundError, ModuleNotFoundError, NotADirectoryError):
        return None
    return None


def _full_name(short: str) -> str:
    package, _, name = short.partition("/")
    return f"{package}/msg/{name}"


@cache
def ros2msg_schema(typename: str) -> str:
    """The schema text of ``typename`` (``pkg/msg/Name``) as MCAP ``ros2msg`` schemas carry it."""
    full = msgs.get_type(typename).__msgtype__
    generated = msgs.definition_text(full)
    sections = generated.split(SEPARATOR + "\n")
    out = [(_source_text(full) or sections[0]).rstrip("\n") + "\n"]
    for section in sections[1:]:
        header, _, body = section.partition("\n")
        if not header.startswith("MSG: "):
            raise msgs.MessageError(f"{full}: unexpected schema section header {header!r}")
        dep = header[5:].strip()
        text = _source_text(_full_name(dep)) or body
        out.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}\n")
    return "".join(out)
