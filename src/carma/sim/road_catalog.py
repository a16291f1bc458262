"""The shipped roads: the catalog scenarios name with ``road:``, and their route files.

Every road here is a :class:`carma.sim.roads.Road` (the model: lanes, speed zones, ramps,
signals, geodetic placement, route waypoints); :func:`get_road` finds one by name and
:func:`write_route_files` regenerates the shipped route files under ``data/routes`` from
them (``python -m carma.sim.make_routes``).
"""

from __future__ import annotations

from pathlib import Path

from carma.environment.geometry import GeoPoint
from carma.sim.errors import RoadError
from carma.sim.roads import (
    MPH_TO_MPS,
    ROUTES_DIR,
    SIGNAL_GREEN,
    SIGNAL_RED,
    SIGNAL_YELLOW,
    Lane,
    Road,
    SignalGroup,
    SignalPhase,
    SignalPlan,
    route_document,
    route_file_text,
)

__all__ = ["ROADS", "get_road", "shipped_routes", "write_route_files"]


_FREEWAY_LIMIT = 65 * MPH_TO_MPS
_ARTERIAL_LIMIT = 40 * MPH_TO_MPS

FREEWAY_STRAIGHT = Road(
    name="freeway_straight",
    description="Straight three-lane freeway, 3 km, heading 060, 65 mph",
    road_type="freeway",
    reference=(GeoPoint(38.9525000, -77.1500000, 90.0), GeoPoint(38.9660079, -77.1200226, 90.0)),
    lane_width_m=3.7,
    lanes=tuple(Lane(i, 0.0, 3000.0, _FREEWAY_LIMIT) for i in range(3)),
    route_lane=1,
)

# Speed limits that change along the road (the cruise scenario): 65, 50, 60, 40 mph.
_ZONES = ((800.0, 50 * MPH_TO_MPS), (1600.0, 60 * MPH_TO_MPS), (2400.0, 40 * MPH_TO_MPS))

FREEWAY_SPEED_ZONES = Road(
    name="freeway_speed_zones",
    description="Straight two-lane freeway, 3.3 km, heading 045, speed limit 65 mph, then 50 mph "
                "from 800 m, 60 mph from 1600 m and 40 mph from 2400 m; the shipped route ends at 3 km",
    road_type="freeway",
    reference=(GeoPoint(38.9700000, -77.1000000, 70.0), GeoPoint(38.9910100, -77.0730500, 70.0)),
    lane_width_m=3.7,
    lanes=tuple(Lane(i, 0.0, 3300.0, _FREEWAY_LIMIT, speed_zones=_ZONES) for i in range(2)),
    route_lane=0,
    route_end_m=3000.0,
)

FREEWAY_ONRAMP = Road(
    name="freeway_onramp",
    description="Two-lane freeway, 2 km, with an on-ramp joining at 400 m and a "
                "300 m merge zone (acceleration lane 0 ends at 700 m)",
    road_type="freeway",
    reference=(GeoPoint(38.9400000, -77.1700000, 80.0), GeoPoint(38.9384276, -77.1470201, 80.0)),
    lane_width_m=3.7,
    lanes=(
        Lane(0, 0.0, 700.0, _FREEWAY_LIMIT, ramp_offset_m=30.0, taper_end_m=400.0,
             change_from_m=400.0, enter_allowed=False, ramp_speed_limit_mps=45 * MPH_TO_MPS),
        Lane(1, 0.0, 2000.0, _FREEWAY_LIMIT),
        Lane(2, 0.0, 2000.0, _FREEWAY_LIMIT),
    ),
    route_lane=1,
)

ARTERIAL_SIGNAL = Road(
    name="arterial_signal",
    description="Two-lane arterial, 900 m, heading 350, 40 mph, signalized intersection "
                "with its stop line at 600 m",
    road_type="arterial",
    reference=(GeoPoint(38.9560000, -77.1480000, 95.0), GeoPoint(38.9639839, -77.1498032, 95.0)),
    lane_width_m=3.5,
    lanes=tuple(Lane(i, 0.0, 900.0, _ARTERIAL_LIMIT) for i in range(2)),
    signals=(
        SignalPlan(
            intersection_id=1001,
            name="arterial_signal_1",
            groups=(SignalGroup(2, (0, 1), 600.0), SignalGroup(4, (), 600.0)),
            phases=(
                SignalPhase(30.0, ((2, SIGNAL_GREEN), (4, SIGNAL_RED))),
                SignalPhase(4.0, ((2, SIGNAL_YELLOW), (4, SIGNAL_RED))),
                SignalPhase(2.0, ((2, SIGNAL_RED), (4, SIGNAL_RED))),
                SignalPhase(20.0, ((2, SIGNAL_RED), (4, SIGNAL_GREEN))),
                SignalPhase(4.0, ((2, SIGNAL_RED), (4, SIGNAL_YELLOW))),
                SignalPhase(2.0, ((2, SIGNAL_RED), (4, SIGNAL_RED))),
            ),
        ),
    ),
)

FREEWAY_LONG = Road(
    name="freeway_long",
    description="Straight two-lane freeway, 6 km, heading 075, 65 mph (long platoon runs)",
    road_type="freeway",
    reference=(GeoPoint(38.9300000, -77.2000000, 85.0), GeoPoint(38.9439693, -77.1331498, 85.0)),
    lane_width_m=3.7,
    lanes=tuple(Lane(i, 0.0, 6000.0, _FREEWAY_LIMIT) for i in range(2)),
    route_lane=0,
)

