"""Driver registry: built-in table merged with entry points, lazy import, load failures reported."""

from __future__ import annotations

import sys
from importlib.metadata import EntryPoint

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.base import Driver
from carma.drivers.errors import DriverLoadError, UnknownDriverError
from carma.drivers.launch import DriverSpec, UnloadableDriver, start_driver
from carma.drivers.registry import (BUILTIN_DRIVERS, ENTRY_POINT_GROUP, DriverRegistry, available_drivers,
                                    load_driver)
from carma.msgs import carma_msgs


def ep(name: str, value: str) -> EntryPoint:
    return EntryPoint(name=name, value=value, group=ENTRY_POINT_GROUP)


@pytest.fixture()
def vendor_dir(tmp_path, monkeypatch):
    """Importable third-party driver modules: one good, one needing a missing library."""
    (tmp_path / "acme_good_driver.py").write_text(
        "from carma.drivers.base import Driver\n"
        "class AcmeLidar(Driver):\n"
        "    capabilities = ('sensor',)\n"
        "NOT_A_DRIVER = 3\n")
    (tmp_path / "acme_broken_driver.py").write_text(
        "import acme_vendor_sdk_that_is_not_installed\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ("acme_good_driver", "acme_broken_driver"):
        sys.modules.pop(name, None)


@pytest.mark.parametrize("name", sorted(BUILTIN_DRIVERS))
def test_builtin_driver_loads(name: str) -> None:
    cls = load_driver(name)
    assert issubclass(cls, Driver)
    assert f"{cls.__module__}:{cls.__qualname__}" == BUILTIN_DRIVERS[name]


def test_available_drivers_lists_builtins_as_targets() -> None:
    available = available_drivers()
    assert {n: available[n] for n in BUILTIN_DRIVERS} == BUILTIN_DRIVERS


def test_unknown_name_names_the_known_ones() -> None:
    with pytest.raises(UnknownDriverError, match="unknown driver 'nope' .*sim_gnss"):
        DriverRegistry(entry_points=[]).load("nope")


def test_entry_point_driver_loads(vendor_dir) -> None:
    registry = DriverRegistry(entry_points=[ep("acme_lidar", "acme_good_driver:AcmeLidar")])
    assert registry.load("acme_lidar").__name__ == "AcmeLidar"


def test_table_does_not_import(vendor_dir) -> None:
    registry = DriverRegistry(entry_points=[ep("acme_broken", "acme_broken_driver:Radar")])
    assert registry.table()["acme_broken"] == "acme_broken_driver:Radar"
    assert "acme_broken_driver" not in sys.modules


def test_import_failure_is_a_clear_load_error(vendor_dir) -> None:
    registry = DriverRegistry(entry_points=[ep("acme_broken", "acme_broken_driver:Radar")])
    with pytest.raises(DriverLoadError) as info:
        registry.load("acme_broken")
    text = str(info.value)
    assert "driver 'acme_broken' (acme_broken_driver:Radar) failed to load" in text
    assert "ModuleNotFoundError" in text and "acme_vendor_sdk_that_is_not_installed" in text


def test_import_failure_breaks_only_that_driver(vendor_dir) -> None:
    registry = DriverRegistry(entry_points=[ep("acme_broken", "acme_broken_driver:Radar"),
                                            ep("acme_lidar", "acme_good_driver:AcmeLidar")])
    available = registry.available()
    assert isinstance(available["acme_broken"], DriverLoadError)
    assert available["acme_lidar"] == "acme_good_driver:AcmeLidar"
    assert available["sim_gnss"] == BUILTIN_DRIVERS["sim_gnss"]


@pytest.mark.parametrize("target,match", [
    ("acme_good_driver:Missing", "has no attribute 'Missing'"),
    ("acme_good_driver:NOT_A_DRIVER", "not a subclass"),
    ("acme_good_driver", "must look like"),
])
def test_bad_targets_are_load_errors(vendor_dir, target: str, match: str) -> None:
    registry = DriverRegistry(entry_points=[ep("x", target)])
    with pytest.raises(DriverLoadError, match=match):
        registry.load("x")


def test_entry_point_cannot_shadow_a_builtin() -> None:
    registry = DriverRegistry(entry_points=[ep("sim_gnss", "evil:Gnss")])
    assert registry.table()["sim_gnss"] == BUILTIN_DRIVERS["sim_gnss"]
    assert registry.conflicts and "sim_gnss" in registry.conflicts[0]


def test_entry_point_repeating_a_builtin_is_harmless() -> None:
    registry = DriverRegistry(entry_points=[ep("sim_gnss", BUILTIN_DRIVERS["sim_gnss"])])
    assert registry.conflicts == []


class _Sink(Node):
    def on_configure(self) -> None:
        self.statuses: list = []
        self.alerts: list = []
        self.create_subscription(carma_msgs.DriverStatus, "/veh1/drivers/discovery", self.statuses.append)
        self.create_subscription(carma_msgs.SystemAlert, "/veh1/system_alert", self.alerts.append)


def test_driver_that_fails_to_import_is_reported_not_fatal(vendor_dir) -> None:
    ctx = Context.simulated(seed=1)
    sink = ctx.add_node(_Sink, "sink", "/test")
    registry = DriverRegistry(entry_points=[ep("acme_broken", "acme_broken_driver:Radar")])
    node = start_driver(ctx, "veh1", DriverSpec("acme_broken", "radar", capabilities=("sensor",)), registry)
    ctx.spin_for(1.5)
    assert isinstance(node, UnloadableDriver) and node.is_active
    last = [s for s in sink.statuses if s.name == "/veh1/drivers/radar"][-1]
    assert last.status == carma_msgs.DriverStatus.FAULT
    assert list(last.capabilities) == ["sensor"]
    assert "failed to load" in last.message and "acme_vendor_sdk_that_is_not_installed" in last.message
    warnings = [a for a in sink.alerts if a.type == carma_msgs.SystemAlert.WARNING]
    assert len(warnings) == 1 and "acme_broken" in warnings[0].description
    assert ctx.failures == [] and ctx.callback_errors == []


def test_start_driver_puts_the_driver_in_the_vehicle_drivers_namespace() -> None:
    ctx = Context.simulated(seed=1)
    node = start_driver(ctx, "veh2", DriverSpec("sim_gnss", "gnss", {"seed": 4}))
    assert node.fqn == "/veh2/drivers/gnss" and node.vehicle_id == "veh2"


def test_first_registration_wins_with_a_warning(caplog) -> None:
    """carma's one registry policy (core.registry), shared with the guidance plug-ins."""
    caplog.set_level("WARNING", logger="carma.core.registry")
    registry = DriverRegistry(entry_points=[ep("acme_radar", "first_pkg:Radar"), ep("acme_radar", "second_pkg:Radar"),
                                            ep("sim_can", "evil:Can")])
    assert registry.target("acme_radar") == "first_pkg:Radar"
    assert registry.target("sim_can") == BUILTIN_DRIVERS["sim_can"]
    assert len(registry.conflicts) == 2
    assert "'second_pkg:Radar' ignored, the name already maps to 'first_pkg:Radar'" in registry.conflicts[0]
    warned = [r.getMessage() for r in caplog.records]
    assert warned == registry.conflicts
    DriverRegistry(entry_points=[ep("sim_can", "evil:Can")])  # the same clash again: warned once per process
    assert [r.getMessage() for r in caplog.records] == warned


def test_driver_and_plugin_registries_word_a_broken_entry_point_alike(vendor_dir) -> None:
    from carma.guidance.errors import PluginLoadError
    from carma.guidance.plugins.registry import PluginRegistry

    drivers = DriverRegistry(builtins={}, entry_points=[ep("acme", "acme_broken_driver:Radar")])
    plugins = PluginRegistry(builtins={}, entry_points=[ep("Acme", "acme_broken_driver:Radar")])
    with pytest.raises(DriverLoadError) as d:
        drivers.load("acme")
    with pytest.raises(PluginLoadError) as p:
        plugins.load("Acme")
    reason = "cannot import module 'acme_broken_driver': ModuleNotFoundError: No module named " \
             "'acme_vendor_sdk_that_is_not_installed'"
    assert str(d.value) == f"driver 'acme' (acme_broken_driver:Radar) failed to load: {reason}"
    assert str(p.value) == f"guidance plug-in 'Acme' (acme_broken_driver:Radar) failed to load: {reason}"
    with pytest.raises(UnknownDriverError, match=r"^unknown driver 'x' \(known drivers: acme\)$"):
        drivers.load("x")
    with pytest.raises(PluginLoadError, match=r"^unknown guidance plug-in 'x' \(known guidance plug-ins: Acme\)$"):
        plugins.load("x")
