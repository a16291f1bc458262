"""End to end: a CARMA vehicle whose drivers are all the real ones (carma_demo_sedan) against a
loopback vehicle that plays the CAN buses, the GNSS stream and the OBU on this machine: in a
thread (CAN on python-can's virtual bus), and in its own process (CAN over TCP on 127.0.0.1 in
the socketcand protocol, python-can's ``socketcand`` interface).

The platform runs on the wall clock; the operator engages guidance; the test sees guidance's
speed commands arrive as CONTROL_COMMAND frames with Enable set, the car speed up, the light
bar show ENGAGED and the host's BSMs reach the OBU in immediate-forward envelopes."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pymap3d
import yaml

from carma.core import Context
from carma.core.params import load_yaml
from carma.drivers.hardware.common import resolve_config_path
from hw_devices import fresh_channel, free_udp_port
from loopback_vehicle import LoopbackVehicle

VECTORS = json.loads((Path(__file__).resolve().parents[2] / "v2x" / "data" / "extra_vectors.json").read_text())
NEIGHBOUR_BSM = bytes.fromhex(next(v["hex"] for v in VECTORS if v["type"] == "BSM"))
ROUTE = "freeway_speed_zones"


def _route_start() -> tuple[tuple[float, float, float], float]:
    from carma.environment.route.store import RouteStore, route_directory_path

    path = route_directory_path(None) / f"{ROUTE}.yaml"
    waypoints = yaml.safe_load(path.read_text())["waypoints"]
    a, b = waypoints[0], waypoints[1]
    east, north, _up = pymap3d.geodetic2enu(b["latitude"], b["longitude"], b["altitude_m"],
                                            a["latitude"], a["longitude"], a["altitude_m"])
    assert RouteStore.shared(route_directory_path(None)).get(ROUTE) is not None
    return (a["latitude"], a["longitude"], a["altitude_m"]), math.degrees(math.atan2(east, north)) % 360.0


def demo_stack(pt: str | dict[str, Any], radar: str | dict[str, Any], gnss_port: int, obu_port: int,
               driver_port: int) -> dict:
    """The shipped stack file with its devices pointed at the loopback vehicle (a bus is a
    virtual channel name or a full bus section)."""
    stack = load_yaml(resolve_config_path("carma_demo_sedan/stack.yaml", "e2e"))
    d = stack["drivers"]
    for name in ("can", "controller", "lights"):
        d[name]["params"]["bus"] = pt if isinstance(pt, dict) else {"interface": "virtual", "channel": pt}
    d["radar"]["params"]["bus"] = radar if isinstance(radar, dict) else {"interface": "virtual", "channel": radar}
    d["gnss"]["params"]["source"] = f"udp://127.0.0.1:{gnss_port}"
    d["dsrc"]["params"].update(obu_host="127.0.0.1", obu_port=obu_port, listen_host="127.0.0.1",
                               listen_port=driver_port)
    stack["interface_manager"] = {"driver_wait_time_s": 1.0}
    return stack


def test_carma_vehicle_on_hardware_drivers_engages_and_commands_speed_over_can() -> None:
    from carma.platform import add_vehicle_stack
    from carma.sim.operator import SimOperatorNode

    origin, heading = _route_start()
    pt, radar = fresh_channel("e2e_pt"), fresh_channel("e2e_radar")
    gnss_port, obu_port, driver_port = free_udp_port(), free_udp_port(), free_udp_port()
    vehicle = LoopbackVehicle(powertrain_channel=pt, radar_channel=radar, gnss_port=gnss_port, obu_port=obu_port,
                              driver_port=driver_port, origin=origin, heading_deg=heading, start_downtrack_m=20.0,
                              speed_mps=15.0, neighbour_bsm=NEIGHBOUR_BSM)
    ctx = Context.realtime(seed=1)
    started = time.monotonic()
    vehicle.start()  # the car is on before the platform boots
    try:
        stack = add_vehicle_stack(ctx, "veh1", ROUTE, demo_stack(pt, radar, gnss_port, obu_port, driver_port),
                                  source="carma_demo_sedan (e2e)")
        assert ctx.failures == [], ctx.failures
        operator = ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", {"engage_at_s": 1.0, "retry_period_s": 0.5})

        def commanded() -> bool:
            with vehicle.lock:
                return any(c["Enable"] and c["SpeedCmd"] > 15.5 for _t, c in vehicle.commands)
        ctx.spin_until_done(lambda: operator.engaged_at_s is not None and commanded(), timeout_s=15.0)
        ctx.spin_for(2.0)  # guidance drives for a while
        with vehicle.lock:
            commands = list(vehicle.commands)
            lights = list(vehicle.lights)
            envelopes = list(vehicle.obu_envelopes)
        drivers = {name: node for name, node in stack.nodes.items() if name.startswith("drivers/")}
        states = {name: node.health.state.name for name, node in drivers.items()}
        assert operator.engaged_at_s is not None, (operator.last_answer, operator.guidance_state, states)
        enabled = [c for _t, c in commands if c["Enable"]]
        assert enabled, f"no enabled command frame; drivers: {states}"
        assert max(c["SpeedCmd"] for c in enabled) > 15.5  # guidance speeds up toward the 65 mph limit
        assert all(0.0 < c["MaxAccel"] <= 2.0 + 1e-9 for c in enabled)  # the vehicle's limit
        assert vehicle.v_mps > 15.2
        assert 2 in lights  # the light bar showed ENGAGED
        bsms = [p for p, psid in envelopes if psid == 0x20]
        assert len(bsms) >= 10 and all(p[:2] == b"\x00\x14" for p in bsms)
        assert all(state in ("OPERATIONAL", "DEGRADED") for state in states.values()), states
        for name in ("can", "gnss", "controller", "radar", "dsrc", "lights"):
            assert drivers[f"drivers/{name}"].health.state.name == "OPERATIONAL", (name, states)
        assert drivers["drivers/dsrc"].rx_frames >= 10
        assert time.monotonic() - started < 20.0
    finally:
        vehicle.stop()
        if vehicle.is_alive():
            vehicle.join(2.0)
        ctx.shutdown()


def test_carma_vehicle_on_hardware_drivers_against_a_vehicle_process_over_socketcand() -> None:
    from carma.platform import add_vehicle_stack
    from carma.sim.operator import SimOperatorNode

    import carma

    origin, heading = _route_start()
    gnss_port, driver_port = free_udp_port(), free_udp_port()
    env = dict(os.environ, PYTHONPATH=str(Path(carma.__file__).resolve().parents[1]))
    process = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("loopback_vehicle.py")), "--gnss-port", str(gnss_port),
         "--driver-port", str(driver_port), "--origin", *map(str, origin), "--heading-deg", str(heading),
         "--neighbour-bsm", NEIGHBOUR_BSM.hex(), "--duration", "40"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    ctx = Context.realtime(seed=1)
    started = time.monotonic()
    try:
        ports = json.loads(process.stdout.readline())
        bus = {"interface": "socketcand", "channel": "can0",
               "options": {"host": "127.0.0.1", "port": ports["powertrain_port"]}}
        radar = {"interface": "socketcand", "channel": "can1",
                 "options": {"host": "127.0.0.1", "port": ports["radar_port"]}}
        stack = add_vehicle_stack(ctx, "veh1", ROUTE, demo_stack(bus, radar, gnss_port, ports["obu_port"],
                                                                 driver_port), source="carma_demo_sedan (e2e)")
        assert ctx.failures == [], ctx.failures
        operator = ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", {"engage_at_s": 1.0, "retry_period_s": 0.5})
        controller = stack.nodes["drivers/controller"]
        ctx.spin_until_done(lambda: operator.engaged_at_s is not None and controller.commands_sent > 0
                            and controller.logic.enabled, timeout_s=15.0)
        ctx.spin_for(3.0)
        process.stdin.write("report\n")
        process.stdin.flush()
        seen = json.loads(process.stdout.readline())
        states = {n: d.health.state.name for n, d in stack.nodes.items() if n.startswith("drivers/")}
        assert operator.engaged_at_s is not None, (operator.last_answer, states)
        assert seen["enabled_commands"] > 0 and seen["max_speed_cmd_mps"] > 15.5, (seen, states)
        assert 0.0 < seen["max_accel_limit_mps2"] <= 2.0 + 1e-9
        assert seen["speed_mps"] > 15.2 and 2 in seen["lights"] and seen["bsm_envelopes"] >= 10, seen
        for name in ("can", "gnss", "controller", "radar", "dsrc", "lights"):
            assert states[f"drivers/{name}"] == "OPERATIONAL", (name, states)
        assert time.monotonic() - started < 25.0
    finally:
        ctx.shutdown()
        if process.stdin:
            process.stdin.close()
        try:
            process.wait(5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(2.0)


def test_every_builtin_hardware_driver_runs_the_contract_suite() -> None:
    from carma.drivers.registry import BUILTIN_DRIVERS
    import test_hw_can
    import test_hw_dsrc_obu
    import test_hw_gnss_nmea
    import test_hw_radar_controller

    covered = {test_hw_gnss_nmea.HARNESS.driver, test_hw_dsrc_obu.HARNESS.driver,
               *(h.driver for h in test_hw_can.HARNESSES + test_hw_radar_controller.HARNESSES)}
    assert {n for n in BUILTIN_DRIVERS if n.startswith("hw_")} == covered
