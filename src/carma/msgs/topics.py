"""The platform's topic table: every topic of one vehicle's stack, named once.

Each :class:`TopicSpec` gives the topic's name relative to the vehicle namespace
(``/<vehicle>``), its message type, the rate its publisher is expected to keep (0 for
event topics) and the node that publishes it.  The environment nodes (sensor fusion,
roadway, route, Message), guidance (its own topics and the mobility router's), the
interface manager, the metrics collector and the sim operator take names from here instead
of spelling them (:func:`resolve`: a node parameter naming another topic wins), so a
renamed topic changes in one place (openpilot's ``services.py`` plays the same role).
Drivers name their topics after their instance; guidance binds the controller's command
topics from the capability answer.

    from carma.msgs import topics
    topics.HOST_STATE.name                  # "environment/host_state"
    topics.HOST_STATE.under("/veh1")        # "/veh1/environment/host_state"
    topics.HOST_STATE.msg_type              # carma_msgs.HostState

The world's own topics (``/sim/...``) are not per vehicle and are listed as
``WORLD_TOPICS``; the simulated device bus of a vehicle (``/<vehicle>/sim/...``) is in the
table because the simulated drivers and the metrics both use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["TopicSpec", "VEHICLE_TOPICS", "WORLD_TOPICS", "MOBILITY_INBOUND", "MOBILITY_OUTBOUND", "by_name",
           "resolve", "vehicle_topic"]


@dataclass(frozen=True)
class TopicSpec:
    """One topic: ``name`` relative to the vehicle namespace (absolute for world topics)."""

    name: str
    type_name: str          # "carma_msgs/msg/HostState"
    rate_hz: float          # expected publication rate; 0.0 for event topics
    publisher: str          # the node (relative to the vehicle namespace) that publishes it
    description: str = ""

    @property
    def msg_type(self) -> Any:
        """The message class (resolved on use: ``carma.msgs`` builds its types at import)."""
        from carma import msgs

        return msgs.get_type(self.type_name)

    def under(self, vehicle_ns: str) -> str:
        """The absolute name under ``vehicle_ns`` (``/veh1`` or ``veh1``)."""
        if self.name.startswith("/"):
            return self.name
        ns = "/" + vehicle_ns.strip("/")
        return f"{ns}/{self.name}" if ns != "/" else f"/{self.name}"

    @property
    def period_s(self) -> float:
        """The expected period [s] (``inf`` for event topics)."""
        return 1.0 / self.rate_hz if self.rate_hz > 0 else float("inf")


def _t(name: str, type_name: str, rate_hz: float, publisher: str, description: str = "") -> TopicSpec:
    """A spec; ``type_name`` is a carma_msgs name (``HostState``), ``TFMessage``, or
    ``package/Name`` for another package's type (``std_msgs/String``)."""
    if "/" in type_name:
        package, _, type_name = type_name.partition("/")
    else:
        package = "tf2_msgs" if type_name == "TFMessage" else "carma_msgs"
    return TopicSpec(name, f"{package}/msg/{type_name}", rate_hz, publisher, description)


# -- environment ----------------------------------------------------------------------------
HOST_STATE = _t("environment/host_state", "HostState", 10.0, "environment/sensor_fusion",
                "fused host state (map frame), 10 Hz")
TRACKED_OBJECTS = _t("environment/tracked_objects", "ExternalObjectList", 10.0, "environment/sensor_fusion",
                     "fused radar and V2X tracks")
ROUTE_STATE = _t("environment/route_state", "RouteState", 10.0, "environment/route",
                 "host position on the active route, at the host-state rate")
ROUTE_EVENT = _t("environment/route_event", "RouteEvent", 0.0, "environment/route")
ACTIVE_ROUTE = _t("environment/active_route", "ActiveRoute", 0.5, "environment/route",
                  "the active route (geometry, overrides in force, revision): on change and every 2 s")
