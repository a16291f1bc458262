"""Regenerate the shipped route files from the road definitions.

    PYTHONPATH=src python -m carma.sim.make_routes
"""

from __future__ import annotations

from carma.sim.road_catalog import write_route_files


def main() -> None:
    for path in write_route_files():
        print(path)


if __name__ == "__main__":
    main()
