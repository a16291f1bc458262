"""Trajectories (seed: Guidance.Trajectory) and their verification.

A :class:`Trajectory` spans ``[start_dist_m, end_dist_m]`` of route downtrack and
holds two parallel, distance-ordered sequences of simple maneuvers, one longitudinal
and one lateral, plus at most one :class:`~carma.guidance.maneuvers.ComplexManeuver`
which ends it.  Plug-ins fill it through :meth:`Trajectory.add_maneuver` and
:meth:`Trajectory.set_complex_maneuver`, which refuse overlaps, maneuvers outside the
bounds and anything after a complex maneuver.  :func:`verify_trajectory` checks a
finished plan: full coverage without gaps or overlaps, continuous speeds and lanes,
speed and acceleration limits, and the complex maneuver last.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from carma.guidance.errors import TrajectoryError, TrajectoryVerificationError
from carma.guidance.maneuvers import (
    ComplexManeuver,
    Dimension,
    LateralManeuver,
    LongitudinalManeuver,
    Maneuver,
)

#: Two distances closer than this are treated as the same point [m].
JOIN_TOLERANCE_M = 0.01

AnyManeuver = LongitudinalManeuver | LateralManeuver | ComplexManeuver


class Trajectory:
    """Two parallel distance-based maneuver sequences over ``[start_dist_m, end_dist_m]``.

    The constructor accepts any maneuvers (so a plan can be rebuilt or tested as a
    plain value); the ``add_*`` methods check as they go; :func:`verify_trajectory`
    checks the whole.
    """

    def __init__(
        self,
        start_dist_m: float,
        end_dist_m: float,
        longitudinal: Iterable[LongitudinalManeuver] = (),
        lateral: Iterable[LateralManeuver] = (),
        complex_maneuver: ComplexManeuver | None = None,
        entry_lane: int | None = None,
    ) -> None:
        if not (math.isfinite(start_dist_m) and math.isfinite(end_dist_m)):
            raise TrajectoryError(f"Trajectory bounds must be finite, got [{start_dist_m}, {end_dist_m}]")
        if end_dist_m <= start_dist_m:
            raise TrajectoryError(
                f"Trajectory end {end_dist_m:.2f} m must be after its start {start_dist_m:.2f} m"
            )
        self._start_dist_m = float(start_dist_m)
        self._end_dist_m = float(end_dist_m)
        self._longitudinal: list[LongitudinalManeuver] = sorted(longitudinal, key=lambda m: m.start_dist_m)
        self._lateral: list[LateralManeuver] = sorted(lateral, key=lambda m: m.start_dist_m)
        self._complex = complex_maneuver
        self._entry_lane = entry_lane

    # -- bounds ---------------------------------------------------------------
    @property
    def start_dist_m(self) -> float:
        """Downtrack where the trajectory starts [m]."""
        return self._start_dist_m

    @property
    def end_dist_m(self) -> float:
        """Downtrack where the trajectory ends [m] (the complex maneuver's end, if any)."""
        return self._end_dist_m

    @property
    def entry_lane(self) -> int | None:
        """The lane the host is expected to be in at :attr:`start_dist_m`: the end lane of the
        trajectory this one is queued after, or ``None`` when it starts where the host is
        (then the host's own lane applies)."""
        return self._entry_lane

    def lane_before(self, downtrack_m: float, host_lane_index: int) -> int:
        """The lane the host is planned to be in at ``downtrack_m``: :attr:`entry_lane` (or
        ``host_lane_index`` when that is unknown), moved by every lateral maneuver that ends
        there or before.  Plug-ins plan their first lateral maneuver from this lane."""
        lane = host_lane_index if self._entry_lane is None else self._entry_lane
        for maneuver in self._lateral:
            if maneuver.end_dist_m <= downtrack_m + 1e-6:
                lane = maneuver.end_lane
        return lane

    @property
    def length_m(self) -> float:
        """Length of the trajectory [m]."""
        return self._end_dist_m - self._start_dist_m

    def extend_to(self, end_dist_m: float) -> None:
        """Move the end further downtrack (arbitrator only, on a plug-in's request)."""
        if self._complex is not None:
            raise TrajectoryError("Trajectory.extend_to: a complex maneuver fixes the end")
        if not math.isfinite(end_dist_m) or end_dist_m < self._end_dist_m:
            raise TrajectoryError(
                f"Trajectory.extend_to: new end {end_dist_m} must be >= current end {self._end_dist_m:.2f}"
            )
        self._end_dist_m = float(end_dist_m)

    # -- contents -------------------------------------------------------------
    @property
    def longitudinal(self) -> tuple[LongitudinalManeuver, ...]:
        """Longitudinal maneuvers ordered by start distance."""
        return tuple(self._longitudinal)

    @property
    def lateral(self) -> tuple[LateralManeuver, ...]:
        """Lateral maneuvers ordered by start distance."""
        return tuple(self._lateral)

    @property
    def complex_maneuver(self) -> ComplexManeuver | None:
        """The complex maneuver ending the trajectory, if any."""
        return self._complex

    def maneuvers(self) -> list[AnyManeuver]:
        """All maneuvers, ordered by start distance (complex last)."""
        items: list[AnyManeuver] = sorted([*self._longitudinal, *self._lateral], key=lambda m: m.start_dist_m)
        if self._complex is not None:
            items.append(self._complex)
        return items

    def is_empty(self) -> bool:
        """True when no maneuver has been planned yet."""
        return not self._longitudinal and not self._lateral and self._complex is None

    def _sequence(self, dimension: Dimension) -> list[LongitudinalManeuver] | list[LateralManeuver]:
        if dimension is Dimension.LONGITUDINAL:
            return self._longitudinal
        if dimension is Dimension.LATERAL:
            return self._lateral
        raise TrajectoryError(f"Trajectory: no simple-maneuver sequence for {dimension}")

    def _planning_end_m(self) -> float:
        return self._complex.start_dist_m if self._complex is not None else self._end_dist_m

    def free_spans(self, dimension: Dimension, min_length_m: float = JOIN_TOLERANCE_M) -> list[tuple[float, float]]:
        """Unplanned ``(start, end)`` spans of one dimension, ordered, at least ``min_length_m`` long."""
        spans: list[tuple[float, float]] = []
        cursor = self._start_dist_m
        limit = self._planning_end_m()
        for maneuver in self._sequence(dimension):
            if maneuver.start_dist_m - cursor >= min_length_m:
                spans.append((cursor, min(maneuver.start_dist_m, limit)))
            cursor = max(cursor, maneuver.end_dist_m)
        if limit - cursor >= min_length_m:
            spans.append((cursor, limit))
        return spans

    def is_free(self, dimension: Dimension, start_dist_m: float, end_dist_m: float) -> bool:
        """True when ``[start, end]`` is inside the bounds and overlaps nothing in ``dimension``."""
        if start_dist_m < self._start_dist_m - JOIN_TOLERANCE_M:
            return False
        if end_dist_m > self._planning_end_m() + JOIN_TOLERANCE_M:
            return False
        return all(
            m.end_dist_m <= start_dist_m + JOIN_TOLERANCE_M or m.start_dist_m >= end_dist_m - JOIN_TOLERANCE_M
            for m in self._sequence(dimension)
        )

    def add_maneuver(self, maneuver: LongitudinalManeuver | LateralManeuver) -> None:
        """Add a simple maneuver; raises :class:`TrajectoryError` if it does not fit."""
        if not isinstance(maneuver, (LongitudinalManeuver, LateralManeuver)):
            raise TrajectoryError(
                f"Trajectory.add_maneuver: expected a simple maneuver, got {type(maneuver).__name__}"
                + (" (use set_complex_maneuver)" if isinstance(maneuver, ComplexManeuver) else "")
            )
        if self._complex is not None and maneuver.end_dist_m > self._complex.start_dist_m + JOIN_TOLERANCE_M:
            raise TrajectoryError(
                f"Trajectory.add_maneuver: {maneuver.kind} [{maneuver.start_dist_m:.1f}, {maneuver.end_dist_m:.1f}] m "
                f"runs into the complex maneuver starting at {self._complex.start_dist_m:.1f} m"
            )
        if not self.is_free(maneuver.dimension, maneuver.start_dist_m, maneuver.end_dist_m):
            raise TrajectoryError(
                f"Trajectory.add_maneuver: {maneuver.kind} [{maneuver.start_dist_m:.1f}, {maneuver.end_dist_m:.1f}] m "
                f"overlaps a planned {maneuver.dimension.value} maneuver or leaves "
                f"[{self._start_dist_m:.1f}, {self._end_dist_m:.1f}] m"
            )
        sequence = self._sequence(maneuver.dimension)
        sequence.append(maneuver)  # type: ignore[arg-type]
        sequence.sort(key=lambda m: m.start_dist_m)

    def set_complex_maneuver(self, maneuver: ComplexManeuver) -> None:
        """Reserve the rest of the trajectory for ``maneuver``; its end becomes the trajectory end."""
        if not isinstance(maneuver, ComplexManeuver):
            raise TrajectoryError(
                f"Trajectory.set_complex_maneuver: expected a ComplexManeuver, got {type(maneuver).__name__}"
            )
        if self._complex is not None:
            raise TrajectoryError("Trajectory.set_complex_maneuver: the trajectory already has a complex maneuver")
        if not self._start_dist_m - JOIN_TOLERANCE_M <= maneuver.start_dist_m < self._end_dist_m:
            raise TrajectoryError(
                f"Trajectory.set_complex_maneuver: start {maneuver.start_dist_m:.1f} m is outside "
                f"[{self._start_dist_m:.1f}, {self._end_dist_m:.1f}) m"
            )
        for m in (*self._longitudinal, *self._lateral):
            if m.end_dist_m > maneuver.start_dist_m + JOIN_TOLERANCE_M:
                raise TrajectoryError(
                    f"Trajectory.set_complex_maneuver: {m.kind} ends at {m.end_dist_m:.1f} m, after the "
                    f"complex maneuver's start {maneuver.start_dist_m:.1f} m"
                )
        self._complex = maneuver
        self._end_dist_m = maneuver.end_dist_m

    # -- queries --------------------------------------------------------------
    def longitudinal_at(self, downtrack_m: float) -> LongitudinalManeuver | None:
        """The longitudinal maneuver covering ``downtrack_m``, if any."""
        return _find(self._longitudinal, downtrack_m)

    def lateral_at(self, downtrack_m: float) -> LateralManeuver | None:
        """The lateral maneuver covering ``downtrack_m``, if any."""
        return _find(self._lateral, downtrack_m)

    def maneuver_at(self, dimension: Dimension, downtrack_m: float) -> Maneuver | ComplexManeuver | None:
        """The maneuver of ``dimension`` at ``downtrack_m``; the complex one counts for both."""
        if self._complex is not None and self._complex.contains(downtrack_m):
            return self._complex
        if dimension is Dimension.COMPLEX:
            return None
        return _find(self._sequence(dimension), downtrack_m)

    def planned_speed_at(self, downtrack_m: float) -> float | None:
        """Planned speed at ``downtrack_m`` [m/s]; None where nothing (or a complex maneuver) is planned."""
        maneuver = self.longitudinal_at(downtrack_m)
        if maneuver is None and self._longitudinal and abs(downtrack_m - self._longitudinal[-1].end_dist_m) <= JOIN_TOLERANCE_M:
            maneuver = self._longitudinal[-1]
        return None if maneuver is None else maneuver.planned_speed_at(downtrack_m)

    def end_speed_mps(self) -> float | None:
        """Speed at the end of the last simple longitudinal maneuver, if any."""
        return self._longitudinal[-1].end_speed_mps if self._longitudinal else None

    def time_profile(self, start_time_s: float, from_dist_m: float, entry_speed_mps: float,
                     dt_s: float = 0.1, max_points: int = 60,
                     max_speed_mps: float = math.inf) -> list[tuple[float, float]]:
        """Predicted ``(time_s, downtrack_m)`` points ``dt_s`` apart from ``from_dist_m``.

        Follows the planned speeds, never above ``max_speed_mps`` (the host's speed while
        its ACC holds it behind a leader); inside a complex maneuver (speeds unknown) it
        keeps the speed it had.  Used to publish the host's intended path.  Stops at the end.
        """
        if dt_s <= 0 or max_points < 1:
            raise TrajectoryError(f"time_profile: need dt_s > 0 and max_points >= 1, got {dt_s}, {max_points}")
        points = [(start_time_s, from_dist_m)]
        d = from_dist_m
        speed = max(entry_speed_mps, 0.0)
        for i in range(1, max_points):
            planned = self.planned_speed_at(d)
            if planned is not None:
                speed = min(planned, max_speed_mps)
            if speed <= 1e-3 or d >= self._end_dist_m:
                break
            d = min(d + speed * dt_s, self._end_dist_m)
            points.append((start_time_s + i * dt_s, d))
        return points

    def copy(self) -> Trajectory:
        """A shallow copy (maneuvers are shared, sequences are not)."""
        return Trajectory(self._start_dist_m, self._end_dist_m, self._longitudinal, self._lateral, self._complex,
                          self._entry_lane)

    def __repr__(self) -> str:
        return (
            f"Trajectory([{self._start_dist_m:.1f}, {self._end_dist_m:.1f}] m, "
            f"{len(self._longitudinal)} longitudinal, {len(self._lateral)} lateral, "
            f"complex={self._complex is not None})"
        )


def _find(sequence: Sequence[Maneuver], downtrack_m: float) -> Maneuver | None:  # type: ignore[type-var]
    for maneuver in sequence:
        if maneuver.contains(downtrack_m):
            return maneuver
    return None


# ------------------------------------------------------------------ verification


class IssueKind(enum.Enum):
    """Kinds of problem :func:`verify_trajectory` reports."""

    EMPTY = "empty"
    OUT_OF_BOUNDS = "out_of_bounds"
    GAP = "gap"
    OVERLAP = "overlap"
    ENTRY_SPEED_MISMATCH = "entry_speed_mismatch"
    SPEED_DISCONTINUITY = "speed_discontinuity"
    SPEED_LIMIT = "speed_limit"
    ACCEL_LIMIT = "accel_limit"
    LANE_DISCONTINUITY = "lane_discontinuity"
    LANE_OUT_OF_RANGE = "lane_out_of_range"
    COMPLEX_NOT_LAST = "complex_not_last"


@dataclass(frozen=True)
class TrajectoryIssue:
    """One problem found by verification, with where it is."""

    kind: IssueKind
    downtrack_m: float
    detail: str

    def __str__(self) -> str:
        return f"{self.kind.value} at {self.downtrack_m:.1f} m: {self.detail}"


@dataclass(frozen=True)
class VerificationLimits:
    """What a trajectory must respect (CARMA v2: speed cap 34 m/s)."""

    speed_cap_mps: float = 34.0
    max_accel_mps2: float = 2.5
    max_decel_mps2: float = 2.5
    speed_tolerance_mps: float = 0.5
    join_tolerance_m: float = JOIN_TOLERANCE_M


def verify_trajectory(
    trajectory: Trajectory,
    expected_entry_speed_mps: float | None = None,
    limits: VerificationLimits | None = None,
    entry_lane: int | None = None,
    lane_count_at: Callable[[float], int | None] | None = None,
    speed_limit_at: Callable[[float], float | None] | None = None,
    renumbered_lane: Callable[[float, int], int] | None = None,
) -> list[TrajectoryIssue]:
    """Every problem that would make ``trajectory`` unrealistic; empty when it is valid.

    ``expected_entry_speed_mps`` / ``entry_lane`` check the first maneuvers against the
    vehicle's state; ``lane_count_at`` and ``speed_limit_at`` (route look-ups by
    downtrack) are optional extra checks.  Lanes count from the rightmost present, so where
    a lane to the right ends (an acceleration lane, a lane drop) the same physical lane
    gets a lower number: ``renumbered_lane(d, lane)`` (the route's answer: the number just
    after ``d`` of the lane numbered ``lane`` just before it) lets a lateral maneuver
    continue there in the renumbered lane without a discontinuity.
    """
    lim = limits or VerificationLimits()
    tol = lim.join_tolerance_m
    issues: list[TrajectoryIssue] = []
    start, end = trajectory.start_dist_m, trajectory.end_dist_m
    cplx = trajectory.complex_maneuver
    simple_end = cplx.start_dist_m if cplx is not None else end
    lon, lat = trajectory.longitudinal, trajectory.lateral

    if trajectory.is_empty():
        return [TrajectoryIssue(IssueKind.EMPTY, start, "no maneuvers planned")]

    if cplx is not None:
        if abs(cplx.end_dist_m - end) > tol:
            issues.append(TrajectoryIssue(IssueKind.COMPLEX_NOT_LAST, cplx.end_dist_m,
                                          f"complex maneuver ends at {cplx.end_dist_m:.1f} m, trajectory at {end:.1f} m"))
        for m in (*lon, *lat):
            if m.end_dist_m > cplx.start_dist_m + tol:
                issues.append(TrajectoryIssue(IssueKind.COMPLEX_NOT_LAST, m.start_dist_m,
                                              f"{m.kind} ends at {m.end_dist_m:.1f} m, after the complex maneuver "
                                              f"starting at {cplx.start_dist_m:.1f} m"))
        if cplx.start_dist_m < start - tol:
            issues.append(TrajectoryIssue(IssueKind.OUT_OF_BOUNDS, cplx.start_dist_m,
                                          f"complex maneuver starts before the trajectory start {start:.1f} m"))

    for name, seq in (("longitudinal", lon), ("lateral", lat)):
        _check_coverage(name, seq, start, simple_end, tol, issues)

    # speeds and accelerations
    previous_speed = expected_entry_speed_mps
    previous_end: float | None = None
    for m in lon:
        if previous_speed is not None and (previous_end is None or abs(m.start_dist_m - previous_end) <= tol):
            jump = abs(m.start_speed_mps - previous_speed)
            if jump > lim.speed_tolerance_mps:
                kind = IssueKind.ENTRY_SPEED_MISMATCH if previous_end is None else IssueKind.SPEED_DISCONTINUITY
                issues.append(TrajectoryIssue(kind, m.start_dist_m,
                                              f"{m.kind} starts at {m.start_speed_mps:.2f} m/s after "
                                              f"{previous_speed:.2f} m/s"))
        # A slow-down may start above the cap (the vehicle was handed over faster): only
        # where it ends must be within it.
        checked = (m.end_speed_mps,) if m.end_speed_mps < m.start_speed_mps else (m.start_speed_mps, m.end_speed_mps)
        for speed in checked:
            if speed > lim.speed_cap_mps + 1e-9:
                issues.append(TrajectoryIssue(IssueKind.SPEED_LIMIT, m.start_dist_m,
                                              f"{m.kind} plans {speed:.2f} m/s, above the cap {lim.speed_cap_mps:.2f}"))
                break
        if speed_limit_at is not None:
            for d in (m.start_dist_m, 0.5 * (m.start_dist_m + m.end_dist_m), m.end_dist_m - tol):
                limit = speed_limit_at(d)
                planned = m.planned_speed_at(d)
                if limit is not None and planned > limit + lim.speed_tolerance_mps:
                    issues.append(TrajectoryIssue(IssueKind.SPEED_LIMIT, d,
                                                  f"{m.kind} plans {planned:.2f} m/s where the route allows {limit:.2f}"))
                    break
        accel = m.accel_mps2
        bound = lim.max_accel_mps2 if accel >= 0 else lim.max_decel_mps2
        if abs(accel) > bound + 1e-9:
            issues.append(TrajectoryIssue(IssueKind.ACCEL_LIMIT, m.start_dist_m,
                                          f"{m.kind} needs {accel:.2f} m/s^2, limit {bound:.2f}"))
        previous_speed, previous_end = m.end_speed_mps, m.end_dist_m
    if cplx is not None:
        if cplx.max_expected_speed_mps > lim.speed_cap_mps + 1e-9:
            issues.append(TrajectoryIssue(IssueKind.SPEED_LIMIT, cplx.start_dist_m,
                                          f"complex maneuver expects up to {cplx.max_expected_speed_mps:.2f} m/s, "
                                          f"above the cap {lim.speed_cap_mps:.2f}"))
        if previous_speed is not None and (previous_end is None or abs(cplx.start_dist_m - previous_end) <= tol):
            if abs(cplx.start_speed_mps - previous_speed) > lim.speed_tolerance_mps:
                kind = IssueKind.ENTRY_SPEED_MISMATCH if previous_end is None else IssueKind.SPEED_DISCONTINUITY
                issues.append(TrajectoryIssue(kind, cplx.start_dist_m,
                                              f"complex maneuver starts at {cplx.start_speed_mps:.2f} m/s after "
                                              f"{previous_speed:.2f} m/s"))

    # lanes
    previous_lane = entry_lane
    previous_end = None
    for m in lat:
        if previous_lane is not None and (previous_end is None or abs(m.start_dist_m - previous_end) <= tol):
            if m.start_lane != previous_lane and (
                    renumbered_lane is None or renumbered_lane(m.start_dist_m, previous_lane) != m.start_lane):
                issues.append(TrajectoryIssue(IssueKind.LANE_DISCONTINUITY, m.start_dist_m,
                                              f"{m.kind} starts in lane {m.start_lane} after lane {previous_lane}"))
        if lane_count_at is not None:
            for d, lane in ((m.start_dist_m, m.start_lane), (m.end_dist_m - tol, m.end_lane)):
                count = lane_count_at(d)
                if count is not None and not 0 <= lane < count:
                    issues.append(TrajectoryIssue(IssueKind.LANE_OUT_OF_RANGE, d,
                                                  f"{m.kind} uses lane {lane}, the road has {count} lanes"))
                    break
        previous_lane, previous_end = m.end_lane, m.end_dist_m
    if cplx is not None and previous_lane is not None and previous_end is not None:
        if abs(cplx.start_dist_m - previous_end) <= tol and cplx.lane_index != previous_lane:
            issues.append(TrajectoryIssue(IssueKind.LANE_DISCONTINUITY, cplx.start_dist_m,
                                          f"complex maneuver holds lane {cplx.lane_index} after lane {previous_lane}"))
    return issues


def _check_coverage(name: str, seq: Sequence[Maneuver], start: float, end: float, tol: float,
                    issues: list[TrajectoryIssue]) -> None:
    if end - start <= tol:
        return  # a complex maneuver from the start covers everything
    if not seq:
        issues.append(TrajectoryIssue(IssueKind.GAP, start, f"no {name} maneuvers over [{start:.1f}, {end:.1f}] m"))
        return
    cursor = start
    for m in seq:
        if m.start_dist_m < start - tol or m.end_dist_m > end + tol:
            issues.append(TrajectoryIssue(IssueKind.OUT_OF_BOUNDS, m.start_dist_m,
                                          f"{name} {m.kind} [{m.start_dist_m:.1f}, {m.end_dist_m:.1f}] m leaves "
                                          f"[{start:.1f}, {end:.1f}] m"))
        if m.start_dist_m > cursor + tol:
            issues.append(TrajectoryIssue(IssueKind.GAP, cursor,
                                          f"no {name} maneuver over [{cursor:.1f}, {m.start_dist_m:.1f}] m"))
        elif m.start_dist_m < cursor - tol:
            issues.append(TrajectoryIssue(IssueKind.OVERLAP, m.start_dist_m,
                                          f"{name} {m.kind} starts at {m.start_dist_m:.1f} m before the previous "
                                          f"one ends at {cursor:.1f} m"))
        cursor = max(cursor, m.end_dist_m)
    if cursor < end - tol:
        issues.append(TrajectoryIssue(IssueKind.GAP, cursor, f"no {name} maneuver over [{cursor:.1f}, {end:.1f}] m"))


def verify_or_raise(trajectory: Trajectory, expected_entry_speed_mps: float | None = None,
                    limits: VerificationLimits | None = None, **kwargs: object) -> None:
    """Raise :class:`TrajectoryVerificationError` listing every issue, if any."""
    issues = verify_trajectory(trajectory, expected_entry_speed_mps, limits, **kwargs)  # type: ignore[arg-type]
    if issues:
        summary = "; ".join(str(i) for i in issues[:3]) + (f" (+{len(issues) - 3} more)" if len(issues) > 3 else "")
        raise TrajectoryVerificationError(f"trajectory {trajectory!r} failed verification: {summary}", tuple(issues))


__all__ = [
    "JOIN_TOLERANCE_M",
    "Trajectory",
    "IssueKind",
    "TrajectoryIssue",
    "VerificationLimits",
    "verify_trajectory",
    "verify_or_raise",
]