ROUTE_OVERRIDES = _t("environment/route_overrides", "RouteOverride", 0.0, "environment/message",
                     "infrastructure instructions (TIMs, speed harmonization)")
ROADWAY_OBSTACLES = _t("environment/roadway_obstacles", "RoadwayObstacleList", 10.0, "environment/roadway",
                       "tracked objects in route space")
BSM_INBOUND = _t("environment/bsm_inbound", "BSM", 0.0, "environment/message")
SPAT_INBOUND = _t("environment/spat_inbound", "Spat", 0.0, "environment/message")
MAP_INBOUND = _t("environment/map_inbound", "Map", 0.0, "environment/message")
MOBILITY_REQUEST_INBOUND = _t("environment/mobility_request_inbound", "MobilityRequest", 0.0, "environment/message")
MOBILITY_RESPONSE_INBOUND = _t("environment/mobility_response_inbound", "MobilityResponse", 0.0,
                               "environment/message")
MOBILITY_PATH_INBOUND = _t("environment/mobility_path_inbound", "MobilityPath", 0.0, "environment/message")
MOBILITY_OPERATION_INBOUND = _t("environment/mobility_operation_inbound", "MobilityOperation", 0.0,
                                "environment/message")
MOBILITY_REQUEST_OUTBOUND = _t("environment/mobility_request_outbound", "MobilityRequest", 0.0, "guidance/guidance")
MOBILITY_RESPONSE_OUTBOUND = _t("environment/mobility_response_outbound", "MobilityResponse", 0.0, "guidance/guidance")
MOBILITY_PATH_OUTBOUND = _t("environment/mobility_path_outbound", "MobilityPath", 0.0, "guidance/guidance")
MOBILITY_OPERATION_OUTBOUND = _t("environment/mobility_operation_outbound", "MobilityOperation", 0.0, "guidance/guidance")

# -- guidance -------------------------------------------------------------------------------
GUIDANCE_STATE = _t("guidance/state", "GuidanceState", 1.0, "guidance/guidance", "also on every state change")
GUIDANCE_PLAN = _t("guidance/plan", "TrajectoryPlan", 0.0, "guidance/guidance", "every plan made")
SAFETY_INTERVENTION = _t("guidance/safety_intervention", "SafetyIntervention", 0.0, "guidance/guidance",
                         "every change of the forward-collision guard's level")
PLATOONING_INFO = _t("guidance/platooning/info", "PlatooningInfo", 10.0, "guidance/guidance",
                     "the platooning plug-in's platoon view: with every STATUS period and on change")
PLATOONING_EVENTS = _t("guidance/platooning/events", "PlatoonEvent", 0.0, "guidance/guidance",
                       "negotiations, joins, departures, member losses, ACC fallbacks")

# -- vehicle-wide ---------------------------------------------------------------------------
SYSTEM_ALERT = _t("system_alert", "SystemAlert", 0.0, "(any node)")
UI_INSTRUCTIONS = _t("ui/instructions", "UiInstruction", 0.0, "guidance/guidance", "operator instructions")
OPERATOR_SPEED_LIMIT = _t("ui/speed_limit", "OperatorSpeedLimit", 0.0, "ui/operator",
                           "the operator's speed limit for the host (the latest one holds; active false clears it)")
CAPABILITIES = _t("interface_manager/capabilities", "SystemCapability", 1.0, "interface_manager",
                  "also on every change")
DRIVER_DISCOVERY = _t("drivers/discovery", "DriverStatus", 1.0, "drivers/*")

