"""Trajectory building rules and verification of finished plans."""

from __future__ import annotations

import pytest

from carma.guidance.errors import TrajectoryError, TrajectoryVerificationError
from carma.guidance.maneuvers import (
    Dimension,
    LaneChange,
    LaneKeeping,
    SlowDown,
    SpeedUp,
    SteadySpeed,
)
from carma.guidance.trajectory import (
    IssueKind,
    Trajectory,
    VerificationLimits,
    verify_or_raise,
    verify_trajectory,
)
from guidance_fakes import HoldComplex


def steady(s: float, e: float, v: float = 10.0) -> SteadySpeed:
    return SteadySpeed(s, e, start_speed_mps=v)


def keep(s: float, e: float, lane: int = 0) -> LaneKeeping:
    return LaneKeeping(s, e, lane_index=lane)


def complex_(s: float, e: float, v: float = 10.0, lane: int = 0, vmax: float = 30.0) -> HoldComplex:
    return HoldComplex(s, e, v, 0.0, vmax, lane)


def good() -> Trajectory:
    t = Trajectory(0.0, 100.0)
    t.add_maneuver(SpeedUp(0.0, 25.0, start_speed_mps=10.0, end_speed_mps=12.0, max_accel_mps2=2.0))
    t.add_maneuver(steady(25.0, 100.0, 12.0))
    t.add_maneuver(keep(0.0, 40.0))
    t.add_maneuver(LaneChange(40.0, 100.0, from_lane=0, to_lane=1))
    return t


def test_good_trajectory_verifies() -> None:
    assert verify_trajectory(good(), 10.0, entry_lane=0, lane_count_at=lambda d: 2) == []


def test_free_spans_and_queries() -> None:
    t = Trajectory(0.0, 100.0)
    t.add_maneuver(steady(20.0, 50.0))
    assert t.free_spans(Dimension.LONGITUDINAL) == [(0.0, 20.0), (50.0, 100.0)]
    assert t.free_spans(Dimension.LATERAL) == [(0.0, 100.0)]
    assert t.longitudinal_at(30.0) is t.longitudinal[0]
    assert t.longitudinal_at(10.0) is None
    assert t.planned_speed_at(50.0) == pytest.approx(10.0)  # end of the last maneuver counts
    assert t.maneuver_at(Dimension.LATERAL, 30.0) is None


@pytest.mark.parametrize(
    "maneuver, match",
    [
        (steady(40.0, 60.0), "overlaps"),
        (steady(-10.0, 10.0), "overlaps a planned longitudinal maneuver or leaves"),
        (steady(90.0, 110.0), "leaves"),
    ],
    ids=["overlap", "before-start", "after-end"],
)
def test_add_maneuver_refuses(maneuver, match: str) -> None:
    t = Trajectory(0.0, 100.0)
    t.add_maneuver(steady(30.0, 50.0))
    with pytest.raises(TrajectoryError, match=match):
        t.add_maneuver(maneuver)


def test_complex_maneuver_ends_the_trajectory_and_blocks_later_maneuvers() -> None:
    t = Trajectory(0.0, 100.0)
    t.add_maneuver(steady(0.0, 50.0))
    t.set_complex_maneuver(complex_(50.0, 300.0))
    assert t.end_dist_m == 300.0
    with pytest.raises(TrajectoryError, match="runs into the complex maneuver"):
        t.add_maneuver(keep(0.0, 60.0))
    with pytest.raises(TrajectoryError, match="already has a complex maneuver"):
        t.set_complex_maneuver(complex_(60.0, 300.0))
    with pytest.raises(TrajectoryError, match="fixes the end"):
        t.extend_to(400.0)
    t.add_maneuver(keep(0.0, 50.0))
    assert verify_trajectory(t, 10.0) == []


def test_complex_maneuver_must_start_after_planned_maneuvers() -> None:
    t = Trajectory(0.0, 100.0)
    t.add_maneuver(steady(0.0, 60.0))
    with pytest.raises(TrajectoryError, match="after the complex maneuver's start"):
        t.set_complex_maneuver(complex_(50.0, 200.0))


def test_add_refuses_complex_and_set_refuses_simple() -> None:
    t = Trajectory(0.0, 100.0)
    with pytest.raises(TrajectoryError, match="use set_complex_maneuver"):
        t.add_maneuver(complex_(0.0, 100.0))  # type: ignore[arg-type]
    with pytest.raises(TrajectoryError, match="expected a ComplexManeuver"):
        t.set_complex_maneuver(steady(0.0, 10.0))  # type: ignore[arg-type]


def test_copy_is_independent() -> None:
    t = Trajectory(0.0, 100.0)
    c = t.copy()
    c.add_maneuver(steady(0.0, 100.0))
    assert t.is_empty() and not c.is_empty()


