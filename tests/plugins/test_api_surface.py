"""The plug-in API exports what plug-in authors use and nothing else, and the built-in
plug-ins import only it and the message types (what a third-party author can do)."""

from __future__ import annotations

import ast
from pathlib import Path

import carma.guidance.plugins as api
import carma.plugins

#: What authors use: base classes, services and their types, plan vocabulary, mobility
#: handler types, the entry-point group and the errors (see the module docstring).
EXPECTED = {
    "Plugin", "StrategicPlugin", "TacticalPlugin", "PlanResponse", "NO_REQUESTS",
    "PluginServices", "RouteView", "SpeedLimitSpan", "LaneSpan", "PiecewiseRoute", "VehicleState",
    "RoadwayObject", "SpeedLimitCommand", "UiInstructions", "InstructionType", "InstructionAction", "AlertLevel", "PubSub", "Publisher",
    "HostPosition", "HttpClient", "HttpResult", "HttpResponse",
    "Trajectory", "Dimension", "ManeuverPlanner", "VehicleLimits", "LongitudinalManeuver", "SpeedUp", "SlowDown",
    "SteadySpeed", "LateralManeuver", "LaneKeeping", "LaneChange", "ComplexManeuver", "ManeuverInputs",
    "LongitudinalCommand", "speed_loop_accel_mps2",  # what a speed command makes the vehicle do
    "ConflictSpace", "RequestDecision", "RequestOutcome", "MobilityAnswer", "ResponseReason",
    "ENTRY_POINT_GROUP",
    "PluginError", "ManeuverError", "TrajectoryError",
}

#: Machinery that must stay out of the API (it lives in its own modules).
INTERNALS = {"AccController", "AccParams", "LateralCommand", "LateralAction", "PluginState", "PluginEvent",
             "BUILTIN_PLUGINS", "discover_plugins", "load_plugin_class", "GuidanceError"}


def test_api_exports_exactly_the_author_surface() -> None:
    assert set(api.__all__) == EXPECTED
    assert len(api.__all__) == len(EXPECTED)
    for name in api.__all__:
        assert getattr(api, name) is not None, name


def test_api_does_not_reexport_internals() -> None:
    public = {name for name in vars(api) if not name.startswith("_")}
    assert not (INTERNALS & public)


def _carma_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("carma"):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("carma")}
    return found


def test_builtin_plugins_import_only_the_api_and_msgs() -> None:
    allowed = {"carma.guidance.plugins", "carma.msgs"}
    for path in sorted(Path(carma.plugins.__file__).parent.glob("*.py")):
        bad = {m for m in _carma_imports(path) if m not in allowed and not m.startswith("carma.plugins")}
        assert not bad, f"{path.name} imports {sorted(bad)}"


def test_builtin_plugins_use_only_exported_names() -> None:
    for path in sorted(Path(carma.plugins.__file__).parent.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "carma.guidance.plugins":
                missing = {a.name for a in node.names} - EXPECTED
                assert not missing, f"{path.name} imports {sorted(missing)} that the API does not export"
