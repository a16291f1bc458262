"""Building the world of a validated scenario, and a CARMA vehicle's plant.

:func:`build_world` places what :class:`carma.sim.scenario.Scenario` describes into a
:class:`carma.sim.world.World`; :func:`dynamics_from_characteristics` gives a CARMA
vehicle the plant its platform's vehicle characteristics describe (the session uses it,
so world and platform share one set of physical limits).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

from carma.sim.rng import RngStreams
from carma.sim.vehicles import KIND_CARMA, KIND_HUMAN, VehicleDynamics, VehicleSpawn
from carma.sim.world import World, WorldConfig

if TYPE_CHECKING:
    from carma.sim.scenario import Scenario

__all__ = ["build_world", "dynamics_from_characteristics"]


def dynamics_from_characteristics(base: VehicleDynamics, characteristics: Any) -> VehicleDynamics:
    """A CARMA vehicle's plant: body and limits from its
    :class:`carma.core.vehicle.VehicleCharacteristics`; the world-only keys
    (``speed_gain_per_s``, ``command_timeout_s``) from ``base``."""
    c = characteristics
    return dataclasses.replace(base, length_m=c.length_m, width_m=c.width_m,
                               max_accel_mps2=c.max_accel_mps2, max_decel_mps2=c.max_decel_mps2,
                               jerk_limit_mps3=c.max_jerk_mps3, actuator_lag_s=c.actuator_lag_s)


def build_world(scenario: Scenario, seed: int, step_s: float | None = None) -> World:
    """The :class:`World` of a scenario: road, radio, infrastructure, vehicles (placed in
    file order), initial traffic, flows and scripted events.  Randomness comes from
    ``RngStreams(seed)`` named sub-streams only."""
    config = WorldConfig(step_s=step_s or scenario.step_s,
                         collision_policy=scenario.world.collision_policy,
                         surroundings_range_m=scenario.world.surroundings_range_m)
    world = World(scenario.road, RngStreams(seed), config, scenario.radio.dsrc,
                  scenario.radio.cellular)
    for node in scenario.infrastructure:
        world.add_infrastructure(node.id, node.downtrack_m, node.offset_m)
    for v in scenario.vehicles:
        kind = KIND_CARMA if v.type == "carma" else KIND_HUMAN
        world.add_vehicle(VehicleSpawn(v.id, kind, v.lane, v.downtrack_m, v.speed_mps,
                                       v.dynamics, v.driver, v.mobil, 1.0, v.acc_switch_on))
    initial = scenario.traffic.initial_traffic()
    if initial is not None:
        world.add_initial_traffic(initial)
    for flow in scenario.traffic.flow_specs():
        world.add_flow(flow)
    for event in scenario.events:
        world.schedule(event)
    for degradation in scenario.degradations:
        world.add_radio_degradation(degradation)
    return world
