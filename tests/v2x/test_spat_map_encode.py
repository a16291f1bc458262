"""SPAT and MAP from the platform's messages to UPER bytes and back."""

from __future__ import annotations

import numpy as np
import pytest

from carma.environment.v2x import J2735Codec, spat_map
from carma.environment.v2x.errors import ConversionError
from carma.msgs import carma_msgs


@pytest.fixture(scope="module")
def codec() -> J2735Codec:
    return J2735Codec()


def _spat() -> carma_msgs.Spat:
    inter = carma_msgs.SpatIntersection(intersection_id=1001, revision=3, minute_of_year=5,
                                        minute_of_year_known=True, timestamp_ms=1234, timestamp_known=True)
    inter.signals.append(carma_msgs.SpatSignal(signal_group=2, event_state="protected-Movement-Allowed",
                                               min_end_s=12.3, min_end_known=True, max_end_s=40.0,
                                               max_end_known=True, likely_end_s=20.0, likely_end_known=True))
    inter.signals.append(carma_msgs.SpatSignal(signal_group=4, event_state="stop-And-Remain",
                                               min_end_s=3599.9, min_end_known=True))
    return carma_msgs.Spat(intersections=[inter])


def test_spat_round_trips_through_uper(codec):
    data = codec.encode({"messageId": 19, "value": spat_map.spat_to_raw(_spat())})
    assert data[:2] == b"\x00\x13"
    back = spat_map.spat_from_raw(codec.decode(data)["value"], 0.0)
    inter = back.intersections[0]
    assert (inter.intersection_id, inter.revision, inter.minute_of_year, inter.timestamp_ms) == (1001, 3, 5, 1234)
    g2, g4 = inter.signals
    assert g2.event_state == "protected-Movement-Allowed"
    assert (g2.min_end_s, g2.max_end_s, g2.likely_end_s) == pytest.approx((12.3, 40.0, 20.0))
    assert g4.min_end_s == pytest.approx(3599.9) and not g4.max_end_known and not g4.likely_end_known


def test_spat_refuses_what_it_cannot_say():
    bad = _spat()
    bad.intersections[0].signals[0].event_state = "green"
    with pytest.raises(ConversionError, match="MovementPhaseState"):
        spat_map.spat_to_raw(bad)
    with pytest.raises(ConversionError, match="at least one intersection"):
        spat_map.spat_to_raw(carma_msgs.Spat())
    assert spat_map.time_mark(3600.0) == 0 and spat_map.time_mark(12.34) == 123


def test_map_round_trips_and_picks_the_smallest_node_form(codec):
    inter = carma_msgs.MapIntersection(intersection_id=1001, revision=1, ref_latitude_deg=38.9613170,
                                       ref_longitude_deg=-77.1492418, ref_elevation_m=95.0,
                                       ref_elevation_known=True, lane_width_m=3.5)
    inter.lanes.append(carma_msgs.MapLane(
        lane_id=1, ingress_approach=1, is_vehicle_lane=True, x_m=np.array([1.72, -54.3]),
        y_m=np.array([0.3, -246.6]), connecting_lanes=np.array([100], dtype=np.uint8),
        signal_groups=np.array([2], dtype=np.uint8)))
    raw = spat_map.map_to_raw(carma_msgs.Map(intersections=[inter]), 4)
    nodes = raw["intersections"][0]["laneSet"][0]["nodeList"]["nodes"]
    assert list(nodes[0]["delta"]) == ["node-XY1"] and list(nodes[1]["delta"]) == ["node-XY6"]
    back = spat_map.map_from_raw(codec.decode(codec.encode({"messageId": 18, "value": raw}))["value"], 0.0)
    lane = back.intersections[0].lanes[0]
    assert lane.x_m == pytest.approx([1.72, -54.3]) and lane.y_m == pytest.approx([0.3, -246.6])
    assert list(lane.signal_groups) == [2] and lane.ingress_approach == 1 and lane.is_vehicle_lane
    assert back.intersections[0].ref_latitude_deg == pytest.approx(38.961317)
    inter.lanes[0].x_m = np.array([0.0, 400.0])
    with pytest.raises(ConversionError, match="327.67"):
        spat_map.map_to_raw(carma_msgs.Map(intersections=[inter]))
