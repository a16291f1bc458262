"""One CARMA vehicle: the nodes of every layer, composed in a namespace ``/<vehicle_id>``.

This is the seed's "Deployment Configuration" in code: drivers (by registry name), the
interface manager, the transform server, the vehicle environment (route, sensor fusion,
roadway, Message node) and guidance.  It is used by ``carma sim run`` for each CARMA
vehicle of a scenario and works the same over either transport.

The per-vehicle configuration (a scenario vehicle's ``config`` mapping, or a file) is
validated here, when it is loaded: every section is checked against the schema of the
node it configures, and errors name the source, the dotted key and the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from carma.core.errors import ConfigError
from carma.core.params import validate_params
from carma.core.vehicle import VEHICLES_DIR, VehicleCharacteristics, load_vehicle_characteristics

__all__ = ["DriverEntry", "StackConfig", "VehicleStack", "add_vehicle_stack", "load_stack_config",
           "stack_characteristics", "controller_limits", "DEFAULT_DRIVERS", "VEHICLE_LIMITED_CONTROLLERS"]


@dataclass
class DriverEntry:
    driver: str
    enabled: bool = True
    params: dict[str, Any] = field(default_factory=dict)


def _default_drivers() -> dict[str, DriverEntry]:
    return {
        "gnss": DriverEntry("sim_gnss"),
        "can": DriverEntry("sim_can"),
        "controller": DriverEntry("sim_controller"),
        "steering": DriverEntry("sim_steering"),
        "radar": DriverEntry("sim_radar"),
        "dsrc": DriverEntry("sim_dsrc"),
        "cellular": DriverEntry("sim_cellular"),
    }


DEFAULT_DRIVERS = tuple(_default_drivers())


@dataclass
class StackConfig:
    """Configuration of one vehicle's platform, section by section."""

    vehicle: str = field(default="default", metadata={"help": "vehicle file: a name in data/vehicles or a path"})
    characteristics: dict[str, Any] = field(default_factory=dict)
    drivers: dict[str, DriverEntry] = field(default_factory=_default_drivers)
    interface_manager: dict[str, Any] = field(default_factory=dict)
    transform: dict[str, Any] = field(default_factory=dict)
    route: dict[str, Any] = field(default_factory=dict)
    sensor_fusion: dict[str, Any] = field(default_factory=dict)
    roadway: dict[str, Any] = field(default_factory=dict)
    message: dict[str, Any] = field(default_factory=dict)
    guidance: dict[str, Any] = field(default_factory=dict)


@dataclass
class VehicleStack:
    vehicle_id: str
    characteristics: VehicleCharacteristics
    nodes: dict[str, Any]
    route: Any = None  # the route the vehicle follows (carma.environment.route.Route; shared, frozen)


def load_stack_config(data: dict[str, Any] | None, source: str) -> StackConfig:
    data = dict(data or {})
    drivers = data.pop("drivers", None)
    config = validate_params(StackConfig, data, source)
    if drivers is not None:
        if not isinstance(drivers, dict):
            raise ConfigError(f"{source}: key 'drivers': expected a mapping of driver entries")
        merged = _default_drivers()
        for name, entry in drivers.items():
            where = f"{source}: key 'drivers.{name}'"
            if entry is None or entry is False:
                merged.pop(name, None)
                continue
            if not isinstance(entry, dict):
                raise ConfigError(f"{where}: expected a mapping (driver, enabled, params)")
            base = merged.get(name)
            raw = {"driver": base.driver, "params": dict(base.params)} if base else {}
            raw.update(entry)
            merged[name] = validate_params(DriverEntry, raw, source, prefix=f"drivers.{name}")
        config.drivers = merged
    return config


def stack_characteristics(config: StackConfig, source: str = "vehicle config") -> VehicleCharacteristics:
    path = Path(config.vehicle)
    if not path.suffix:
        path = VEHICLES_DIR / f"{config.vehicle}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in VEHICLES_DIR.glob("*.yaml")))
        raise ConfigError(f"{source}: key 'vehicle': no vehicle file {config.vehicle!r} (shipped: {known})")
    layers: list[Any] = [] if path.samefile(VEHICLES_DIR / "default.yaml") else [path]
    if config.characteristics:
        layers.append((f"{source} (characteristics)", config.characteristics))
    return load_vehicle_characteristics(*layers)


