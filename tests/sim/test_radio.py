"""Radio channel: DSRC broadcast (range, loss, latency, degradation) and cellular links."""

import math

import pytest

from carma.sim.errors import RadioError
from carma.sim.radio import (
    CHANNEL_CELLULAR,
    CHANNEL_DSRC,
    CellularConfig,
    Degradation,
    DsrcConfig,
    Frame,
    RadioChannel,
)
from carma.sim.rng import RngStreams

N_FRAMES = 4000


def _dsrc_ratio(distance_m, seed=1, frames=N_FRAMES, **cfg):
    ch = RadioChannel(RngStreams(seed), DsrcConfig(**cfg))
    positions = {"tx": (0.0, 0.0), "rx": (distance_m, 0.0)}
    got = 0
    for k in range(frames):
        got += len(ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), k * 0.1, positions))
    return got / frames, ch


def _within(ratio, p_success, frames=N_FRAMES):
    sigma = math.sqrt(max(p_success * (1 - p_success), 1e-12) / frames)
    return abs(ratio - p_success) <= 4.0 * sigma + 1e-9


@pytest.mark.parametrize("distance_m", [0.0, 100.0, 200.0, 250.0, 290.0])
def test_dsrc_delivery_ratio_follows_distance_model(distance_m):
    ratio, ch = _dsrc_ratio(distance_m, base_loss=0.0, distance_loss_exponent=4.0)
    expected = 1.0 - (distance_m / 300.0) ** 4
    assert _within(ratio, expected), (ratio, expected)


@pytest.mark.parametrize("base_loss", [0.0, 0.1, 0.3, 0.7])
def test_dsrc_delivery_ratio_follows_base_loss(base_loss):
    ratio, _ = _dsrc_ratio(50.0, base_loss=base_loss, distance_loss_exponent=6.0)
    expected = (1.0 - base_loss) * (1.0 - (50.0 / 300.0) ** 6)
    assert _within(ratio, expected), (ratio, expected)


@pytest.mark.parametrize("distance_m, range_m", [(301.0, 300.0), (150.1, 150.0), (500.0, 450.0)])
def test_dsrc_nothing_beyond_range(distance_m, range_m):
    ratio, ch = _dsrc_ratio(distance_m, frames=200, range_m=range_m, distance_loss_exponent=0.0)
    assert ratio == 0.0
    assert ch.stats.lost[CHANNEL_DSRC] == 0  # out of range is not a reception attempt


def test_dsrc_latency_within_configured_bounds():
    ch = RadioChannel(RngStreams(2), DsrcConfig(latency_s=0.01, jitter_s=0.005,
                                                distance_loss_exponent=0.0))
    positions = {"tx": (0.0, 0.0), "a": (10.0, 0.0)}
    delays = [d.time_s - 1.0 for d in (ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), 1.0, positions)
                                       for _ in range(500)) for d in d]
    assert min(delays) >= 0.01 and max(delays) <= 0.015
    assert max(delays) - min(delays) > 0.004  # jitter is used


def test_dsrc_broadcast_reaches_every_node_in_range_but_not_the_sender():
    ch = RadioChannel(RngStreams(1), DsrcConfig(distance_loss_exponent=0.0))
    positions = {"tx": (0.0, 0.0), "a": (50.0, 0.0), "b": (0.0, -200.0), "far": (400.0, 0.0)}
    ch.transmit(Frame(CHANNEL_DSRC, "tx", b"hello", psid=0x20), 0.0, positions)
    due = ch.due(1.0)
    assert sorted(d.receiver_id for d in due) == ["a", "b"]
    assert all(d.frame.payload == b"hello" and d.frame.psid == 0x20 for d in due)


def test_due_returns_deliveries_in_time_order_and_only_when_due():
    ch = RadioChannel(RngStreams(1), DsrcConfig(latency_s=0.05, jitter_s=0.0,
                                                distance_loss_exponent=0.0))
    positions = {"tx": (0.0, 0.0), "a": (50.0, 0.0)}
    ch.transmit(Frame(CHANNEL_DSRC, "tx", b"1"), 0.0, positions)
    ch.transmit(Frame(CHANNEL_DSRC, "tx", b"2"), 0.01, positions)
    assert ch.due(0.049) == []
    assert [d.frame.payload for d in ch.due(0.1)] == [b"1", b"2"]


def test_radio_degradation_adds_loss_only_inside_its_window():
    ch = RadioChannel(RngStreams(5), DsrcConfig(distance_loss_exponent=0.0))
    ch.add_degradation(Degradation(10.0, 20.0, extra_loss=0.5))
    positions = {"tx": (0.0, 0.0), "rx": (10.0, 0.0)}
    before = sum(len(ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), 5.0, positions)) for _ in range(2000))
    inside = sum(len(ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), 15.0, positions)) for _ in range(2000))
    after = sum(len(ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), 20.0, positions)) for _ in range(2000))
    assert before == 2000 and after == 2000
    assert _within(inside / 2000, 0.5, 2000)


