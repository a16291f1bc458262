"""Plug-in manager: lifecycle hooks, activation, faults, the registry and an external plug-in package."""

from __future__ import annotations

import importlib
import importlib.metadata
import textwrap
from pathlib import Path

import pytest

import guidance_fakes as fakes
from carma.guidance.arbitrator import Arbitrator, ArbitratorParams
from carma.guidance.errors import PluginError, PluginLoadError
from carma.guidance.plugins import ENTRY_POINT_GROUP, PluginServices
from carma.guidance.plugins.lifecycle import PluginState
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.registry import BUILTIN_PLUGINS, discover_plugins, load_plugin_class


@pytest.fixture
def alerts() -> list[str]:
    return []


@pytest.fixture
def manager(alerts: list[str]) -> PluginManager:
    return PluginManager(lambda name: PluginServices(name=name), alert=lambda level, text: alerts.append(text))


@pytest.fixture(autouse=True)
def _reset_probe():
    fakes.LifecycleProbe.fail_in = ""
    yield
    fakes.LifecycleProbe.fail_in = ""


def test_hooks_run_in_lifecycle_order(manager: PluginManager) -> None:
    handle = manager.add(fakes.LifecycleProbe)
    assert handle.state is PluginState.UNINITIALIZED
    manager.initialize_all()
    assert handle.state is PluginState.RESUMED
    manager.tick(0.0)
    assert handle.state is PluginState.LOOPING
    manager.tick(0.05)  # period 0.1 s not elapsed
    manager.tick(0.1)
    manager.set_activation("Probe", False)
    assert handle.state is PluginState.SUSPENDED
    manager.tick(0.3)  # suspended: no loop
    manager.set_activation("Probe", True)
    manager.terminate_all()
    manager.terminate_all()  # idempotent
    assert handle.state is PluginState.DESTROYED
    assert handle.plugin.calls == ["initialize", "resume", "loop", "loop", "suspend", "resume", "terminate"]


@pytest.mark.parametrize("hook", ["initialize", "resume", "loop", "suspend"])
def test_failing_hook_destroys_plugin_with_alert(manager: PluginManager, alerts: list[str], hook: str) -> None:
    fakes.LifecycleProbe.fail_in = hook
    handle = manager.add(fakes.LifecycleProbe)
    manager.initialize_all()
    manager.tick(0.0)
    manager.set_activation("Probe", False)
    assert handle.state is PluginState.DESTROYED
    assert handle.plugin.calls[-1] == "terminate"
    assert handle.fault.startswith(f"{hook} raised RuntimeError")
    assert any("Probe" in a and hook in a for a in alerts)
    assert "destroyed" in manager.set_activation("Probe", True)


def test_non_default_active_plugin_waits_for_operator(alerts: list[str]) -> None:
    manager = PluginManager(lambda name: PluginServices(name=name), default_active=False)
    handle = manager.add(fakes.LifecycleProbe)
    manager.initialize_all()
    assert handle.state is PluginState.INITIALIZED and not handle.usable
    manager.set_activation("Probe", True)
    assert handle.state is PluginState.RESUMED and handle.usable


def test_required_plugin_cannot_be_deactivated() -> None:
    manager = PluginManager(lambda name: PluginServices(name=name), required=("Probe",), default_active=False)
    handle = manager.add(fakes.LifecycleProbe)
    assert handle.activated
    assert "required" in manager.set_activation("Probe", False)


def test_unknown_plugin_name_is_an_error(manager: PluginManager) -> None:
    with pytest.raises(PluginError, match="no guidance plug-in named 'Nope'"):
        manager.set_activation("Nope", True)


def test_duplicate_plugin_refused(manager: PluginManager) -> None:
    manager.add(fakes.LifecycleProbe)
    with pytest.raises(PluginLoadError, match="already loaded"):
        manager.add(fakes.LifecycleProbe)


def test_load_skips_broken_optional_plugin_with_alert(manager: PluginManager, alerts: list[str]) -> None:
    table = {"FillSpeed": "guidance_fakes:FillSpeedPlugin", "Broken": "no_such_module_xyz:Plugin"}
    assert manager.load(None, table) == ["FillSpeed"]
    assert any("Broken" in a and "cannot import" in a for a in alerts)


def test_missing_required_plugin_fails_load() -> None:
    manager = PluginManager(lambda name: PluginServices(name=name), required=("Broken",))
    with pytest.raises(PluginLoadError, match="required guidance plug-in 'Broken'"):
        manager.load([], {"Broken": "no_such_module_xyz:Plugin"})


