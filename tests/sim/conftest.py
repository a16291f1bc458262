"""Helpers for the simulator tests: small worlds on the shipped roads."""

import pytest

from carma.sim.rng import RngStreams
from carma.sim.road_catalog import ROADS
from carma.sim.traffic import IdmParams, MobilParams
from carma.sim.vehicles import (
    KIND_CARMA,
    KIND_HUMAN,
    HumanDriverParams,
    VehicleDynamics,
    VehicleSpawn,
)
from carma.sim.world import World, WorldConfig

INSTANT = VehicleDynamics(actuator_lag_s=0.0, max_decel_mps2=9.0)


def human(vid, lane, s_m, speed_mps, desired_mps=None, mobil=None, dynamics=INSTANT, **idm):
    """A named human-driven vehicle spawn."""
    drv = HumanDriverParams(idm=IdmParams(**idm), desired_speed_mps=desired_mps)
    return VehicleSpawn(vid, KIND_HUMAN, lane, s_m, speed_mps, dynamics, drv, mobil)


def carma(vid, lane, s_m, speed_mps, dynamics=None, driver=None):
    return VehicleSpawn(vid, KIND_CARMA, lane, s_m, speed_mps, dynamics or VehicleDynamics(),
                        driver or HumanDriverParams(reaction_jitter_s=0.0))


@pytest.fixture
def make_world():
    def make(road="freeway_straight", seed=1, step_s=0.1, **kw):
        return World(ROADS[road], RngStreams(seed), WorldConfig(step_s=step_s, **kw))
    return make


def run(world, seconds):
    for _ in range(int(round(seconds / world.config.step_s))):
        world.step()


def state(world, vid):
    return world.truth([vid])[0]


__all__ = ["human", "carma", "run", "state", "MobilParams", "INSTANT"]
