"""Shared by the UI tests: the cruise scenario the bridge commands."""

from __future__ import annotations

from importlib import resources

import pytest
import yaml


@pytest.fixture(scope="session")
def cruise_ui_scenario(tmp_path_factory) -> str:
    """The cruise scenario where only the UI engages guidance: the simulated operator does not
    press engage (``operator.engage_at_s: null``) and the simulated driver keeps 20 m/s on the
    65 mph (29 m/s) zone (``driver.desired_speed_mps``), so the vehicle speeds up only when
    guidance is engaged and follows the route's limit."""
    scenario = yaml.safe_load(resources.files("carma.data").joinpath("scenarios/cruise.yaml").read_text())
    (veh1,) = [v for v in scenario["vehicles"] if v["id"] == "veh1"]
    veh1["driver"] = {"desired_speed_mps": 20.0}
    veh1["config"]["operator"] = {"engage_at_s": None}
    path = tmp_path_factory.mktemp("ui") / "cruise_ui.yaml"
    path.write_text(yaml.safe_dump(scenario))
    return str(path)
