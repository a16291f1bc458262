"""Which worker hosts which CARMA vehicle.

``--workers N`` starts local workers ``w1 .. wN``; a placement file (YAML) pins vehicles
to named workers, local ones or ones that join from another machine with
``carma sim worker --connect tcp/HOST:PORT --name NAME``::

    vehicles:          # vehicle id -> worker name
      veh1: w1
      veh3: lab-pc
    workers: [lab-pc]  # optional: more workers that host only unpinned vehicles

Vehicles the file does not pin go round-robin, in scenario order, over every worker
(the local ones first, then the file's in the order they appear).  A worker that ends up
with no vehicle is not waited for.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Sequence

import yaml

from carma.core.errors import ConfigError

__all__ = ["Placement", "place", "load_placement_file", "WORKER_NAME"]

WORKER_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,62}$")


class Placement:
    """vehicle id -> worker name, and the workers' order."""

    def __init__(self, vehicles: dict[str, str], workers: list[str], local: list[str]) -> None:
        self.vehicles = vehicles
        self.workers = workers  # every worker that hosts at least one vehicle, in order
        self.local = local      # the ones this process starts

    def hosted_by(self, worker: str) -> list[str]:
        return [v for v, w in self.vehicles.items() if w == worker]

    def as_dict(self) -> dict[str, Any]:
        return {"workers": {w: self.hosted_by(w) for w in self.workers}, "local": list(self.local)}


def load_placement_file(path: str | Path) -> tuple[dict[str, str], list[str]]:
    """(pins, extra workers) from a placement file; errors name the file and the key."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"--placement {path}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"--placement {path}: not YAML: {str(exc).splitlines()[0]}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"--placement {path}: expected a mapping with 'vehicles' (and 'workers')")
    unknown = sorted(set(data) - {"vehicles", "workers"})
    if unknown:
        raise ConfigError(f"--placement {path}: unknown key {unknown[0]!r} (expected vehicles, workers)")
    pins = data.get("vehicles") or {}
    if not isinstance(pins, dict):
        raise ConfigError(f"--placement {path}: vehicles: expected a mapping vehicle id -> worker name")
    extra = data.get("workers") or []
    if not isinstance(extra, list):
        raise ConfigError(f"--placement {path}: workers: expected a list of worker names")
    for key, name in [*((f"vehicles.{v}", w) for v, w in pins.items()), *(("workers", w) for w in extra)]:
        if not isinstance(name, str) or not WORKER_NAME.match(name):
            raise ConfigError(f"--placement {path}: {key}: {name!r} is not a worker name "
                              f"(letters, digits, _ . -; at most 63)")
    return {str(v): w for v, w in pins.items()}, list(extra)


def place(vehicle_ids: Sequence[str], local_workers: int, pins: dict[str, str] | None = None,
          extra_workers: Sequence[str] = (), source: str = "--placement") -> Placement:
    """Pinned vehicles where the pins say, the others round-robin over every worker."""
    pins = dict(pins or {})
    unknown = sorted(set(pins) - set(vehicle_ids))
    if unknown:
        raise ConfigError(f"{source}: vehicles.{unknown[0]}: no CARMA vehicle of that id in the scenario "
                          f"(CARMA vehicles: {', '.join(vehicle_ids) or 'none'})")
    local = [f"w{i}" for i in range(1, local_workers + 1)]
    order: list[str] = list(local)
    for name in [*extra_workers, *pins.values()]:
        if name not in order:
            order.append(name)
    if not order:
        raise ConfigError("--workers: give at least one worker (--workers N or a placement file naming workers)")
    vehicles: dict[str, str] = {}
    free = [w for w in order]
    k = 0
    for vid in vehicle_ids:
        if vid in pins:
            vehicles[vid] = pins[vid]
        else:
            vehicles[vid] = free[k % len(free)]
            k += 1
    used = [w for w in order if w in vehicles.values()]
    return Placement(vehicles, used, [w for w in local if w in used])