#: Controller drivers whose ``control`` limits come from the vehicle characteristics.
VEHICLE_LIMITED_CONTROLLERS = ("sim_controller", "hw_controller_can")


def controller_limits(vehicle: VehicleCharacteristics, control: Any, source: str,
                      origins: dict[str, str] | None = None, prefix: str = "control") -> dict[str, Any]:
    """The controller driver's ``control`` section with its limits from the vehicle
    (acceleration = max_accel_mps2, deceleration = max_decel_mps2, speed = max_speed_mps);
    a configured limit above the vehicle's is a ConfigError."""
    merged = dict(control or {})
    origins = origins or {}
    for key, vehicle_key in (("max_accel_mps2", "max_accel_mps2"), ("max_decel_mps2", "max_decel_mps2"),
                             ("max_speed_mps", "max_speed_mps")):
        ceiling = float(getattr(vehicle, vehicle_key))
        value = merged.get(key)
        if value is None:
            merged[key] = ceiling
        elif isinstance(value, (int, float)) and value > ceiling + 1e-9:
            dotted = f"{prefix}.{key}"
            raise ConfigError(f"{origins.get(dotted, source)}: key '{dotted}': {value:g} exceeds the "
                              f"vehicle's {vehicle_key} {ceiling:g}")
    from carma.drivers.sim.controller import ControllerConfig

    defaults = ControllerConfig()
    for key, limit in (("default_accel_mps2", "max_accel_mps2"), ("default_decel_mps2", "max_decel_mps2"),
                       ("timeout_decel_mps2", "max_decel_mps2")):
        if merged.get(key) is None:  # the driver's default, but never above the vehicle's limit
            merged[key] = min(getattr(defaults, key), merged[limit])
    return merged


def _load_route(route_name: str, route_dir: str) -> Any:
    """The named route, shared and frozen, from the process's route store of ``route_dir``
    (the same store the route node uses: nothing is parsed twice)."""
    from carma.environment.route.store import RouteStore, route_directory_path

    directory = route_directory_path(route_dir)
    store = RouteStore.shared(directory)
    route = store.get(route_name)
    if route is None:
        raise ConfigError(f"route {route_name!r}: not found in {directory} (known: {', '.join(store.names())})")
    return route


#: Simulated radars whose mount is the vehicle's ``radar_offset_m`` (the one source: sensor
#: fusion places detections from the same point).
VEHICLE_MOUNTED_RADARS = ("sim_radar",)


def radar_mount(vehicle: VehicleCharacteristics, radar: Any, source: str,
                origins: dict[str, str] | None, key: str) -> dict[str, Any]:
    """The radar section with the mount from the vehicle; a mount set on the driver is refused,
    because sensor fusion would place detections from another point."""
    radar = dict(radar or {})
    for axis in ("mount_x_m", "mount_y_m"):
        if axis in radar:
            where = (origins or {}).get(f"{key}.{axis}", source)
            raise ConfigError(f"{where}: key '{key}.{axis}': the radar mount is the vehicle's "
                              f"radar_offset_m (set characteristics.radar_offset_m instead)")
    radar["mount_x_m"], radar["mount_y_m"] = vehicle.radar_offset_m[0], vehicle.radar_offset_m[1]
    return radar


def driver_params(name: str, entry: DriverEntry, vehicle_id: str, vehicle: VehicleCharacteristics,
                  source: str, origins: Any = None) -> dict[str, Any]:
    """The parameters the platform gives driver ``name``: its own, the vehicle id, and for
    controllers and radars the vehicle's limits and mount (checked against the vehicle)."""
    params = {"vehicle_id": vehicle_id, **entry.params}
    if entry.driver in VEHICLE_LIMITED_CONTROLLERS:
        params["control"] = controller_limits(vehicle, entry.params.get("control"), source, origins,
                                              f"drivers.{name}.params.control")
    if entry.driver in VEHICLE_MOUNTED_RADARS:
        params["radar"] = radar_mount(vehicle, entry.params.get("radar"), source, origins,
                                      f"drivers.{name}.params.radar")
    return params