@pytest.mark.parametrize(
    "target, match",
    [("guidance_fakes", "must look like 'package.module:ClassName'"), ("guidance_fakes:Nope", "has no attribute"),
     ("guidance_fakes:FakeTimer", "is not a subclass of carma.guidance.plugins.api.Plugin")],
    ids=["no-colon", "missing-attr", "not-a-plugin"],
)
def test_load_plugin_class_errors(target: str, match: str) -> None:
    with pytest.raises(PluginLoadError, match=match):
        load_plugin_class("X", {"X": target})


def test_builtin_table_lists_the_shipped_plugins() -> None:
    assert BUILTIN_PLUGINS == {
        "Cruising": "carma.plugins.cruising:CruisingPlugin",
        "RouteFollowing": "carma.plugins.route_following:RouteFollowingPlugin",
        "LaneChange": "carma.plugins.lane_change:LaneChangePlugin",
        "Yield": "carma.plugins.yield_:YieldPlugin",
        "Platooning": "carma.plugins.platooning.plugin:PlatooningPlugin",
        "SpeedHarmonization": "carma.plugins.speed_harmonization.plugin:SpeedHarmonizationPlugin",
        "TrafficSignal": "carma.plugins.traffic_signal.plugin:TrafficSignalPlugin",
        "CooperativeMerge": "carma.plugins.cooperative_merge.plugin:CooperativeMergePlugin",
    }


def test_tactical_lookup_only_when_usable(manager: PluginManager) -> None:
    manager.add(fakes.LaneChangeTactical)
    assert manager.tactical("FakeLaneChange") is None  # not initialized yet
    manager.initialize_all()
    plugin = manager.tactical("FakeLaneChange")
    assert plugin is not None
    manager.set_activation("FakeLaneChange", False)
    assert manager.tactical("FakeLaneChange") is None


def _write_external_package(root: Path) -> None:
    pkg = root / "carma_ext_demo"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent('''
        from carma.guidance.plugins import Dimension, PlanResponse, StrategicPlugin

        class CrawlPlugin(StrategicPlugin):
            name = "Crawl"
            version = "0.1.0"

            def initialize(self):
                self.set_available(True)

            def plan_trajectory(self, trajectory, expected_entry_speed_mps):
                p = self.services.maneuver_planner
                for start, end in trajectory.free_spans(Dimension.LONGITUDINAL):
                    trajectory.add_maneuver(p.steady_speed(start, end, expected_entry_speed_mps, planner=self.name))
                for start, end in trajectory.free_spans(Dimension.LATERAL):
                    trajectory.add_maneuver(p.lane_keeping(start, end, 0, planner=self.name))
                return PlanResponse()
    '''))
    dist = root / "carma_ext_demo-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: carma-ext-demo\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nCrawl = carma_ext_demo:CrawlPlugin\n")


def test_installed_external_plugin_is_discovered_and_plans(tmp_path: Path, monkeypatch, manager: PluginManager) -> None:
    assert "Crawl" not in discover_plugins()
    _write_external_package(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    table = discover_plugins()
    assert table["Crawl"] == "carma_ext_demo:CrawlPlugin"
    assert manager.load(["Crawl"], table) == ["Crawl"]
    manager.initialize_all()
    result = Arbitrator(manager, ArbitratorParams(), fakes.FakeTimer()).plan(0.0, 5.0, now=0.0)
    assert result.ok and result.planners == ("Crawl",)
    assert {m.planner for m in result.trajectory.maneuvers()} == {"Crawl"}


def test_entry_point_cannot_replace_a_builtin(tmp_path: Path, monkeypatch) -> None:
    dist = tmp_path / "evil-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: evil\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nCruising = evil:Cruise\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    assert discover_plugins()["Cruising"] == BUILTIN_PLUGINS["Cruising"]


def test_unknown_plugin_names_use_the_registry_wording(manager: PluginManager) -> None:
    with pytest.raises(PluginLoadError, match=r"^unknown guidance plug-in 'Nope' \(known guidance plug-ins: "
                                              r"FillSpeed\)$"):
        manager.load(["Nope"], {"FillSpeed": "guidance_fakes:FillSpeedPlugin"})


def test_two_entry_points_claiming_a_name_keep_the_first(tmp_path: Path, monkeypatch) -> None:
    for dist_name, target in (("aaa", "aaa_pkg:Crawl"), ("bbb", "bbb_pkg:Crawl")):
        dist = tmp_path / f"{dist_name}-0.1.dist-info"
        dist.mkdir()
        (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist_name}\nVersion: 0.1\n")
        (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nCrawlX = {target}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    table = discover_plugins()
    first = next(ep.value for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.name == "CrawlX")
    assert table["CrawlX"] == first
