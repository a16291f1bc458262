"""Placement (round-robin, pins, the placement file) and the barrier schedule."""

import pytest

from carma.core.errors import ConfigError
from carma.sim.distributed.placement import load_placement_file, place
from carma.sim.distributed.protocol import check_hello, hello
from carma.sim.distributed.schedule import BEFORE_S, barrier_times

VEHICLES = ["veh1", "veh2", "veh3", "veh4", "veh5"]


def test_round_robin_over_local_workers_in_scenario_order():
    p = place(VEHICLES, 2)
    assert p.vehicles == {"veh1": "w1", "veh2": "w2", "veh3": "w1", "veh4": "w2", "veh5": "w1"}
    assert p.workers == ["w1", "w2"] and p.local == ["w1", "w2"]


def test_pins_and_named_workers():
    p = place(VEHICLES, 1, {"veh2": "lab"}, ["spare"])
    assert p.vehicles["veh2"] == "lab"
    assert [p.vehicles[v] for v in ("veh1", "veh3", "veh4", "veh5")] == ["w1", "spare", "lab", "w1"]
    assert p.local == ["w1"] and set(p.workers) == {"w1", "spare", "lab"}


def test_a_worker_without_vehicles_is_not_waited_for():
    p = place(["veh1"], 3)
    assert p.workers == ["w1"] and p.local == ["w1"]


def test_bad_placements_name_the_key(tmp_path):
    with pytest.raises(ConfigError, match="vehicles.vehX: no CARMA vehicle"):
        place(VEHICLES, 1, {"vehX": "w1"})
    with pytest.raises(ConfigError, match="at least one worker"):
        place(VEHICLES, 0)
    f = tmp_path / "p.yaml"
    f.write_text("vehicles: {veh1: 'bad name'}\n")
    with pytest.raises(ConfigError, match=r"p.yaml: vehicles.veh1: 'bad name' is not a worker name"):
        load_placement_file(f)
    f.write_text("hosts: []\n")
    with pytest.raises(ConfigError, match="unknown key 'hosts'"):
        load_placement_file(f)
    f.write_text("vehicles: {veh1: lab}\nworkers: [spare]\n")
    assert load_placement_file(f) == ({"veh1": "lab"}, ["spare"])


def test_two_barriers_per_step_just_before_and_at_the_tick():
    times = barrier_times(0.1, 0.3)
    assert times == pytest.approx([0.1 - BEFORE_S, 0.1, 0.2 - BEFORE_S, 0.2, 0.3 - BEFORE_S, 0.3], abs=1e-12)
    assert times[-1] == 3 * 0.1  # the world's tick time, to the bit (origin + count * period)
    assert len(barrier_times(0.1, 0.3, substeps=2)) == 9
    assert barrier_times(0.1, 0.05) == []
    with pytest.raises(ValueError, match="substeps"):
        barrier_times(0.1, 1.0, 0)


def test_the_handshake_refuses_other_definitions_and_strangers():
    ok = hello("w1", 123)
    assert check_hello(ok, {"w1"}, set()) is None
    assert "already joined" in check_hello(ok, {"w1"}, {"w1"})
    assert "not a worker of this run" in check_hello(dict(ok, name="x"), {"w1"}, set())
    assert "message definitions differ" in check_hello(dict(ok, msgs="0" * 16), {"w1"}, set())
    assert "platform version" in check_hello(dict(ok, version="0.0.0"), {"w1"}, set())
