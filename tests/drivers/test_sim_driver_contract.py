"""Every simulated driver passes the driver contract suite (driver_contract.py)."""

from __future__ import annotations

import pytest

from driver_contract import CONTRACT_CHECKS, DriverHarness, start_sim_bus

SIM_HARNESSES = [
    DriverHarness("sim_gnss", "sim_gnss", "gnss", frozenset({"position"}), start_sim_bus, {"seed": 1}),
    DriverHarness("sim_can", "sim_can", "can", frozenset({"can"}), start_sim_bus, {"seed": 1}),
    DriverHarness("sim_controller", "sim_controller", "controller", frozenset({"lon_controller"}), start_sim_bus),
    DriverHarness("sim_steering", "sim_steering", "steering", frozenset({"lat_controller"}), start_sim_bus),
    DriverHarness("sim_radar", "sim_radar", "radar", frozenset({"sensor"}), start_sim_bus, {"seed": 1}),
    DriverHarness("sim_dsrc", "sim_dsrc", "dsrc", frozenset({"comms", "dsrc"}), start_sim_bus),
    DriverHarness("sim_cellular", "sim_cellular", "cellular", frozenset({"comms", "cellular"}), start_sim_bus),
]


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
@pytest.mark.parametrize("harness", SIM_HARNESSES, ids=lambda h: h.id)
def test_driver_contract(harness: DriverHarness, check) -> None:
    check(harness)


def test_every_builtin_sim_driver_has_a_harness() -> None:
    from carma.drivers.registry import BUILTIN_DRIVERS

    assert {h.driver for h in SIM_HARNESSES} == {n for n in BUILTIN_DRIVERS if n.startswith("sim_")}
