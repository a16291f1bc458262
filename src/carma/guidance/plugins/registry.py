"""Finding plug-ins: the built-in table merged with the ``carma.guidance_plugins`` entry points.

The policy is carma's one registry policy (:mod:`carma.core.registry`, shared with the
drivers): a name maps to ``"module:Class"`` and the module is imported only when the
plug-in is loaded, so one broken plug-in breaks only itself; the first registration of a
name wins (built-ins first, then entry points in order), so installing a package cannot
silently swap the default cruising -- a clash is ignored with a warning.  An installed
distribution advertises a plug-in with::

    [project.entry-points."carma.guidance_plugins"]
    MyPlugin = "my_package.my_module:MyPlugin"

and appears after guidance restarts.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from carma.core.registry import Registry, load_failure
from carma.guidance.errors import PluginLoadError
from carma.guidance.plugins.api import Plugin

#: Entry-point group third-party plug-ins register under.
ENTRY_POINT_GROUP = "carma.guidance_plugins"

#: What the registry calls its entries in messages.
KIND = "guidance plug-in"

#: Plug-ins shipped with carma (``carma.plugins``).
BUILTIN_PLUGINS: Mapping[str, str] = {
    "Cruising": "carma.plugins.cruising:CruisingPlugin",
    "RouteFollowing": "carma.plugins.route_following:RouteFollowingPlugin",
    "LaneChange": "carma.plugins.lane_change:LaneChangePlugin",
    "Yield": "carma.plugins.yield_:YieldPlugin",
    "Platooning": "carma.plugins.platooning.plugin:PlatooningPlugin",
    "SpeedHarmonization": "carma.plugins.speed_harmonization.plugin:SpeedHarmonizationPlugin",
    "TrafficSignal": "carma.plugins.traffic_signal.plugin:TrafficSignalPlugin",
    "CooperativeMerge": "carma.plugins.cooperative_merge.plugin:CooperativeMergePlugin",
}


def _load_error(name: str, target: str, reason: str) -> PluginLoadError:
    return PluginLoadError(load_failure(KIND, name, target, reason))


class PluginRegistry(Registry):
    """The plug-in table: ``builtins`` then the installed entry points (or ``entry_points``)."""

    def __init__(self, builtins: Mapping[str, str] = BUILTIN_PLUGINS,
                 entry_points: Iterable[Any] | None = None) -> None:
        super().__init__(KIND, builtins, ENTRY_POINT_GROUP, base=Plugin, unknown_error=PluginLoadError,
                         load_error=_load_error, entry_points=entry_points)


def discover_plugins(include_entry_points: bool = True) -> dict[str, str]:
    """Name -> ``"module:Class"`` for every known plug-in, built-ins first.

    The installed entry points are read on every call (a package installed since the last
    call is found).  A name keeps its first registration: an entry point cannot replace a
    built-in (the clash is logged as a warning).
    """
    registry = PluginRegistry(entry_points=None if include_entry_points else ())
    return {name: registry.target(name) for name in registry.names()}


def load_plugin_class(name: str, table: Mapping[str, str] | None = None) -> type[Plugin]:
    """Import and return the plug-in class registered as ``name`` in ``table`` (default:
    :func:`discover_plugins`); :class:`PluginLoadError` in the registry's wording otherwise."""
    registry = PluginRegistry() if table is None else PluginRegistry(table, entry_points=())
    return registry.load(name)


__all__ = ["ENTRY_POINT_GROUP", "BUILTIN_PLUGINS", "PluginRegistry", "discover_plugins", "load_plugin_class"]
