"""Vehicle characteristics are the one source of physical limits: guidance and the controller
driver take theirs from them, and a configured limit above the vehicle's is refused at load."""

from __future__ import annotations

import pytest

from carma.core import Context
from carma.core.errors import ConfigError
from carma.core.vehicle import VEHICLES_DIR, VehicleCharacteristics, load_vehicle_characteristics
from carma.guidance.params import GuidanceParams
from carma.platform import add_vehicle_stack, controller_limits, load_stack_config, stack_characteristics

CAR = VehicleCharacteristics()
TRUCK = load_vehicle_characteristics(VEHICLES_DIR / "truck.yaml")


def test_shipped_vehicles_separate_accel_comfort_and_full_braking() -> None:
    assert (CAR.max_accel_mps2, CAR.comfort_decel_mps2, CAR.max_decel_mps2, CAR.actuator_lag_s) == (2.5, 3.0, 8.0, 0.5)
    assert (TRUCK.max_accel_mps2, TRUCK.comfort_decel_mps2, TRUCK.max_decel_mps2, TRUCK.actuator_lag_s) == (
        1.0, 2.0, 5.5, 0.8)


def test_comfort_braking_above_full_braking_is_refused() -> None:
    with pytest.raises(ConfigError, match="comfort_decel_mps2"):
        load_vehicle_characteristics(("test", {"comfort_decel_mps2": 9.0, "max_decel_mps2": 8.0}))


@pytest.mark.parametrize("vehicle", [CAR, TRUCK], ids=["car", "truck"])
def test_guidance_limits_are_named_fractions_of_the_vehicle(vehicle) -> None:
    p = GuidanceParams().with_vehicle(vehicle)
    assert p.accel_limit_mps2 == pytest.approx(p.vehicle_limit_fraction * vehicle.max_accel_mps2)
    assert p.decel_limit_mps2 == pytest.approx(p.vehicle_limit_fraction * vehicle.comfort_decel_mps2)
    acc = p.acc_params()
    assert (acc.max_accel_mps2, acc.max_decel_mps2) == (vehicle.max_accel_mps2, vehicle.comfort_decel_mps2)
    guard = p.guard_params(vehicle)
    assert guard.max_decel_mps2 == vehicle.max_decel_mps2
    assert guard.response_time_s == pytest.approx(vehicle.actuator_lag_s + p.guard_reaction_s)
    planner = p.vehicle_limits()
    assert planner.max_decel_mps2 == pytest.approx(p.planning_accel_fraction * p.decel_limit_mps2)


@pytest.mark.parametrize("key, value, vehicle_key", [
    ("max_accel_mps2", 1.5, "max_accel_mps2"),
    ("max_decel_mps2", 2.5, "comfort_decel_mps2"),
    ("acc_max_decel_mps2", 2.1, "comfort_decel_mps2"),
])
def test_a_guidance_limit_above_the_truck_is_refused_naming_the_layer(key, value, vehicle_key) -> None:
    params = GuidanceParams(**{key: value})
    with pytest.raises(ConfigError) as err:
        params.with_vehicle(TRUCK, "veh.yaml", {f"guidance.{key}": "scenario.yaml"}, "guidance")
    text = str(err.value)
    assert text.startswith("scenario.yaml: key 'guidance.") and key in text and vehicle_key in text


def test_controller_limits_come_from_the_vehicle() -> None:
    control = controller_limits(TRUCK, None, "veh")
    assert (control["max_accel_mps2"], control["max_decel_mps2"], control["max_speed_mps"]) == (1.0, 5.5, 30.0)
    assert control["default_accel_mps2"] <= 1.0 and control["timeout_decel_mps2"] <= 5.5


def test_a_controller_limit_above_the_vehicle_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"drivers.controller.params.control.max_decel_mps2': 9 exceeds"):
        controller_limits(CAR, {"max_decel_mps2": 9.0}, "veh", prefix="drivers.controller.params.control")


def test_the_platform_wires_the_vehicle_into_guidance_and_the_controller() -> None:
    ctx = Context.simulated(seed=1)
    try:
        config = load_stack_config({"vehicle": "truck"}, "test")
        stack = add_vehicle_stack(ctx, "veh1", None, config, source="test")
        guidance = stack.nodes["guidance"]
        assert guidance.characteristics == stack_characteristics(config, "test")
        assert guidance.executor.command_limits == pytest.approx((0.8 * 1.0, 0.8 * 2.0))
        assert guidance.guard.params.max_decel_mps2 == 5.5
        control = stack.nodes["drivers/controller"].params.control
        assert (control.max_accel_mps2, control.max_decel_mps2) == (1.0, 5.5)
    finally:
        ctx.shutdown()


def test_the_platform_refuses_a_guidance_limit_above_the_vehicle() -> None:
    ctx = Context.simulated(seed=1)
    try:
        config = load_stack_config({"guidance": {"max_accel_mps2": 3.0}}, "test")
        with pytest.raises(ConfigError, match="max_accel_mps2.*exceeds the vehicle's max_accel_mps2 2.5"):
            add_vehicle_stack(ctx, "veh1", None, config, source="test")
    finally:
        ctx.shutdown()
