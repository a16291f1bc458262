"""``carma route``: check route files, list a route directory, locate a point on a route.

``carma route check FILE|DIR ...`` prints every problem as ``FILE: waypoint N: KEY: reason``
(exit status 1 if any) and a summary of each good route: length, segments, speed limits,
lanes.  A directory is checked as the route node loads it (duplicate names included).
Besides the values, the geometry is checked (:mod:`carma.environment.route.checks`):
swapped latitude/longitude, jumps, reversals, kinks sharper than the speed limit allows
and a length far from the one the description states, each as
``FILE: waypoint N: geometry: what, by how much``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from carma.environment.route import Route, RouteFileError, load_route_directory, load_route_file
from carma.environment.route.checks import geometry_problems

_MPH = 0.44704


def register(subparsers) -> None:
    parser = subparsers.add_parser("route", help="check, list and query route files")
    verbs = parser.add_subparsers(dest="route_verb", metavar="ACTION", required=True)

    check = verbs.add_parser("check", help="validate route files and summarise them")
    check.add_argument("paths", nargs="+", type=Path, metavar="FILE|DIR")
    check.set_defaults(func=_check)

    listing = verbs.add_parser("list", help="list the routes of a route directory")
    listing.add_argument("directory", type=Path)
    listing.set_defaults(func=_list)

    locate = verbs.add_parser("locate", help="downtrack/crosstrack of a point on a route")
    locate.add_argument("file", type=Path)
    locate.add_argument("latitude_deg", type=float)
    locate.add_argument("longitude_deg", type=float)
    locate.set_defaults(func=_locate)


def summary_lines(route: Route) -> list[str]:
    """The summary ``check`` prints for a good route."""
    lines = [
        f"route {route.name!r}: {route.length_m:.2f} m, {len(route.segments)} segments, "
        f"{len(route.waypoints)} waypoints",
    ]
    if route.description:
        lines.append(f"  description: {route.description}")
    lines.append("  speed limits:")
    for r in route.speed_limits():
        lines.append(f"    {r.start_downtrack_m:9.2f} - {r.end_downtrack_m:9.2f} m: "
                     f"{r.speed_limit_mps:6.2f} m/s ({r.speed_limit_mps / _MPH:.1f} mph)")
    lanes = sorted({(s.lane_count, s.lane_width_m) for s in route.segments})
    lines.append("  lanes: " + ", ".join(f"{n} x {w:.2f} m" for n, w in lanes))
    road_types = sorted({s.road_type for s in route.segments})
    lines.append("  road types: " + ", ".join(road_types))
    disabled = sorted(set().union(*(s.disabled_algorithms for s in route.segments)))
    if disabled:
        lines.append("  disabled algorithms (somewhere): " + ", ".join(disabled))
    return lines


def _check(args: argparse.Namespace) -> int:
    bad = 0
    for path in args.paths:
        if path.is_dir():
            routes, errors = load_route_directory(path)
            for err in errors:
                print(err)
            bad += len(errors)
            for name in sorted(routes):
                bad += _report(routes[name], routes[name].source)
            continue
        try:
            route = load_route_file(path)
        except RouteFileError as exc:
            for problem in exc.problems:
                print(problem)
            bad += len(exc.problems)
            continue
        bad += _report(route, path)
    return 1 if bad else 0


def _report(route: Route, where) -> int:
    """Print the geometry problems of a loaded route, or ok and its summary; the problem count."""
    problems = geometry_problems(route)
    for problem in problems:
        print(problem)
    if not problems:
        print(f"{where}: ok")
        print("\n".join(summary_lines(route)))
    return len(problems)


def _list(args: argparse.Namespace) -> int:
    routes, errors = load_route_directory(args.directory)
    for name in sorted(routes):
        r = routes[name]
        print(f"{name}\t{r.length_m:.1f} m\t{Path(r.source).name}\t{r.description}")
    for err in errors:
        print(f"rejected: {err}")
    return 1 if errors else 0


def _locate(args: argparse.Namespace) -> int:
    route = load_route_file(args.file)
    pos = route.locate(args.latitude_deg, args.longitude_deg)
    seg = route.segments[pos.segment_index]
    print(f"downtrack_m {pos.downtrack_m:.3f}")
    print(f"crosstrack_m {pos.crosstrack_m:.3f}")
    print(f"segment {pos.segment_index} (lanes {seg.lane_count}, limit {seg.speed_limit_mps:.2f} m/s)")
    print(f"lane_index {pos.lane_index}")
    print(f"in_bounds {pos.in_bounds}")
    return 0
