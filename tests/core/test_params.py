"""Layered configuration and every rejection path."""

from dataclasses import dataclass, field
from typing import Literal, Optional

import pytest

from carma.core.errors import ConfigError
from carma.core.params import ConfigLayers, load_yaml, parse_set_arguments, validate_params
from carma.core.vehicle import load_vehicle_characteristics


@dataclass
class Inner:
    kp: float = 1.0
    mode: Literal["lf", "pf", "apf"] = "lf"


@dataclass
class Schema:
    speed_mps: float = field(default=10.0, metadata={"min": 0.0, "max": 40.0, "unit": "m/s"})
    count: int = 3
    name: str = "x"
    enabled: bool = True
    gains: Inner = field(default_factory=Inner)
    lanes: list[int] = field(default_factory=list)
    label: Optional[str] = None


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_layers_override_in_order(tmp_path):
    defaults = write(tmp_path, "defaults.yaml", "speed_mps: 10\ncount: 1\ngains: {kp: 2.0}\n")
    vehicle = write(tmp_path, "vehicle.yaml", "count: 2\ngains: {mode: pf}\n")
    scenario = write(tmp_path, "scenario.yaml", "count: 3\n")
    layers = ConfigLayers().add_file(defaults).add_file(vehicle).add_file(scenario)
    for source, data in parse_set_arguments(["gains.kp=0.5", "name=host"]):
        layers.add(source, data)
    config = layers.build(Schema)
    assert config == Schema(speed_mps=10.0, count=3, name="host", gains=Inner(kp=0.5, mode="pf"))


def test_unknown_key_names_file_and_key(tmp_path):
    vehicle = write(tmp_path, "vehicle.yaml", "gains: {kq: 2.0}\n")
    with pytest.raises(ConfigError, match=r"vehicle.yaml: key 'gains.kq': unknown key \(known keys: kp, mode\)"):
        ConfigLayers().add_file(vehicle).build(Schema)


def test_wrong_type_names_the_layer_that_set_it(tmp_path):
    defaults = write(tmp_path, "defaults.yaml", "speed_mps: 10\n")
    scenario = write(tmp_path, "scenario.yaml", "speed_mps: fast\n")
    with pytest.raises(ConfigError, match=r"scenario.yaml: key 'speed_mps': expected a number, got the string 'fast'"):
        ConfigLayers().add_file(defaults).add_file(scenario).build(Schema)


def test_command_line_value_error_names_the_argument():
    layers = ConfigLayers()
    for source, data in parse_set_arguments(["count=2.5"]):
        layers.add(source, data)
    with pytest.raises(ConfigError, match=r"--set count=2.5: key 'count': expected an integer"):
        layers.build(Schema)


@pytest.mark.parametrize("data, message", [
    ({"speed_mps": -1}, "below the minimum 0.0 m/s"),
    ({"speed_mps": 99}, "above the maximum 40.0 m/s"),
    ({"count": True}, "expected an integer, got bool True"),
    ({"enabled": "yes"}, "expected true or false"),
    ({"name": 5}, "expected a string"),
    ({"gains": 3}, "expected a mapping for Inner"),
    ({"gains": {"mode": "xx"}}, "'xx' is not one of 'lf', 'pf', 'apf'"),
    ({"lanes": 1}, "expected a list"),
    ({"lanes": [1, "a"]}, r"key 'lanes\[1\]': expected an integer"),
    ({"label": 3}, "expected"),
])
def test_rejections(data, message):
    with pytest.raises(ConfigError, match=message):
        validate_params(Schema, data, "test.yaml")


def test_missing_required_key():
    @dataclass
    class Required:
        route: str

    with pytest.raises(ConfigError, match="key 'route': required key is missing"):
        validate_params(Required, {}, "scenario.yaml")


def test_yaml_syntax_error_names_the_line(tmp_path):
    bad = write(tmp_path, "bad.yaml", "a: 1\nb: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line \d+ invalid YAML"):
        load_yaml(bad)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml: file not found"):
        load_yaml(tmp_path / "nope.yaml")


def test_top_level_must_be_a_mapping(tmp_path):
    bad = write(tmp_path, "list.yaml", "- 1\n- 2\n")
    with pytest.raises(ConfigError, match="expected a mapping at the top level"):
        load_yaml(bad)


def test_malformed_set_argument():
    with pytest.raises(ConfigError, match="expected key=value"):
        parse_set_arguments(["novalue"])


def test_vehicle_characteristics_defaults_and_override(tmp_path):
    truck = load_vehicle_characteristics(write(tmp_path, "t.yaml", "length_m: 21\nwheelbase_m: 14\n"))
    assert truck.length_m == 21.0 and truck.max_accel_mps2 == 2.5
    assert truck.max_decel_mps2 == 8.0 and truck.actuator_lag_s == 0.5


def test_vehicle_comfort_decel_cannot_exceed_full_braking():
    with pytest.raises(ConfigError, match="comfort_decel_mps2 .* must not exceed max_decel_mps2"):
        load_vehicle_characteristics(("scenario.yaml", {"comfort_decel_mps2": 6.0, "max_decel_mps2": 5.0}))


def test_vehicle_cross_field_check(tmp_path):
    with pytest.raises(ConfigError, match="wheelbase_m .* must be shorter than length_m"):
        load_vehicle_characteristics(("scenario.yaml", {"length_m": 3.0, "wheelbase_m": 3.5}))
