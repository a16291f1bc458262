import math

import pytest

from carma.environment.sensor_fusion.errors import FusionInputError, UnitError
from carma.environment.sensor_fusion.units import Quantity, normalise, normalise_variance


@pytest.mark.parametrize(("value", "unit", "expected_si"), [
    (10.0, "m/s", 10.0),
    (36.0, "km/h", 10.0),
    (10.0, "ft/s", 3.048),
    (60.0, "mi/h", 26.8224),
    (10.0, "kn", 5.144444444444445),
    (1.0, "g", 9.80665),
    (10.0, "ft/s^2", 3.048),
    (2.0, "m/s^2", 2.0),
    (180.0, "deg", math.pi),
    (12.0, "ft", 3.6576),
    (36.0, " km/h ", 10.0),
])
def test_normalise_to_si(value, unit, expected_si):
    assert normalise(value, unit) == pytest.approx(expected_si, rel=1e-12)


def test_wheel_speed_in_ft_s_and_gnss_speed_in_mi_h_agree_in_m_s():
    true_mps = 26.8224  # 60 mi/h
    wheel = normalise(true_mps / 0.3048, "ft/s", field="CanVehicleData.wheel_speed")
    gnss = normalise(60.0, "mi/h", field="GnssFix.speed")
    assert wheel == pytest.approx(true_mps, rel=1e-12)
    assert gnss == pytest.approx(true_mps, rel=1e-12)


@pytest.mark.parametrize(("variance", "unit", "expected"), [
    (1.0, "ft/s", 0.3048 ** 2),
    (1.0, "km/h", (1 / 3.6) ** 2),
    (4.0, "m/s", 4.0),
])
def test_variance_scales_with_the_square_of_the_unit(variance, unit, expected):
    assert normalise_variance(variance, unit) == pytest.approx(expected, rel=1e-12)


def test_unknown_unit_names_the_field():
    with pytest.raises(UnitError, match=r"CanVehicleData.wheel_speed_unit: unknown unit 'furlong/fortnight'"):
        normalise(1.0, "furlong/fortnight", field="CanVehicleData.wheel_speed_unit")


def test_unit_of_the_wrong_quantity_is_rejected():
    with pytest.raises(UnitError, match=r"GnssFix.speed: unit 'g' measures acceleration, expected speed"):
        normalise(1.0, "g", field="GnssFix.speed", quantity=Quantity.SPEED)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "fast"])
def test_non_finite_value_is_rejected(bad):
    with pytest.raises(FusionInputError, match="CanVehicleData.wheel_speed"):
        normalise(bad, "m/s", field="CanVehicleData.wheel_speed")


def test_negative_variance_is_rejected():
    with pytest.raises(FusionInputError, match="GnssFix.speed_variance: variance must be > 0"):
        normalise_variance(-1.0, "m/s", field="GnssFix.speed_variance")


def test_unit_must_be_a_string():
    with pytest.raises(UnitError, match="unit must be a string"):
        normalise(1.0, None, field="x")  # type: ignore[arg-type]