def add_vehicle_stack(ctx: Any, vehicle_id: str, route_name: str | None,
                      config: StackConfig | dict[str, Any] | None = None, *,
                      source: str = "vehicle config", origins: dict[str, str] | None = None) -> VehicleStack:
    """Add every node of one CARMA vehicle to ``ctx`` under ``/<vehicle_id>``.

    ``origins`` maps dotted config keys to the file or argument that set them (see
    :class:`~carma.core.params.ConfigLayers`), so an error names the right layer."""
    from carma.drivers.launch import DriverSpec, start_driver
    from carma.environment.roadway.node import RoadwayNode
    from carma.environment.route.node import RouteNode
    from carma.environment.sensor_fusion.node import SensorFusionNode
    from carma.environment.transform.node import TransformServerNode
    from carma.environment.v2x.node import MessageNode
    from carma.guidance.node import GuidanceNode
    from carma.interface_manager.node import InterfaceManagerNode

    if not isinstance(config, StackConfig):
        config = load_stack_config(config, source)
    vehicle = stack_characteristics(config, source)
    base = f"/{vehicle_id}"
    env = f"{base}/environment"
    nodes: dict[str, Any] = {}

    def section(name: str, defaults: dict[str, Any]) -> dict[str, Any]:
        merged = dict(defaults)
        merged.update(getattr(config, name))
        return merged

    for name, entry in config.drivers.items():
        if not entry.enabled:
            continue
        params = driver_params(name, entry, vehicle_id, vehicle, source, origins)
        nodes[f"drivers/{name}"] = start_driver(ctx, vehicle_id, DriverSpec(entry.driver, name, params),
                                                origins=origins, prefix=f"drivers.{name}.params")
    nodes["interface_manager"] = ctx.add_node(
        InterfaceManagerNode, "interface_manager", base, section("interface_manager", {}),
        params_source=f"{source}: interface_manager",
        params_origins=origins, params_prefix="interface_manager")
    nodes["transform"] = ctx.add_node(TransformServerNode, "transform_server", base,
                                      section("transform", {}), params_source=f"{source}: transform",
        params_origins=origins, params_prefix="transform")
    route_params = section("route", {"auto_start": True})
    if route_name:
        route_params.setdefault("route_name", route_name)
    route = (_load_route(route_params["route_name"], route_params.get("route_directory", ""))
             if route_params.get("route_name") else None)
    # The map origin is the route's first waypoint, so the map frame is the route's frame.
    origin = {} if route is None else {
        "map_origin_latitude_deg": route.frame.origin.latitude_deg,
        "map_origin_longitude_deg": route.frame.origin.longitude_deg,
        "map_origin_altitude_m": route.frame.origin.altitude_m}
    nodes["route"] = ctx.add_node(RouteNode, "route", env, route_params, params_source=f"{source}: route",
        params_origins=origins, params_prefix="route")
    nodes["sensor_fusion"] = ctx.add_node(
        SensorFusionNode, "sensor_fusion", env,
        section("sensor_fusion", {**origin, "radar_mount_x_m": vehicle.radar_offset_m[0],
                                  "radar_mount_y_m": vehicle.radar_offset_m[1]}),
        params_source=f"{source}: sensor_fusion",
        params_origins=origins, params_prefix="sensor_fusion")
    nodes["roadway"] = ctx.add_node(RoadwayNode, "roadway", env, section("roadway", dict(origin)),
                                    params_source=f"{source}: roadway",
        params_origins=origins, params_prefix="roadway")
    nodes["message"] = ctx.add_node(
        MessageNode, "message", env,
        section("message", {"static_id": vehicle_id, "vehicle_length_m": vehicle.length_m,
                            "vehicle_width_m": vehicle.width_m}),
        params_source=f"{source}: message",
        params_origins=origins, params_prefix="message")
    # Every unset guidance limit comes from the vehicle; one above the vehicle's is refused.
    guidance_params = section("guidance", {})  # its route comes from the route node (active_route)
    nodes["guidance"] = ctx.add_node(GuidanceNode, "guidance", f"{base}/guidance", guidance_params,
                                     params_source=f"{source}: guidance",
        params_origins=origins, params_prefix="guidance", vehicle=vehicle,
        static_id=nodes["message"].params.static_id)  # one V2X identity: the Message node's
    return VehicleStack(vehicle_id, vehicle, nodes, route)