def test_time_profile_follows_planned_speed() -> None:
    t = good()
    points = t.time_profile(5.0, 0.0, 10.0, dt_s=0.1, max_points=11)
    assert len(points) == 11
    assert points[0] == (5.0, 0.0)
    assert points[-1][0] == pytest.approx(6.0)
    assert 10.0 < points[-1][1] < 10.6


# ---------------------------------------------------------- bad plans, one per kind


def _bad_plans() -> list[tuple[str, Trajectory, dict, IssueKind]]:
    cases = []
    cases.append(("empty", Trajectory(0.0, 100.0), {}, IssueKind.EMPTY))
    cases.append(("lon-gap", Trajectory(0.0, 100.0, [steady(0, 40), steady(50, 100)], [keep(0, 100)]), {},
                  IssueKind.GAP))
    cases.append(("lon-short", Trajectory(0.0, 100.0, [steady(0, 90)], [keep(0, 100)]), {}, IssueKind.GAP))
    cases.append(("lat-missing", Trajectory(0.0, 100.0, [steady(0, 100)], []), {}, IssueKind.GAP))
    cases.append(("overlap", Trajectory(0.0, 100.0, [steady(0, 60), steady(50, 100)], [keep(0, 100)]), {},
                  IssueKind.OVERLAP))
    cases.append(("out-of-bounds", Trajectory(0.0, 100.0, [steady(0, 120)], [keep(0, 100)]), {},
                  IssueKind.OUT_OF_BOUNDS))
    cases.append(("entry-speed", Trajectory(0.0, 100.0, [steady(0, 100, 15.0)], [keep(0, 100)]), {},
                  IssueKind.ENTRY_SPEED_MISMATCH))
    jump = [steady(0, 50, 10.0), steady(50, 100, 14.0)]
    cases.append(("speed-jump", Trajectory(0.0, 100.0, jump, [keep(0, 100)]), {}, IssueKind.SPEED_DISCONTINUITY))
    fast = [SpeedUp(0, 100, start_speed_mps=10.0, end_speed_mps=20.0, max_accel_mps2=3.0)]
    cases.append(("over-cap", Trajectory(0.0, 100.0, fast, [keep(0, 100)]),
                  {"limits": VerificationLimits(speed_cap_mps=18.0, max_accel_mps2=3.0)}, IssueKind.SPEED_LIMIT))
    cases.append(("over-route-limit", Trajectory(0.0, 100.0, [steady(0, 100)], [keep(0, 100)]),
                  {"speed_limit_at": lambda d: 8.0}, IssueKind.SPEED_LIMIT))
    hard = [SlowDown(0, 10, start_speed_mps=10.0, end_speed_mps=0.0, max_accel_mps2=5.0), steady(10, 100, 0.0)]
    cases.append(("over-decel", Trajectory(0.0, 100.0, hard, [keep(0, 100)]), {}, IssueKind.ACCEL_LIMIT))
    lanes = [keep(0, 50, 0), keep(50, 100, 1)]
    cases.append(("lane-jump", Trajectory(0.0, 100.0, [steady(0, 100)], lanes), {}, IssueKind.LANE_DISCONTINUITY))
    cases.append(("entry-lane", Trajectory(0.0, 100.0, [steady(0, 100)], [keep(0, 100, 1)]), {"entry_lane": 0},
                  IssueKind.LANE_DISCONTINUITY))
    wide = [keep(0, 40, 0), LaneChange(40, 100, from_lane=0, to_lane=1)]
    cases.append(("lane-off-road", Trajectory(0.0, 100.0, [steady(0, 100)], wide), {"lane_count_at": lambda d: 1},
                  IssueKind.LANE_OUT_OF_RANGE))
    early_end = Trajectory(0.0, 300.0, [steady(0, 50)], [keep(0, 50)], complex_(50, 200))
    cases.append(("complex-not-last", early_end, {}, IssueKind.COMPLEX_NOT_LAST))
    after = Trajectory(0.0, 200.0, [steady(0, 120)], [keep(0, 50)], complex_(50, 200))
    cases.append(("maneuver-after-complex", after, {}, IssueKind.COMPLEX_NOT_LAST))
    cases.append(("complex-speed", Trajectory(0.0, 200.0, [steady(0, 50)], [keep(0, 50)], complex_(50, 200, 14.0)),
                  {}, IssueKind.SPEED_DISCONTINUITY))
    return cases


_BAD = _bad_plans()


@pytest.mark.parametrize("name, trajectory, kwargs, kind", _BAD, ids=[c[0] for c in _BAD])
def test_verification_rejects(name: str, trajectory: Trajectory, kwargs: dict, kind: IssueKind) -> None:
    kwargs = dict(kwargs)
    limits = kwargs.pop("limits", None)
    issues = verify_trajectory(trajectory, 10.0, limits, **kwargs)
    assert kind in {i.kind for i in issues}, issues
    with pytest.raises(TrajectoryVerificationError, match=kind.value):
        verify_or_raise(trajectory, 10.0, limits, **kwargs)
