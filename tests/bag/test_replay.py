"""Replay regression: recorded nodes re-run on their recorded inputs give identical outputs;
a changed parameter shows as differences."""

from __future__ import annotations

import pytest

from carma.bag import BagError
from carma.bag.replay import compare_values, replay
from carma.cli import main

FUSION = "/veh1/environment/sensor_fusion"


def test_replayed_nodes_reproduce_their_recorded_outputs(platoon_recording):
    bag, _report, _summary = platoon_recording
    result = replay(bag, [FUSION, "/veh2/environment/sensor_fusion", "/veh1/environment/roadway"])
    assert result.identical, result.text()
    topics = {t.topic: t for t in result.topics}
    assert topics["/veh1/environment/host_state"].recorded > 50
    assert topics["/veh1/environment/tracked_objects"].recorded > 25
    assert topics["/veh1/environment/roadway_obstacles"].replayed == topics["/veh1/environment/roadway_obstacles"].recorded
    assert "/rosout" not in topics and result.inputs > 500


def test_a_changed_parameter_is_detected(platoon_recording, capsys):
    bag, _report, _summary = platoon_recording
    result = replay(bag, [FUSION], overrides=["host.can_accel_std_mps2=0.6"])
    assert not result.identical
    host = next(t for t in result.topics if t.topic == "/veh1/environment/host_state")
    assert host.differing > host.recorded // 2
    assert any(d.field in ("speed_mps", "accel_mps2") for d in result.differences)
    # the CLI says so with exit status 4, and 0 for the unchanged node
    assert main(["bag", "replay", str(bag), "--node", FUSION, "--set", "host.can_accel_std_mps2=0.6"]) == 4
    assert "DIFFERENT" in capsys.readouterr().out
    assert main(["bag", "replay", str(bag), "--node", FUSION]) == 0
    assert "IDENTICAL" in capsys.readouterr().out


def test_replay_errors_name_the_problem(platoon_recording):
    bag, _report, _summary = platoon_recording
    with pytest.raises(BagError, match="no node /veh1/environment/fusion"):
        replay(bag, ["/veh1/environment/fusion"])
    with pytest.raises(Exception, match="no_such_key"):
        replay(bag, [FUSION], overrides=["no_such_key=1"])
    with pytest.raises(BagError, match="expected KEY=VALUE"):
        replay(bag, [FUSION], overrides=["oops"])


def test_compare_values_tolerances():
    out: list = []
    compare_values({"a": 1.0, "t": {"sec": 1, "nanosec": 5}, "s": "x", "l": [1, 2]},
                   {"a": 1.0 + 1e-9, "t": {"sec": 1, "nanosec": 900}, "s": "x", "l": [1, 2]}, "",
                   atol=1e-6, rtol=0.0, time_tol_s=1e-6, out=out)
    assert out == []
    compare_values({"a": 1.0, "l": [1, 2], "s": "x"}, {"a": 1.1, "l": [1], "s": "y"}, "", atol=1e-6, rtol=0.0,
                   time_tol_s=1e-6, out=out)
    assert sorted(p for p, _a, _b in out) == ["a", "l (length)", "s"]


def test_a_whole_vehicle_replays_identically_and_a_plugin_parameter_change_shows(platoon_recording, capsys):
    from carma.bag.vehicle_replay import replay_vehicle

    bag, _report, _summary = platoon_recording
    same = replay_vehicle(bag, "veh2")
    assert same.identical, same.text()
    topics = {t.topic: t for t in same.topics}
    for name in ("/veh2/guidance/state", "/veh2/guidance/platooning/info", "/veh2/drivers/controller/cmd",
                 "/veh2/environment/host_state", "/veh2/drivers/comms/outbound", "/sim/radio/tx"):
        assert topics[name].recorded > 0 and topics[name].replayed == topics[name].recorded, name
    changed = replay_vehicle(bag, "veh2", overrides=["veh2.guidance.plugin_params.Platooning.time_gap_s=1.0"])
    assert not changed.identical
    info = next(t for t in changed.topics if t.topic == "/veh2/guidance/platooning/info")
    assert info.differing > 0
    assert any(d.field == "time_gap_s" and d.recorded == 0.6 and d.replayed == 1.0 for d in changed.differences)
    assert main(["bag", "replay", str(bag), "--vehicle", "veh2", "--set",
                 "veh2.guidance.plugin_params.Platooning.time_gap_s=1.0"]) == 4
    assert "DIFFERENT" in capsys.readouterr().out
    with pytest.raises(BagError, match="no CARMA vehicle 'veh9'"):
        replay_vehicle(bag, "veh9")
