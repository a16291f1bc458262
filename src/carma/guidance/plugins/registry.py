"""Finding plug-ins: the built-in table merged with the ``carma.guidance_plugins`` entry points.

Like python-can's interface table, a name maps to ``"module:Class"`` and the module
is imported only when the plug-in is loaded, so one broken plug-in breaks only
itself.  An installed distribution advertises a plug-in with::

    [project.entry-points."carma.guidance_plugins"]
    MyPlugin = "my_package.my_module:MyPlugin"

and appears after guidance restarts.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import metadata

from carma.guidance.errors import PluginLoadError
from carma.core.targets import TargetError, import_target
from carma.guidance.plugins.api import Plugin

#: Entry-point group third-party plug-ins register under.
ENTRY_POINT_GROUP = "carma.guidance_plugins"

#: Plug-ins shipped with carma (``carma.plugins``).
BUILTIN_PLUGINS: Mapping[str, str] = {
    "Cruising": "carma.plugins.cruising:CruisingPlugin",
    "RouteFollowing": "carma.plugins.route_following:RouteFollowingPlugin",
    "LaneChange": "carma.plugins.lane_change:LaneChangePlugin",
    "Yield": "carma.plugins.yield_:YieldPlugin",
}


def discover_plugins(include_entry_points: bool = True) -> dict[str, str]:
    """Name -> ``"module:Class"`` for every known plug-in.

    Entry points may add plug-ins but not replace a built-in (a clash keeps the
    built-in, so installing a package cannot silently swap the default cruising).
    """
    table = dict(BUILTIN_PLUGINS)
    if include_entry_points:
        for entry_point in metadata.entry_points(group=ENTRY_POINT_GROUP):
            table.setdefault(entry_point.name, entry_point.value)
    return table


def load_plugin_class(name: str, table: Mapping[str, str] | None = None) -> type[Plugin]:
    """Import and return the plug-in class registered as ``name``."""
    known = discover_plugins() if table is None else table
    try:
        target = known[name]
    except KeyError:
        raise PluginLoadError(f"guidance plug-in {name!r} is not registered (known: {', '.join(sorted(known))})") from None
    try:
        obj = import_target(target, Plugin)
    except TargetError as exc:
        raise PluginLoadError(f"guidance plug-in {name!r}: {exc}") from exc.__cause__
    return obj


__all__ = ["ENTRY_POINT_GROUP", "BUILTIN_PLUGINS", "discover_plugins", "load_plugin_class"]