# -- drivers (the controller's command topics are bound from the capability answer) ----------
CONTROLLER_CMD = _t("drivers/controller/cmd", "SpeedAccel", 10.0, "guidance/guidance")
STEERING_CMD = _t("drivers/steering/cmd", "LateralControl", 10.0, "guidance/guidance")
ROBOT_STATUS = _t("drivers/controller/robot_status", "RobotStatus", 10.0, "drivers/controller")
GNSS_FIX = _t("drivers/gnss/fix", "GnssFix", 10.0, "drivers/gnss")
CAN_VEHICLE_DATA = _t("drivers/can/vehicle_data", "CanVehicleData", 20.0, "drivers/can")
RADAR_OBJECTS = _t("drivers/radar/objects", "RadarObjectList", 10.0, "drivers/radar")
COMMS_INBOUND = _t("drivers/comms/inbound", "V2xFrame", 0.0, "drivers/dsrc", "received V2X frames")
LIGHTS_MODE = _t("drivers/lights/mode", "std_msgs/String", 0.0, "drivers/lights",
                  "the condition the light bar is told to show (inactive, available, engaged, platoon_leader, "
                  "platoon_follower, takeover), on change")
COMMS_OUTBOUND = _t("drivers/comms/outbound", "V2xFrame", 0.0, "environment/message", "V2X frames to send")
TF = _t("tf", "TFMessage", 10.0, "environment/roadway")
TF_STATIC = _t("tf_static", "TFMessage", 0.0, "environment/roadway")

# -- the simulated device bus of one vehicle ------------------------------------------------
SIM_TRUTH = _t("sim/truth", "SimVehicleTruth", 10.0, "/sim/world")
SIM_SURROUNDINGS = _t("sim/surroundings", "SimObjectList", 10.0, "/sim/world")
SIM_FAULTS = _t("sim/faults", "SimFault", 0.0, "/sim/world")
SIM_ACTUATOR_CMD = _t("sim/actuator_cmd", "SimActuatorCommand", 20.0, "drivers/controller")
SIM_RADIO_RX = _t("sim/radio/rx", "SimRadioFrame", 0.0, "/sim/world")

#: The four mobility message kinds, as the Message node and guidance's router name them.
MOBILITY_INBOUND: dict[str, TopicSpec] = {
    "request": MOBILITY_REQUEST_INBOUND, "response": MOBILITY_RESPONSE_INBOUND,
    "path": MOBILITY_PATH_INBOUND, "operation": MOBILITY_OPERATION_INBOUND}
MOBILITY_OUTBOUND: dict[str, TopicSpec] = {
    "request": MOBILITY_REQUEST_OUTBOUND, "response": MOBILITY_RESPONSE_OUTBOUND,
    "path": MOBILITY_PATH_OUTBOUND, "operation": MOBILITY_OPERATION_OUTBOUND}

VEHICLE_TOPICS: tuple[TopicSpec, ...] = tuple(
    v for v in dict(globals()).values() if isinstance(v, TopicSpec))

# -- the world (absolute names) -------------------------------------------------------------
SIM_EVENTS = _t("/sim/events", "SimEvent", 0.0, "/sim/world")
SIM_WORLD_STATE = _t("/sim/world_state", "SimWorldState", 10.0, "/sim/world")
SIM_SIGNALS = _t("/sim/signals", "SimSignalState", 10.0, "/sim/world")
SIM_RADIO_TX = _t("/sim/radio/tx", "SimRadioFrame", 0.0, "(every simulated radio)")

WORLD_TOPICS: tuple[TopicSpec, ...] = (SIM_EVENTS, SIM_WORLD_STATE, SIM_SIGNALS, SIM_RADIO_TX)

_BY_NAME = {t.name: t for t in VEHICLE_TOPICS + WORLD_TOPICS}


def by_name(name: str) -> TopicSpec:
    """The spec of a table entry by its (relative or world) name; KeyError names the topic."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"topic {name!r} is not in the platform topic table (carma.msgs.topics)") from None


def vehicle_topic(vehicle_id: str, spec: TopicSpec) -> str:
    """``spec``'s absolute name for vehicle ``vehicle_id``."""
    return spec.under(vehicle_id)


def resolve(spec: TopicSpec, vehicle_ns: str, override: str = "") -> str:
    """The topic a node of vehicle ``vehicle_ns`` uses for ``spec``: ``override`` when a
    parameter names another topic (the node resolves it as any name), else the table's."""
    return override or spec.under(vehicle_ns)
