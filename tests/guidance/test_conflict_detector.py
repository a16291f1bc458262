"""Conflict detector: grid search with margins, expiry, handler notification, ECEF input."""

from __future__ import annotations

import numpy as np
import pytest

from carma.guidance.conflict_detector import (
    ConflictDetector,
    ConflictDetectorConfig,
    ConflictDetectorError,
    RoutePath,
    route_path_from_ecef,
)


def straight(t0: float, d0: float, speed: float, cross: float, n: int = 60, dt: float = 0.1) -> RoutePath:
    t = t0 + dt * np.arange(n)
    return RoutePath(t, d0 + speed * (t - t0), np.full(n, cross))


@pytest.fixture
def detector() -> ConflictDetector:
    det = ConflictDetector()
    det.set_host_path(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    return det


def test_same_lane_slower_leader_is_a_conflict(detector: ConflictDetector) -> None:
    # Leader 40 m ahead at 10 m/s: host (20 m/s) closes in 4 s, within the 6 s path.
    spaces = detector.add_mobility_path("lead", straight(0.0, 40.0, 10.0, 0.0), now=0.0)
    assert len(spaces) == 1
    space = spaces[0]
    assert space.vehicle_ids == ("lead",)
    # Host within 5 m of where the leader was up to 0.1 s earlier:
    # 20t - (40 + 10(t - 0.1)) >= -5  ->  t >= 3.4 s.
    assert space.start_time_s == pytest.approx(3.4, abs=1e-9)
    assert space.start_downtrack_m == pytest.approx(68.0)
    assert space.other_speed_mps == pytest.approx(10.0)


def test_adjacent_lane_is_not_a_conflict(detector: ConflictDetector) -> None:
    assert detector.add_mobility_path("side", straight(0.0, 0.0, 20.0, 3.7), now=0.0) == []


@pytest.mark.parametrize(
    ("cross_m", "expected"),
    [(1.2, 1), (1.25, 0), (-1.2, 1), (-1.25, 0)],
    ids=["crosstrack-at-margin", "crosstrack-near-miss", "neg-at-margin", "neg-near-miss"],
)
def test_crosstrack_margin(detector: ConflictDetector, cross_m: float, expected: int) -> None:
    assert len(detector.add_mobility_path("v", straight(0.0, 0.0, 20.0, cross_m), now=0.0)) == expected


@pytest.mark.parametrize(
    ("gap_m", "expected"),
    [(5.0, 1), (5.01, 0), (-5.0, 1), (-5.01, 0)],
    ids=["ahead-at-margin", "ahead-near-miss", "behind-at-margin", "behind-near-miss"],
)
def test_downtrack_margin(gap_m: float, expected: int) -> None:
    # Both stopped (so the time margin adds no reach), a constant gap.
    det = ConflictDetector()
    det.set_host_path(straight(0.0, 50.0, 0.0, 0.0), now=0.0)
    assert len(det.add_mobility_path("v", straight(0.0, 50.0 + gap_m, 0.0, 0.0), now=0.0)) == expected


def test_time_margin_extends_reach_of_moving_vehicles(detector: ConflictDetector) -> None:
    # At 20 m/s a point 0.1 s earlier is 2 m back: a 6 m gap is within 5 m + 0.1 s.
    assert len(detector.add_mobility_path("v", straight(0.0, 6.0, 20.0, 0.0), now=0.0)) == 1


@pytest.mark.parametrize(
    ("time_shift_s", "expected"),
    [(0.1, 1), (0.15, 0)],
    ids=["time-at-margin", "time-near-miss"],
)
def test_time_margin_on_crossing_paths(time_shift_s: float, expected: int) -> None:
    # Host stands still at downtrack 100; the other passes through a single point
    # (100, 0) at one instant.  Conflict only if the instants are within 0.1 s.
    det = ConflictDetector(ConflictDetectorConfig(margin_downtrack_m=0.5))
    host = RoutePath.from_points([(1.0, 100.0, 0.0)])
    det.set_host_path(host, now=0.0)
    other = RoutePath.from_points([(1.0 + time_shift_s, 100.0, 0.0)])
    assert len(det.add_mobility_path("v", other, now=0.0)) == expected


def test_same_place_different_time_is_not_a_conflict(detector: ConflictDetector) -> None:
    # The other vehicle occupies the host's places 2 s after the host has left them.
    assert detector.add_mobility_path("follow", straight(2.0, 0.0, 20.0, 0.0), now=0.0) == []


def test_handler_is_notified_on_neighbour_update() -> None:
    got = []
    det = ConflictDetector(handler=got.append)
    det.set_host_path(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    det.add_mobility_path("lead", straight(0.0, 40.0, 10.0, 0.0), now=0.0)
    assert len(got) == 1 and got[0][0].vehicle_ids == ("lead",)


def test_handler_is_notified_on_new_host_plan() -> None:
    got = []
    det = ConflictDetector(handler=got.append)
    det.add_mobility_path("lead", straight(0.0, 40.0, 10.0, 0.0), now=0.0)
    assert got == []  # no host plan yet
    det.set_host_path(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    assert len(got) == 1


def test_handler_not_called_without_conflict() -> None:
    got = []
    det = ConflictDetector(handler=got.append)
    det.set_host_path(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    det.add_mobility_path("side", straight(0.0, 0.0, 20.0, 3.7), now=0.0)
    assert got == []


def test_new_path_replaces_old_one_for_same_vehicle(detector: ConflictDetector) -> None:
    detector.add_mobility_path("v", straight(0.0, 40.0, 10.0, 0.0), now=0.0)
    detector.add_mobility_path("v", straight(0.0, 40.0, 10.0, 3.7), now=0.0)
    assert detector.conflicts(now=0.0) == []


def test_path_expires_after_its_last_point(detector: ConflictDetector) -> None:
    detector.add_mobility_path("lead", straight(0.0, 40.0, 10.0, 0.0), now=0.0)
    assert detector.stored_vehicle_ids(now=5.9) == ["lead"]
    assert detector.stored_vehicle_ids(now=6.1) == []


def test_explicit_expiry_wins_when_earlier(detector: ConflictDetector) -> None:
    detector.add_mobility_path("lead", straight(0.0, 40.0, 10.0, 0.0), now=0.0, expires_s=1.0)
    assert detector.conflicts(now=1.01) == []


def test_host_points_in_the_past_are_ignored(detector: ConflictDetector) -> None:
    # Same-speed follower 3 m behind: in conflict along the whole path, but at now=10 the
    # host path (0..5.9 s) is all in the past.
    detector.add_mobility_path("v", straight(0.0, -3.0, 20.0, 0.0, n=200), now=0.0)
    assert detector.conflicts(now=10.0) == []


def test_requested_path_is_kept_by_plan_and_removable(detector: ConflictDetector) -> None:
    detector.add_requested_path("plan-1", "lead", straight(0.0, 40.0, 10.0, 0.0), now=0.0)
    assert [s.vehicle_ids for s in detector.conflicts(now=0.0)] == [("lead",)]
    assert detector.remove_requested_path("plan-1") is True
    assert detector.conflicts(now=0.0) == []


def test_check_does_not_store(detector: ConflictDetector) -> None:
    assert len(detector.check(straight(0.0, 40.0, 10.0, 0.0), now=0.0, vehicle_id="x")) == 1
    assert detector.stored_vehicle_ids(now=0.0) == []


def test_two_separate_conflicts_give_two_spaces() -> None:
    det = ConflictDetector()
    det.set_host_path(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    # Passes through the host's positions at 1.0 s and 4.0 s only.
    other = RoutePath.from_points([(1.0, 20.0, 0.0), (4.0, 80.0, 0.0)])
    spaces = det.add_mobility_path("v", other, now=0.0)
    assert [round(s.start_time_s, 6) for s in spaces] == [0.9, 3.9]


def test_grid_search_matches_brute_force() -> None:
    rng = np.random.default_rng(7)
    cfg = ConflictDetectorConfig()
    det = ConflictDetector(cfg)
    host = RoutePath(np.sort(rng.uniform(0, 6, 300)), rng.uniform(0, 100, 300), rng.uniform(-4, 4, 300))
    other = RoutePath(np.sort(rng.uniform(0, 6, 300)), rng.uniform(0, 100, 300), rng.uniform(-4, 4, 300))
    det.set_host_path(host, now=0.0)
    det.add_mobility_path("v", other, now=0.0)
    hit = (
        (np.abs(host.downtrack_m[:, None] - other.downtrack_m[None, :]) <= cfg.margin_downtrack_m)
        & (np.abs(host.crosstrack_m[:, None] - other.crosstrack_m[None, :]) <= cfg.margin_crosstrack_m)
        & (np.abs(host.time_s[:, None] - other.time_s[None, :]) <= cfg.margin_time_s)
    ).any(axis=1)
    expected_runs = int(np.sum(hit[1:] & ~hit[:-1]) + hit[0])
    assert len(det.conflicts(now=0.0)) == expected_runs


def test_ecef_path_conversion_accumulates_offsets() -> None:
    def to_route(xyz):
        return (xyz[0] - 1000.0, xyz[1])

    path = route_path_from_ecef((1000.0, 0.5, 0.0), [(2.0, 0.0, 0.0), (2.0, 0.1, 0.0)], 10.0, to_route)
    assert path.time_s.tolist() == pytest.approx([10.0, 10.1, 10.2])
    assert path.downtrack_m.tolist() == pytest.approx([0.0, 2.0, 4.0])
    assert path.crosstrack_m.tolist() == pytest.approx([0.5, 0.5, 0.6])


def test_ecef_path_stops_at_unavailable_offset() -> None:
    path = route_path_from_ecef((0.0, 0.0, 0.0), [(1.0, 0, 0), (np.nan, 0, 0), (1.0, 0, 0)], 0.0,
                                lambda xyz: (xyz[0], xyz[1]))
    assert len(path) == 2


@pytest.mark.parametrize(
    "kwargs",
    [{"cell_downtrack_m": 0.0}, {"cell_time_s": -1.0}, {"margin_crosstrack_m": -0.1},
     {"margin_time_s": float("nan")}],
    ids=["zero-cell", "negative-cell", "negative-margin", "nan-margin"],
)
def test_bad_config_is_rejected(kwargs) -> None:
    with pytest.raises(ConflictDetectorError):
        ConflictDetectorConfig(**kwargs)


@pytest.mark.parametrize(
    "arrays",
    [([0.0, 1.0], [0.0], [0.0]), ([1.0, 0.0], [0.0, 0.0], [0.0, 0.0]), ([0.0], [np.inf], [0.0])],
    ids=["length-mismatch", "time-decreasing", "non-finite"],
)
def test_bad_route_path_is_rejected(arrays) -> None:
    with pytest.raises(ConflictDetectorError):
        RoutePath(*[np.asarray(a) for a in arrays])


def test_follower_closing_in_from_behind_is_flagged(detector: ConflictDetector) -> None:
    # Host 20 m/s from 0 m; a follower 20 m behind at 25 m/s reaches it from behind.
    spaces = detector.add_mobility_path("follower", straight(0.0, -20.0, 25.0, 0.0), now=0.0)
    assert len(spaces) == 1
    space = spaces[0]
    assert space.vehicle_ids == ("follower",) and space.behind_vehicle_ids == ("follower",)
    assert space.from_behind and space.ahead_vehicle_ids == ()
    assert space.other_downtrack_m < space.start_downtrack_m


def test_leader_ahead_is_not_flagged_as_behind(detector: ConflictDetector) -> None:
    spaces = detector.add_mobility_path("lead", straight(0.0, 40.0, 10.0, 0.0), now=0.0)
    assert spaces[0].behind_vehicle_ids == () and not spaces[0].from_behind
    assert spaces[0].ahead_vehicle_ids == ("lead",)
    assert spaces[0].other_downtrack_m > spaces[0].start_downtrack_m


def test_mixed_conflict_takes_the_speed_of_the_vehicle_ahead() -> None:
    # The host (20 m/s) closes on a 15 m/s leader while a 30 m/s follower closes on the host.
    det = ConflictDetector()
    det.set_host_path(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    det.add_mobility_path("lead", straight(0.0, 20.0, 15.0, 0.0), now=0.0)
    spaces = det.add_mobility_path("follower", straight(0.0, -30.0, 30.0, 0.0), now=0.0)
    spaces = det.conflicts(0.0)
    both = [s for s in spaces if set(s.vehicle_ids) == {"lead", "follower"}]
    assert both, spaces
    assert both[0].behind_vehicle_ids == ("follower",) and not both[0].from_behind
    assert both[0].other_speed_mps == pytest.approx(15.0)
