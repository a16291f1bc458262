"""Route segments keep their lane constants once; lane look-ups give what the properties define.

``RouteSegment.lane_index`` / ``in_bounds`` / ``lane_center_crosstrack_m`` / ``right_edge_at``
run for every position located on the route (host, objects, planned paths), so they read
constants kept at construction instead of walking the property chain each call.  Here they
are held, bit for bit, to the definitions written with the public properties
(``right_edge_crosstrack_m``, ``reference_shift_lanes``, ``lane_width_m``, the bounds), on
every shipped route, including the lane-crossing segments of ``freeway_onramp_lane0``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from carma.environment.route import RouteError, load_route_file

ROUTES = Path(__file__).resolve().parents[2] / "src" / "carma" / "data" / "routes"


@pytest.mark.parametrize("route_file", sorted(p.name for p in ROUTES.glob("*.yaml")))
def test_lane_lookups_follow_the_property_definitions(route_file: str) -> None:
    route = load_route_file(ROUTES / route_file)
    rng = np.random.default_rng(11)
    for seg in route.segments:
        along = np.concatenate([rng.uniform(-20.0, seg.length_m + 20.0, 150), [0.0, seg.length_m]])
        for sd, ct in zip(along.tolist(), rng.normal(0.0, 8.0, along.size).tolist()):
            shift_m = seg.reference_shift_lanes(sd) * seg.lane_width_m
            right = seg.right_edge_crosstrack_m - shift_m
            k = math.floor((ct - right) / seg.lane_width_m)
            assert seg.right_edge_at(sd) == right
            assert seg.lane_index(ct, sd) == (k if 0 <= k < seg.lane_count else -1)
            assert seg.in_bounds(ct, sd) == (seg.min_crosstrack_m - shift_m <= ct <= seg.max_crosstrack_m - shift_m)
            for lane in range(seg.lane_count):
                assert seg.lane_center_crosstrack_m(lane, sd) == right + (lane + 0.5) * seg.lane_width_m
        with pytest.raises(RouteError, match="lanes"):
            seg.lane_center_crosstrack_m(seg.lane_count)


def test_a_lane_crossing_segment_is_covered() -> None:
    route = load_route_file(ROUTES / "freeway_onramp_lane0.yaml")
    assert any(seg.reference_shift_lanes(seg.length_m) != 0.0 for seg in route.segments)


@pytest.mark.parametrize("route_file", ["freeway_long.yaml", "test_track.yaml"])
def test_segment_at_is_searchsorted_right(route_file: str) -> None:
    line = load_route_file(ROUTES / route_file).polyline
    cum = line.cumulative_m
    rng = np.random.default_rng(2)
    for d in np.concatenate([rng.uniform(-100.0, line.length_m + 100.0, 2000), cum, [-0.0]]).tolist():
        i = int(np.searchsorted(cum, d, side="right")) - 1
        assert line.segment_at(d) == min(max(i, 0), line.segment_count - 1)
