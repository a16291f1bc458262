"""Replay a whole CARMA vehicle against its recorded world (``carma bag replay --vehicle``).

Every node of one vehicle (drivers, interface manager, environment, guidance with its
plug-ins, the simulated operator) is rebuilt the way the session built it: the scenario,
seed and ``--set`` overrides the recording names (``carma`` metadata), loaded again through
:func:`carma.session.prepare_vehicles` and composed by :func:`carma.platform.add_vehicle_stack`
in the original order, so timers have the original phases and the plug-ins their
parameters.  The vehicle is then fed what the world and the other vehicles sent it (its
device bus: truth, surroundings, radio receptions, faults; the world's topics) from the
recording, and everything it publishes is compared with what it published
(:func:`carma.bag.replay.replay_built`).  Open loop: the recorded world does not react to a
changed vehicle, so a changed parameter (``guidance.plugins...``) shows as differences from
the moment its effect starts.

This module composes the stack, which the rest of :mod:`carma.bag` never does: it imports
the session and platform modules when called, as a CLI verb would.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from carma.bag.errors import BagError
from carma.bag.reader import BagReader
from carma.bag.replay import MAX_DIFFERENCES, ReplayResult, replay_built

__all__ = ["replay_vehicle"]


def replay_vehicle(bag: str | Path | BagReader, vehicle_id: str, *, overrides: Iterable[str] = (),
                   atol: float = 1e-6, rtol: float = 1e-9, time_tol_s: float = 1e-6,
                   max_differences: int = MAX_DIFFERENCES) -> ReplayResult:
    """Replay every node of ``vehicle_id``; ``overrides`` are ``VEHICLE.SECTION.KEY=VALUE``
    as ``carma sim run --set`` takes them, applied after the recorded run's own."""
    from carma.platform import add_vehicle_stack
    from carma.session import prepare_vehicles
    from carma.sim.operator import SimOperatorNode
    from carma.sim.runner import load_scenario

    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    meta = reader.read_metadata().get("carma", {})
    name = meta.get("scenario_source") or meta.get("scenario")
    if not name:
        raise BagError(f"{reader.path}: the recording does not name its scenario (record with 'carma sim run --record')")
    scenario = load_scenario(name)
    recorded = json.loads(meta.get("overrides", "[]") or "[]")
    extra = list(overrides)
    prepared = prepare_vehicles(scenario, [*recorded, *extra])
    if vehicle_id not in prepared:
        raise BagError(f"{reader.path}: no CARMA vehicle {vehicle_id!r} in scenario {scenario.name} "
                       f"(CARMA vehicles: {', '.join(prepared) or 'none'})")
    p = prepared[vehicle_id]

    def build(ctx: Any) -> list[Any]:
        stack = add_vehicle_stack(ctx, vehicle_id, p.route.route_name, p.config, source=p.source, origins=p.origins)
        operator = ctx.add_node(SimOperatorNode, "operator", f"/{vehicle_id}/ui", p.operator,
                                params_source=f"{p.source}.operator")
        operator.time_origin_s = ctx.now()
        return [*stack.nodes.values(), operator]

    return replay_built(reader, build, label=[f"/{vehicle_id} (every node)"], overrides=extra, atol=atol,
                        rtol=rtol, time_tol_s=time_tol_s, max_differences=max_differences, rosout=True)
