"""What ``carma sim run --ui`` and ``carma bag play --ui`` share: the scene of a scenario
(the road, its signals and RSUs the observer's bird's-eye view draws) and the line that
says how the run is paced.

``carma.ui`` never imports the simulation; the command line may, so the road is looked up
here and handed to the UI service as a callable that builds ``/scene.json`` on the first
request.
"""

from __future__ import annotations

import logging
from typing import Any, Callable

_log = logging.getLogger("carma.cli.ui")


def scene_provider(scenario: Any) -> Callable[[], bytes]:
    """``/scene.json`` of a loaded scenario (:class:`carma.sim.scenario.Scenario`): its road
    and its infrastructure nodes with the applications they run."""
    from carma.sim import get_road
    from carma.ui.scene import RsuSpec, scene_json

    def build() -> bytes:
        road = get_road(scenario.road) if isinstance(scenario.road, str) else scenario.road
        rsus = [RsuSpec(node.id, float(node.downtrack_m), float(node.offset_m),
                        tuple(str(app.get("app", "?")) for app in node.apps))
                for node in scenario.infrastructure]
        return scene_json(road, rsus, title=scenario.name)

    return build


def recording_scene(metadata: dict[str, dict[str, str]]) -> tuple[Callable[[], bytes] | None, str]:
    """The scene of the scenario a recording was made from (its ``carma`` metadata: the
    scenario's source file, else its shipped name), and the scenario's name; (None, reason)
    when the recording does not say or the scenario cannot be loaded here."""
    from carma.errors import CarmaError
    from carma.sim.scenario import load_scenario

    info = metadata.get("carma", {})
    for key in ("scenario_source", "scenario"):
        name = info.get(key, "")
        if not name:
            continue
        try:
            scenario = load_scenario(name)
        except (CarmaError, OSError, ValueError) as exc:
            _log.info("recording scene: %s %r: %s", key, name, exc)
            continue
        return scene_provider(scenario), scenario.name
    return None, "the recording names no scenario this installation can load (no road is drawn)"