def test_radio_degradation_shrinks_range_for_named_nodes_only():
    ch = RadioChannel(RngStreams(5), DsrcConfig(distance_loss_exponent=0.0))
    ch.add_degradation(Degradation(0.0, 100.0, range_scale=0.5, nodes=frozenset({"a"})))
    positions = {"tx": (0.0, 0.0), "a": (200.0, 0.0), "b": (0.0, 200.0)}
    got = ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), 1.0, positions)
    assert [d.receiver_id for d in got] == ["b"]


def test_radio_degradation_adds_latency():
    ch = RadioChannel(RngStreams(5), DsrcConfig(latency_s=0.002, jitter_s=0.0,
                                                distance_loss_exponent=0.0))
    ch.add_degradation(Degradation(0.0, 100.0, extra_latency_s=0.2, channel="dsrc"))
    got = ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), 1.0, {"tx": (0.0, 0.0), "a": (1.0, 0.0)})
    assert got[0].time_s == pytest.approx(1.202)


def test_adding_a_node_does_not_change_what_others_hear():
    def outcomes(extra_node):
        ch = RadioChannel(RngStreams(9), DsrcConfig(base_loss=0.3))
        positions = {"tx": (0.0, 0.0), "a": (100.0, 0.0)}
        if extra_node:
            positions["new"] = (50.0, 5.0)
        return [len([d for d in ch.transmit(Frame(CHANNEL_DSRC, "tx", b"x"), k * 0.1, positions)
                     if d.receiver_id == "a"]) for k in range(300)]
    assert outcomes(False) == outcomes(True)


CELL = CellularConfig(setup_delay_s=3.0, setup_jitter_s=0.0, latency_s=0.06, jitter_s=0.0)


def test_cellular_first_use_waits_for_connection_setup():
    ch = RadioChannel(RngStreams(1), cellular=CELL)
    positions = {"a": (0.0, 0.0), "b": (5000.0, 0.0)}  # far beyond DSRC range
    first = ch.transmit(Frame(CHANNEL_CELLULAR, "a", b"1", target_id="b"), 10.0, positions)
    queued = ch.transmit(Frame(CHANNEL_CELLULAR, "a", b"2", target_id="b"), 11.0, positions)
    later = ch.transmit(Frame(CHANNEL_CELLULAR, "a", b"3", target_id="b"), 20.0, positions)
    assert first[0].time_s == pytest.approx(13.06)
    assert queued[0].time_s == pytest.approx(13.06)
    assert later[0].time_s == pytest.approx(20.06)
    assert ch.cellular_ready_time("b", "a") == pytest.approx(13.0)


def test_cellular_connection_is_shared_by_both_directions():
    ch = RadioChannel(RngStreams(1), cellular=CELL)
    positions = {"a": (0.0, 0.0), "b": (10.0, 0.0)}
    ch.transmit(Frame(CHANNEL_CELLULAR, "a", b"1", target_id="b"), 0.0, positions)
    reply = ch.transmit(Frame(CHANNEL_CELLULAR, "b", b"2", target_id="a"), 5.0, positions)
    assert reply[0].time_s == pytest.approx(5.06)


def test_cellular_is_reliable_and_in_order_with_jitter():
    ch = RadioChannel(RngStreams(3), cellular=CellularConfig(setup_delay_s=1.0, latency_s=0.05,
                                                             jitter_s=0.2))
    positions = {"a": (0.0, 0.0), "b": (10.0, 0.0)}
    for k in range(200):
        ch.transmit(Frame(CHANNEL_CELLULAR, "a", bytes([k]), target_id="b"), 2.0 + 0.01 * k, positions)
    got = ch.due(100.0)
    assert [d.frame.payload[0] for d in got] == list(range(200))


@pytest.mark.parametrize("loss", [0.1, 0.5])
def test_cellular_configured_loss(loss):
    ch = RadioChannel(RngStreams(4), cellular=CellularConfig(loss=loss))
    positions = {"a": (0.0, 0.0), "b": (10.0, 0.0)}
    got = sum(len(ch.transmit(Frame(CHANNEL_CELLULAR, "a", b"x", target_id="b"), 5.0, positions))
              for _ in range(N_FRAMES))
    assert _within(got / N_FRAMES, 1.0 - loss)


def test_cellular_without_target_is_an_error():
    ch = RadioChannel(RngStreams(1))
    with pytest.raises(RadioError, match="no target_id"):
        ch.transmit(Frame(CHANNEL_CELLULAR, "a", b"x"), 0.0, {"a": (0.0, 0.0)})


def test_frames_to_unknown_nodes_are_counted_undeliverable():
    ch = RadioChannel(RngStreams(1))
    ch.transmit(Frame(CHANNEL_CELLULAR, "a", b"x", target_id="ghost"), 0.0, {"a": (0.0, 0.0)})
    ch.transmit(Frame(CHANNEL_DSRC, "ghost", b"x"), 0.0, {"a": (0.0, 0.0)})
    assert ch.stats.undeliverable == 2


@pytest.mark.parametrize("kwargs", [{"range_m": 0.0}, {"base_loss": 1.5}, {"latency_s": -1.0}])
def test_invalid_dsrc_config_rejected(kwargs):
    with pytest.raises(RadioError, match=next(iter(kwargs))):
        DsrcConfig(**kwargs)
