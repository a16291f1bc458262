"""The recorder and its MCAP writer: content, chunk bounds, filters, readability at all times."""

from __future__ import annotations

import io

import pytest
from mcap.reader import NonSeekingReader, make_reader

from carma import msgs
from carma.bag import BagError, BagReader, Recorder
from carma.bag.mcap_writer import McapWriter
from carma.bag.recorder import TopicFilter
from carma.msgs import carma_msgs

STATE = "carma_msgs/msg/GuidanceState"


def _state(i: int):
    return carma_msgs.GuidanceState(state=3, state_name=f"S{i}", horizon_m=float(i))


def test_messages_round_trip_with_schemas_and_summary(tmp_path):
    path = tmp_path / "a.mcap"
    with Recorder(path, flush_thread=False) as rec:
        for i in range(25):
            rec.write("/veh1/guidance/state", _state(i), 0.1 * i)
        rec.write("/rosout", carma_msgs.Log(level=20, name="/n", msg="hello"), 2.5)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 26
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas[STATE].encoding == "ros2msg"
        text = schemas[STATE].data.decode()
        assert text.startswith("# Guidance state") and "\nMSG: std_msgs/Header\n" in text
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels["/veh1/guidance/state"].message_encoding == "cdr"
        got = [(c.topic, m.log_time) for _s, c, m in reader.iter_messages()]
    assert got[0] == ("/veh1/guidance/state", 0) and got[-1] == ("/rosout", 2_500_000_000)
    decoded = list(BagReader(path).decoded(["/veh1/guidance/state"]))
    assert [m.state_name for _t, _s, m in decoded] == [f"S{i}" for i in range(25)]
    assert decoded[7][1] == pytest.approx(0.7)


def test_chunks_span_at_most_the_chunk_duration(tmp_path):
    path = tmp_path / "c.mcap"
    with Recorder(path, chunk_duration_s=0.5, flush_thread=False) as rec:
        for i in range(100):
            rec.write("/x", _state(i), 0.05 * i)  # 5 s of recorded time
    with path.open("rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 10
    assert max(c.message_end_time - c.message_start_time for c in chunks) < 500_000_000


def test_file_is_complete_after_every_chunk_before_close(tmp_path):
    path = tmp_path / "open.mcap"
    rec = Recorder(path, chunk_duration_s=1.0, flush_thread=False)
    for i in range(30):
        rec.write("/x", _state(i), 0.1 * i)  # chunks close at 1.0 and 2.0 s
    data = path.read_bytes()  # the recorder is still open: no summary yet
    got = [m.log_time for _s, _c, m in NonSeekingReader(io.BytesIO(data)).iter_messages()]
    assert got == [i * 100_000_000 for i in range(20)]
    info = BagReader(path).info()
    assert not info.truncated and not info.has_summary and info.messages == 20
    rec.close()
    assert BagReader(path).info().messages == 30


def test_wall_clock_flush_thread_bounds_a_quiet_chunk(tmp_path):
    import time

    path = tmp_path / "quiet.mcap"
    rec = Recorder(path, chunk_wall_s=0.2)
    rec.write("/x", _state(1), 1.0)
    deadline = time.monotonic() + 2.0
    while BagReader(path).info().messages == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert BagReader(path).info().messages == 1  # flushed by the thread, no further message needed
    rec.close()


def test_topic_filter_globs_and_excludes():
    f = TopicFilter(["/veh1/*", "sim/world_state"], exclude=["*/tf*"])
    assert f("/veh1/guidance/state") and f("/sim/world_state")
    assert not f("/veh1/tf") and not f("/veh2/guidance/state")
    assert TopicFilter()("/anything")
    with pytest.raises(BagError, match="empty pattern"):
        TopicFilter([" "])


def test_recorder_records_only_selected_topics(tmp_path):
    path = tmp_path / "sel.mcap"
    with Recorder(path, topics=["*/guidance/*"], flush_thread=False) as rec:
        rec.write("/veh1/guidance/state", _state(1), 0.0)
        rec.write("/veh1/environment/x", _state(2), 0.1)
    assert [t.topic for t in BagReader(path).info().topics] == ["/veh1/guidance/state"]


def test_bad_arguments_are_one_line_errors(tmp_path):
    with pytest.raises(BagError, match="chunk_duration_s must be in"):
        Recorder(tmp_path / "x.mcap", chunk_duration_s=2.0)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "f").write_text("x")
    with pytest.raises(BagError, match="not an empty directory"):
        Recorder(tmp_path / "taken")
    with pytest.raises(BagError, match="no such recording"):
        BagReader(tmp_path / "missing.mcap")
    (tmp_path / "bad.mcap").write_bytes(b"not mcap at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(tmp_path / "bad.mcap")
    with pytest.raises(ValueError, match="compression 'lz9'"):
        McapWriter(tmp_path / "w.mcap", compression="lz9")


def test_log_times_never_go_back(tmp_path):
    path = tmp_path / "t.mcap"
    with Recorder(path, flush_thread=False) as rec:
        data = msgs.serialize(_state(0))
        rec.write_raw("/x", STATE, data, 2_000)
        rec.write_raw("/x", STATE, data, 1_000)  # a wall clock stepped back
    assert [m.log_time_ns for m in BagReader(path).messages()] == [2_000, 2_000]


def test_in_process_tap_records_what_a_context_publishes(tmp_path):
    from carma.core import Context
    from carma.core.node import Node

    path = tmp_path / "ctx.mcap"
    ctx = Context.simulated(seed=1)
    rec = Recorder(path, flush_thread=False)
    rec.attach(ctx.transport)
    node = ctx.add_node(Node, "talker", "/veh1")
    pub = node.create_publisher(carma_msgs.GuidanceState, "guidance/state")
    node.create_timer(0.1, lambda: pub.publish(_state(int(round(node.now() * 10)))))
    node.log.info("hello")
    ctx.spin_for(1.0)
    ctx.shutdown()
    rec.close()
    info = {t.topic: t for t in BagReader(path).info().topics}
    assert info["/veh1/guidance/state"].count == 10
    assert info["/veh1/guidance/state"].rate_hz == pytest.approx(10.0)
    assert info["/rosout"].count == 1
    times = [m.log_time_ns for m in BagReader(path).messages(["/veh1/guidance/state"])]
    assert times == [k * 100_000_000 for k in range(1, 11)]
