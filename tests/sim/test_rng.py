"""Seeded sub-streams: reproducible, independent of the order components ask."""

import pytest
from conftest import carma

from carma.sim.rng import RngStreams
from carma.sim.vehicles import FlowSpec


def test_same_seed_and_name_same_stream():
    assert RngStreams(4).stream("flow/0").random(5).tolist() == \
        RngStreams(4).stream("flow/0").random(5).tolist()


def test_stream_does_not_depend_on_other_streams_being_created_first():
    a = RngStreams(4)
    b = RngStreams(4)
    b.stream("driver/veh9").random(100)
    b.stream("radio/dsrc/x->y").random(7)
    assert a.stream("flow/0").random(5).tolist() == b.stream("flow/0").random(5).tolist()


def test_different_names_and_seeds_differ():
    s = RngStreams(4)
    assert s.stream("a").random() != s.stream("b").random()
    assert RngStreams(4).stream("a").random() != RngStreams(5).stream("a").random()


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_bad_seed_rejected(seed):
    with pytest.raises(ValueError, match="seed"):
        RngStreams(seed)


def test_adding_a_carma_vehicle_does_not_change_traffic_arrival_draws(make_world):
    def arrivals(with_vehicle):
        w = make_world(seed=11)
        if with_vehicle:
            w.add_vehicle(carma("veh1", 2, 2500.0, 25.0))  # far downstream of the entry
        w.add_flow(FlowSpec(0, 1800.0, 25.0))
        times = []
        for _ in range(300):
            before = w.traffic_spawned
            w.step()
            if w.traffic_spawned > before:
                times.append(round(w.time_s, 6))
        return times
    assert arrivals(False) == arrivals(True)
    assert len(arrivals(False)) > 5
