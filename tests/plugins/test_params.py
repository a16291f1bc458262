"""Plug-in parameters: a ``Params`` dataclass validated with core.params, the same way for
built-in and third-party plug-ins, by the manager (errors name the layer) or by hand."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import pytest

from carma.core.errors import ConfigError
from carma.guidance.errors import PluginError, PluginLoadError
from carma.guidance.plugins import PlanResponse, PluginServices, StrategicPlugin
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.params import PluginConfigError, validate_plugin_params
from carma.guidance.plugins.registry import BUILTIN_PLUGINS, load_plugin_class
from carma.plugins.cruising import CruisingPlugin
from carma.plugins.lane_change import LaneChangePlugin
from carma.plugins.route_following import RouteFollowingPlugin
from carma.plugins.yield_ import YieldPlugin

#: The parameter names and defaults scenario and config files rely on (must not drift).
DEFAULTS = {
    CruisingPlugin: {"speed_limit_margin_mps": 0.0},
    LaneChangePlugin: {"negotiation_wait_s": 1.5, "retry_delay_s": 3.0, "max_attempts": 3, "min_gap_m": 5.0,
                       "time_gap_s": 1.0, "lane_width_m": 3.7, "cleared_valid_s": 5.0,
                       "respond_to_requests": True},
    RouteFollowingPlugin: {"lane_change_lead_m": 300.0, "lane_change_plugin": "LaneChange",
                           "lane_end_margin_m": 15.0, "merge_retry_s": 1.0, "stop_response_s": 1.0},
    YieldPlugin: {"gap_m": 10.0, "register_as_conflict_handler": True, "replan_time_tolerance_s": 0.5},
}


class ThirdParty(StrategicPlugin):
    """What an author outside carma writes: the same declaration the built-ins use."""

    name = "ThirdParty"

    @dataclass(frozen=True)
    class Params:
        margin_mps: float = field(default=2.0, metadata={"min": 0.0, "max": 10.0, "unit": "m/s"})
        mode: str = field(default="soft", metadata={"choices": ("soft", "hard")})
        attempts: int = 1
        horizon_m: float = 100.0  # no bounds: only the finite rule applies

    def plan_trajectory(self, trajectory, expected_entry_speed_mps):
        return PlanResponse()


class Undeclared(StrategicPlugin):
    name = "Undeclared"

    def plan_trajectory(self, trajectory, expected_entry_speed_mps):
        return None


@pytest.mark.parametrize("cls", list(DEFAULTS), ids=lambda c: c.__name__)
def test_builtin_params_keep_their_names_and_defaults(cls) -> None:
    assert dataclasses.is_dataclass(cls.Params)
    assert dataclasses.asdict(cls.Params()) == DEFAULTS[cls]
    plugin = cls(PluginServices(name=cls.plugin_name()))
    assert isinstance(plugin.params, cls.Params) and plugin.services.params is plugin.params


def test_every_builtin_declares_params() -> None:
    for name in BUILTIN_PLUGINS:
        assert dataclasses.is_dataclass(load_plugin_class(name, BUILTIN_PLUGINS).Params), name


def test_given_values_reach_the_plugin_typed() -> None:
    plugin = LaneChangePlugin(PluginServices(name="LaneChange", params={"max_attempts": 5, "min_gap_m": 7}))
    assert plugin.params.max_attempts == 5 and plugin.max_attempts == 5
    assert plugin.params.min_gap_m == 7.0 and isinstance(plugin.min_gap_m, float)


@pytest.mark.parametrize("params, words", [
    ({"margn_mps": 1.0}, ["'margn_mps'", "unknown key", "margin_mps"]),
    ({"margin_mps": "fast"}, ["'margin_mps'", "expected a number", "'fast'"]),
    ({"margin_mps": -1.0}, ["'margin_mps'", "below the minimum 0.0 m/s"]),
    ({"margin_mps": 11.0}, ["'margin_mps'", "above the maximum 10.0 m/s"]),
    ({"horizon_m": float("inf")}, ["'horizon_m'", "expected a finite number, got inf"]),
    ({"margin_mps": float("nan")}, ["'margin_mps'", "finite"]),
    ({"mode": "wild"}, ["'mode'", "'wild' is not one of 'soft', 'hard'"]),
    ({"attempts": True}, ["'attempts'", "expected an integer"]),
], ids=["unknown", "type", "min", "max", "inf", "nan", "choices", "bool-for-int"])
def test_third_party_params_get_the_builtin_rules(params, words) -> None:
    with pytest.raises(PluginConfigError) as info:
        ThirdParty(PluginServices(name="ThirdParty", params=params))
    text = str(info.value)
    assert "\n" not in text and text.startswith("parameters of guidance plug-in 'ThirdParty': key ")
    for word in words:
        assert word in text
    assert isinstance(info.value, PluginError) and isinstance(info.value, ConfigError)


def test_manager_names_the_layer_and_the_dotted_key() -> None:
    origins = {"guidance.plugin_params.ThirdParty.margn_mps": "scenarios/demo.yaml"}
    manager = PluginManager(lambda name: PluginServices(name=name, params={"margn_mps": 1.0}),
                            params_origins=origins, params_prefix="guidance.plugin_params")
    with pytest.raises(PluginConfigError, match=r"^scenarios/demo\.yaml: key 'guidance\.plugin_params\.ThirdParty"
                                                r"\.margn_mps': unknown key \(known keys: attempts, horizon_m, margin_mps, "
                                                r"mode\)$"):
        manager.add(ThirdParty)


def test_manager_hands_the_validated_instance_to_the_plugin() -> None:
    manager = PluginManager(lambda name: PluginServices(name=name, params={"margin_mps": 1}))
    plugin = manager.add(ThirdParty).plugin
    assert plugin.params == ThirdParty.Params(margin_mps=1.0) and plugin.services.params is plugin.params


def test_a_bad_section_stops_loading_even_an_optional_plugin() -> None:
    """A typo must not quietly run guidance without the plug-in (as an unknown name does not)."""
    alerts: list[str] = []
    manager = PluginManager(lambda name: PluginServices(name=name, params={"gap": 3.0}),
                            alert=lambda level, text: alerts.append(text))
    with pytest.raises(PluginConfigError, match="'gap': unknown key"):
        manager.load(["Yield"], BUILTIN_PLUGINS)
    assert alerts == []


def test_a_plugin_without_params_gets_its_section_read_only() -> None:
    plugin = Undeclared(PluginServices(name="Undeclared", params={"anything": 1}))
    assert plugin.params["anything"] == 1
    with pytest.raises(TypeError):
        plugin.params["anything"] = 2  # type: ignore[index]


def test_params_that_is_not_a_dataclass_is_a_broken_plugin() -> None:
    class Broken(Undeclared):
        name = "BrokenParams"
        Params = dict  # type: ignore[assignment]

    with pytest.raises(PluginLoadError, match="Params must be a dataclass"):
        validate_plugin_params(Broken, "BrokenParams", {})


def test_misspelt_builtin_key_names_key_and_known_ones() -> None:
    with pytest.raises(PluginError, match=r"'negotiaton_wait_s': unknown key \(known keys: .*negotiation_wait_s"):
        LaneChangePlugin(PluginServices(name="LaneChange", params={"negotiaton_wait_s": 5}))


def test_params_with_an_unresolvable_annotation_is_a_broken_plugin() -> None:
    @dataclass(frozen=True)
    class Odd:
        x: "NoSuchType" = 1  # type: ignore[name-defined]  # noqa: F821

    class Broken(Undeclared):
        name = "OddParams"
        Params = Odd

    with pytest.raises(PluginLoadError, match="cannot resolve a field type"):
        Broken(PluginServices(name="OddParams"))


def test_an_empty_section_gives_the_defaults_checked_like_any_other() -> None:
    @dataclass(frozen=True)
    class Checked:
        gap_m: float = 1.0

        def __post_init__(self) -> None:
            if self.gap_m < 2.0:
                raise ValueError("gap_m must be >= 2 m")

    class WithCheck(Undeclared):
        name = "WithCheck"
        Params = Checked

    with pytest.raises(PluginConfigError, match="gap_m must be >= 2 m"):
        WithCheck(PluginServices(name="WithCheck"))
    assert ThirdParty(PluginServices(name="ThirdParty")).params == ThirdParty.Params()
