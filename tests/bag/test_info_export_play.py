"""``carma bag info`` against known counts, the CSV time series against the session report,
playback into a context, and the zenoh recorder against another process's topics."""

from __future__ import annotations

import csv
import json
import math

import pytest

from carma import msgs
from carma.bag import BagReader, Recorder
from carma.bag.reader import format_info
from carma.cli import main
from carma.msgs import carma_msgs


def _known_recording(path):
    with Recorder(path, flush_thread=False, metadata={"scenario": "unit", "seed": 3}) as rec:
        events = [(1.0 + 0.1 * k, "/veh1/guidance/state", carma_msgs.GuidanceState(state_name="ENGAGED"))
                  for k in range(50)]  # 10 Hz for 4.9 s
        events += [(1.0 + k + 0.05, "/rosout", carma_msgs.Log(level=20, name="/x", msg=str(k))) for k in range(5)]
        for t, topic, msg in sorted(events, key=lambda e: e[0]):
            rec.write(topic, msg, t)
    return path


def test_bag_info_reports_known_counts(tmp_path, capsys):
    path = _known_recording(tmp_path / "k.mcap")
    assert main(["bag", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "duration:    4.900 s" in out and "messages:    55" in out and "topics:      2" in out
    assert "scenario unit, seed 3" in out
    line = next(x for x in out.splitlines() if "/veh1/guidance/state" in x)
    assert "carma_msgs/msg/GuidanceState" in line and "50 msgs" in line and "10.00 Hz" in line
    assert main(["bag", "info", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["messages"] == 55 and data["start_s"] == 1.0 and data["end_s"] == pytest.approx(5.9)
    assert {t["topic"]: t["count"] for t in data["topics"]} == {"/rosout": 5, "/veh1/guidance/state": 50}
    assert {t["topic"]: t["rate_hz"] for t in data["topics"]}["/rosout"] == 1.0


def test_bag_info_of_the_platoon_recording(platoon_recording):
    bag, report, _summary = platoon_recording
    info = BagReader(bag).info()
    counts = {t.topic: t for t in info.topics}
    run_s = report["sim_time_s"]
    steps = round(run_s / report["step_s"])
    assert counts["/sim/world_state"].count == steps  # one world state per 0.1 s step
    for vid in report["vehicles"]:
        assert counts[f"/{vid}/sim/truth"].count == steps
        assert counts[f"/{vid}/sim/truth"].rate_hz == pytest.approx(10.0)
    assert info.duration_s == pytest.approx(run_s, abs=0.11)
    assert info.metadata["carma"]["scenario"] == "platoon"
    text = format_info(info)
    assert "/veh1/environment/host_state" in text and "carma_msgs/msg/HostState" in text


def test_csv_time_series_matches_the_session_report(platoon_recording, tmp_path, capsys):
    bag, report, _summary = platoon_recording
    out = tmp_path / "csv"
    assert main(["bag", "export", str(bag), "--csv", str(out)]) == 0
    files = sorted(p.name for p in out.glob("*.csv"))
    assert files == sorted(f"{v}.csv" for v in report["vehicles"])
    run_s = report["sim_time_s"]
    steps = round(run_s / report["step_s"])
    rows = {}
    for vid in report["vehicles"]:
        with (out / f"{vid}.csv").open(newline="") as f:
            rows[vid] = list(csv.DictReader(f))
        r = rows[vid]
        assert len(r) == steps
        assert float(r[0]["time_s"]) == pytest.approx(report["step_s"])
        assert float(r[-1]["time_s"]) == pytest.approx(run_s)
        v = report["vehicles"][vid]
        # distance: the first row is after one step, so add that step's travel
        dist = float(r[-1]["downtrack_m"]) - float(r[0]["downtrack_m"]) + float(r[0]["speed_mps"]) * report["step_s"]
        assert dist == pytest.approx(v["distance_m"], rel=0.01)
        mean_speed = sum(float(x["speed_mps"]) for x in r) / len(r)
        assert mean_speed == pytest.approx(v["mean_speed_mps"], rel=0.01)
    # gaps: the follower's leader and gap follow from the leader's own row
    follower = next(v for v in sorted(rows) if rows[v][-1]["leader"] in rows)
    veh1 = rows[follower][-1]
    leader = rows[veh1["leader"]][-1]
    length = next(m for _t, _s, m in BagReader(bag).decoded(["/sim/world_state"])).vehicles[0].length_m
    assert float(veh1["gap_m"]) == pytest.approx(float(leader["downtrack_m"]) - length - float(veh1["downtrack_m"]),
                                                 abs=1e-5)
    assert float(veh1["time_gap_s"]) == pytest.approx(float(veh1["gap_m"]) / float(veh1["speed_mps"]), rel=1e-5)
    assert rows["veh1"][-1]["guidance_state"] == report["vehicles"]["veh1"]["guidance_final_state"]
    assert rows["veh1"][-1]["cmd_speed_mps"] != "" and rows["veh1"][-1]["plugin"] != ""
    pandas = pytest.importorskip("pandas")
    frame = pandas.read_csv(out / "veh1.csv")
    assert len(frame) == steps and math.isclose(frame["speed_mps"].mean(), mean_speed, rel_tol=0, abs_tol=1e-3)


def test_playback_publishes_every_message_at_its_pace(tmp_path):
    from carma.bag.player import BagPlayer
    from carma.core import Context
    from carma.core.node import Node

    path = _known_recording(tmp_path / "p.mcap")
    ctx = Context.simulated(seed=1, rosout=False)
    got = []
    listener = ctx.add_node(Node, "listener", "/")
    listener.create_subscription(carma_msgs.GuidanceState, "/veh1/guidance/state",
                                 lambda m: got.append((ctx.now(), m.state_name)))
    player = ctx.add_node(BagPlayer, "bag_player", "/", None, reader=BagReader(path), rate=2.0)
    end = player.schedule()
    assert end == pytest.approx(4.9 / 2.0)
    ctx.spin_until(end + 0.01)
    assert len(got) == 50 and got[0] == (0.0, "ENGAGED")
    assert got[10][0] == pytest.approx(0.5)  # 1 s of recording in 0.5 s at rate 2
    assert player.result.published == 55 and player.result.topics["/rosout"] == 5
    ctx.shutdown()


def test_zenoh_recorder_records_another_process_topics(tmp_path, capsys):
    """``carma bag record`` over loopback Zenoh: the samples' CDR and types as published."""
    import socket
    import threading
    import time

    from carma.core.transport.zenoh import ZenohTransport

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    system = ZenohTransport(listen=[endpoint], connect=[])
    publish = system.advertise("/veh9/guidance/state", carma_msgs.GuidanceState)
    stop = threading.Event()

    def talk() -> None:
        k = 0
        while not stop.is_set():
            publish(carma_msgs.GuidanceState(state_name=f"S{k}", planning_failures=k))
            k += 1
            time.sleep(0.02)

    thread = threading.Thread(target=talk, daemon=True)
    thread.start()
    out = tmp_path / "live.mcap"
    try:
        assert main(["bag", "record", str(out), "/veh9/*", "--duration", "1.5", "--connect", endpoint]) == 0
    finally:
        stop.set()
        thread.join()
        system.close()
    assert "recorded" in capsys.readouterr().out
    decoded = [m for _t, _s, m in BagReader(out).decoded()]
    assert len(decoded) >= 20
    ks = [m.planning_failures for m in decoded]
    assert ks == list(range(ks[0], ks[0] + len(ks)))  # none lost, in order
    assert BagReader(out).read_metadata()["carma"]["time_source"] == "wall"
    assert msgs.typename_of(decoded[0]) == "carma_msgs/msg/GuidanceState"
