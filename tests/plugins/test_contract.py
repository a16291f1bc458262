"""Every built-in plug-in passes the plug-in contract."""

from __future__ import annotations

import pytest

from carma.guidance.plugins import Dimension
from carma.guidance.plugins.registry import BUILTIN_PLUGINS, load_plugin_class
from carma.plugins.cruising import CruisingPlugin
from carma.plugins.lane_change import LaneChangePlugin
from carma.plugins.platooning.plugin import PlatooningPlugin
from carma.plugins.route_following import RouteFollowingPlugin
from carma.plugins.speed_harmonization import SpeedHarmonizationPlugin
from carma.plugins.yield_ import YieldPlugin

from .contract import PluginCase, PluginContract

CASES = {
    "Cruising": PluginCase(CruisingPlugin, frozenset({Dimension.LONGITUDINAL})),
    "RouteFollowing": PluginCase(RouteFollowingPlugin, frozenset({Dimension.LATERAL, Dimension.LONGITUDINAL})),
    "LaneChange": PluginCase(LaneChangePlugin, frozenset({Dimension.LATERAL})),
    "Yield": PluginCase(YieldPlugin, frozenset({Dimension.LONGITUDINAL})),
    "Platooning": PluginCase(PlatooningPlugin, frozenset({Dimension.COMPLEX})),
    "SpeedHarmonization": PluginCase(SpeedHarmonizationPlugin, frozenset({Dimension.LONGITUDINAL})),
}


@pytest.fixture(params=list(CASES), ids=list(CASES))
def case(request) -> PluginCase:
    return CASES[request.param]


class TestBuiltinPlugins(PluginContract):
    pass


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_builtin_registry_loads_each(name: str) -> None:
    assert name in BUILTIN_PLUGINS
    assert load_plugin_class(name, BUILTIN_PLUGINS) is CASES[name].plugin_class
    assert CASES[name].plugin_class.plugin_name() == name
