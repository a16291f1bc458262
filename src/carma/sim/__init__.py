"""The simulated world: roads, vehicle dynamics, IDM/MOBIL traffic, radio channel,
collisions, scenarios and the runner.

Pure models (no runtime dependency): :class:`World` (``World.step(dt)``; its vehicles are
the typed struct of arrays :mod:`carma.sim.fleet`, its step phases the functions of
:mod:`carma.sim.phases`, the simulated humans of CARMA vehicles :mod:`carma.sim.human`),
roads (:data:`ROADS`), :class:`RadioChannel`, IDM/MOBIL (:mod:`carma.sim.traffic`),
collision checks (:mod:`carma.sim.collision`).  Scenarios: the file format in
:mod:`carma.sim.scenario`, its checks against road and routes in
:mod:`carma.sim.scenario_checks`, the world it builds in :mod:`carma.sim.scenario_build`.  On the node runtime: :class:`WorldNode` (the
simulated device bus) and :class:`ScenarioRunner`, imported lazily.
"""

from __future__ import annotations


from carma.core.lazy import lazy_exports

from carma.sim.errors import (
    InvalidValueError,
    RadioError,
    RoadError,
    ScenarioError,
    SimError,
    UnknownVehicleError,
)
from carma.sim.radio import CellularConfig, Degradation, DsrcConfig, Frame, RadioChannel
from carma.sim.rng import RngStreams
from carma.sim.road_catalog import ROADS, get_road, write_route_files
from carma.sim.roads import Road
from carma.sim.scenario import Scenario, VehicleSpec, build_world, load_scenario
from carma.sim.world import World, WorldConfig

__all__ = [
    "CellularConfig",
    "Degradation",
    "DsrcConfig",
    "Frame",
    "InvalidValueError",
    "ROADS",
    "RadioChannel",
    "RadioError",
    "RngStreams",
    "Road",
    "RoadError",
    "Scenario",
    "ScenarioError",
    "ScenarioRunner",
    "SimError",
    "UnknownVehicleError",
    "VehicleSpec",
    "World",
    "WorldConfig",
    "WorldNode",
    "build_world",
    "get_road",
    "load_scenario",
    "write_route_files",
]

_LAZY = {"WorldNode": "carma.sim.world_node", "ScenarioRunner": "carma.sim.runner"}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)