# A congested bottleneck (speed harmonization): the right lane closes at a work zone.
FREEWAY_LANE_DROP = Road(
    name="freeway_lane_drop",
    description="Straight two-lane freeway, 3.3 km, heading 045, 65 mph; the right lane (0) closes "
                "at 2400 m where a 45 mph work zone starts; the shipped "
                "route (lane 1) ends at 3 km",
    road_type="freeway",
    reference=(GeoPoint(38.9750000, -77.0950000, 70.0), GeoPoint(38.9960100, -77.0680500, 70.0)),
    lane_width_m=3.7,
    lanes=(
        Lane(0, 0.0, 2400.0, _FREEWAY_LIMIT, change_from_m=0.0),
        Lane(1, 0.0, 3300.0, _FREEWAY_LIMIT, speed_zones=((2400.0, 45 * MPH_TO_MPS),)),
    ),
    route_lane=1,
    route_end_m=3000.0,
)

# A closed test track for the rear-end matrix: straight, 3 lanes, 80 mph (35.8 m/s), so
# host speeds up to the car's 35 m/s can be run (the freeways stop at 65 mph = 29 m/s).
TEST_TRACK = Road(
    name="test_track",
    description="Straight three-lane test track, 3 km, heading 090, 80 mph (safety matrix up to 35 m/s)",
    road_type="freeway",
    reference=(GeoPoint(38.9000000, -77.2500000, 80.0), GeoPoint(38.8999949, -77.2154176, 80.0)),
    lane_width_m=3.7,
    lanes=tuple(Lane(i, 0.0, 3000.0, 80 * MPH_TO_MPS) for i in range(3)),
    route_lane=1,
)

# The Integrated Highway Prototype (issue 12, scenario ihp): a two-lane freeway with an on-ramp
# and a 40 mph work zone from 2200 m that a speed harmonization server manages.  The ramp (lane
# 0) runs beside the freeway behind a barrier until 1000 m (45 mph to 900 m; no lane change out
# of it before 1000 m, none into it ever), then is an acceleration lane to 1400 m.  Unlike freeway_onramp's
# ramp it is on the roadbed from the start, so the freeway's lanes keep their numbers (1 and 2)
# up to the ramp's end: the platform numbers lanes from the rightmost one present, and a lane
# appearing on the right would renumber them under a CARMA platoon's feet.  The shipped route
# follows lane 1.
FREEWAY_IHP = Road(
    name="freeway_ihp",
    description="Two-lane freeway, 3 km, heading 090, with an on-ramp beside it (lane 0, behind a "
                "barrier until 1000 m, then an acceleration lane to 1400 m) and a 40 mph work zone from 2200 m",
    road_type="freeway",
    reference=(GeoPoint(38.9200000, -77.2200000, 75.0), GeoPoint(38.9200000, -77.1854079, 75.0)),
    lane_width_m=3.7,
    lanes=(
        Lane(0, 0.0, 1400.0, _FREEWAY_LIMIT, taper_end_m=900.0, change_from_m=1000.0, enter_allowed=False,
             ramp_speed_limit_mps=45 * MPH_TO_MPS),
        Lane(1, 0.0, 3000.0, _FREEWAY_LIMIT, speed_zones=((2200.0, 40 * MPH_TO_MPS),)),
        Lane(2, 0.0, 3000.0, _FREEWAY_LIMIT, speed_zones=((2200.0, 40 * MPH_TO_MPS),)),
    ),
    route_lane=1,
)

ROADS: dict[str, Road] = {r.name: r for r in (FREEWAY_STRAIGHT, FREEWAY_SPEED_ZONES, FREEWAY_ONRAMP,
                                              ARTERIAL_SIGNAL, FREEWAY_LONG, FREEWAY_LANE_DROP,
                                              TEST_TRACK, FREEWAY_IHP)}


def get_road(name: str) -> Road:
    """A shipped road by name."""
    try:
        return ROADS[name]
    except KeyError:
        raise RoadError(f"unknown road {name!r} (known: {', '.join(sorted(ROADS))})") from None


def shipped_routes() -> list[tuple[Road, int | None]]:
    """The (road, lane) pairs that have a shipped route file: every road's ``route_lane``,
    plus the acceleration lane of every road with an on-ramp."""
    out: list[tuple[Road, int | None]] = []
    for road in ROADS.values():
        out.append((road, None))
        out.extend((road, ln.index) for ln in road.lanes
                   if ln.ramp_offset_m > 0.0 or (ln.ramp_speed_limit_mps is not None and ln.end_m < road.length_m))
    return out


def write_route_files(directory: Path | None = None) -> list[Path]:
    """Write the route file of every :func:`shipped_routes` entry into ``directory``
    (default: ``src/carma/data/routes``) and return the paths written."""
    directory = ROUTES_DIR if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for road, lane in shipped_routes():
        doc = route_document(road, lane)
        path = directory / f"{doc['name']}.yaml"
        path.write_text(route_file_text(road, lane), encoding="utf-8")
        paths.append(path)
    return paths
