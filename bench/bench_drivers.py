"""Hardware driver throughput: what each driver parses per second on one core.

    PYTHONPATH=src .venv/bin/python bench/bench_drivers.py [--quick] [--json out.json]

Each driver runs as it does on a vehicle (the carma_demo_sedan configuration), on a
simulated clock, with its input waiting in the device's queue; the time of the driver's
own read loop (``recv(timeout=0)``, DBC lookup and DLC check, cantools decode, the
message built and published) is measured, not the sender's:

- ``hw_can``: VEHICLE_SPEED and PEDALS frames from a python-can virtual bus -> CanVehicleData;
- ``hw_can`` with bad input: the same mix with every other frame malformed (bad DLC,
  unknown id): what a babbling bus costs;
- ``hw_radar_can``: 16 track slots + a status frame per scan -> RadarObjectList;
- ``hw_gnss_nmea``: GGA/GST/RMC/VTG epochs (4 sentences, one datagram) over UDP -> GnssFix;
- ``hw_dsrc_obu``: immediate-forward envelopes over UDP -> V2xFrame.

Rates are frames (sentences, datagrams) per second of the driver's read loop, the best of
``--repeat`` runs.  A vehicle bus at 500 kbit/s carries at most about 4,000 frames/s.
"""

from __future__ import annotations

import argparse
import json
import platform
import socket
import sys
import time
from pathlib import Path
from typing import Any

import can
import cantools

from carma.core import Context
from carma.core.node import Node
from carma.core.params import load_yaml
from carma.drivers.hardware.common import resolve_config_path
from carma.drivers.registry import load_driver
from carma.msgs import carma_msgs

_STACK = load_yaml(resolve_config_path("carma_demo_sedan/stack.yaml", "bench"))


def _params(section: str, **overrides: Any) -> dict[str, Any]:
    params = json.loads(json.dumps(_STACK["drivers"][section].get("params", {})))
    params.update(overrides)
    params["post_timeout_s"] = 1.0
    return params


class _Count(Node):
    def on_configure(self) -> None:
        self.n = 0
        self.create_subscription(self.params["type"], self.params["topic"], self._got)

    def _got(self, _msg: Any) -> None:
        self.n += 1


def _start(section: str, registry_name: str, params: dict[str, Any], out_type: type, out_topic: str
           ) -> tuple[Context, Any, _Count]:
    ctx = Context.simulated(seed=1)
    driver = ctx.add_node(load_driver(registry_name), section, "/veh1/drivers", params)
    sink = ctx.add_node(_Count, "sink", "/bench", {"type": out_type, "topic": out_topic})
    ctx.spin_for(0.05)  # POST: the bus or socket opens
    return ctx, driver, sink


def _drain(ctx: Context, driver: Any, poll: Any) -> float:
    """Seconds the driver's read loop takes to empty its input (messages delivered included)."""
    t0 = time.perf_counter()
    while poll():
        pass
    ctx.spin_for(0.0)  # deliver what was published
    return time.perf_counter() - t0


def bench_can(frames: int, malformed: bool = False) -> dict[str, Any]:
    channel = f"bench_can_{malformed}_{frames}"
    db = cantools.database.load_file(str(resolve_config_path("carma_demo_sedan/powertrain.dbc", "bench")))
    ctx, driver, sink = _start("can", "hw_can", _params("can", bus={"interface": "virtual", "channel": channel},
                                                           log_interval_s=1e6),
                               carma_msgs.CanVehicleData, "/veh1/drivers/can/vehicle_data")
    sender = can.Bus(interface="virtual", channel=channel)
    speed = db.get_message_by_name("VEHICLE_SPEED")
    pedals = db.get_message_by_name("PEDALS")
    good = [can.Message(arbitration_id=speed.frame_id, is_extended_id=False,
                        data=speed.encode({"WheelSpeed": 90.0, "LongAccel": 0.1, "YawRate": 0.5, "SpeedCounter": 1})),
            can.Message(arbitration_id=pedals.frame_id, is_extended_id=False,
                        data=pedals.encode({"BrakePedal": 0.0, "ThrottlePedal": 12.5}))]
    bad = [can.Message(arbitration_id=speed.frame_id, is_extended_id=False, data=b"\x01\x02"),
           can.Message(arbitration_id=0x7AB, is_extended_id=False, data=b"\x00" * 8)]
    for k in range(frames):
        sender.send(bad[(k // 2) % 2] if malformed and k % 2 else good[(k // 2) % 2])

    def poll() -> bool:
        before = driver.frames_read
        driver._poll()
        return driver.frames_read > before
    seconds = _drain(ctx, driver, poll)
    result = {"frames": driver.frames_read, "seconds": seconds, "frames_per_s": driver.frames_read / seconds,
              "published": sink.n, "bad_counted": driver.errors.total}
    sender.shutdown()
    ctx.shutdown()
    return result


def bench_radar(scans: int) -> dict[str, Any]:
    channel = f"bench_radar_{scans}"
    db = cantools.database.load_file(str(resolve_config_path("carma_demo_sedan/radar.dbc", "bench")))
    ctx, driver, sink = _start("radar", "hw_radar_can", _params("radar", bus={"interface": "virtual",
                                                                              "channel": channel}),
                               carma_msgs.RadarObjectList, "/veh1/drivers/radar/objects")
    sender = can.Bus(interface="virtual", channel=channel)
    frames = []
    for k in range(1, 17):
        m = db.get_message_by_name(f"RADAR_TRACK_{k:02d}")
        live = k <= 4
        frames.append(can.Message(arbitration_id=m.frame_id, is_extended_id=False, data=m.encode({
            "TrackId": k, "TrackStatus": 3 if live else 0, "TrackRange": 20.0 + 10 * k if live else 0.0,
            "TrackAngle": 1.0, "TrackRangeRate": -0.5, "TrackWidth": 1.5})))
    status = db.get_message_by_name("RADAR_STATUS")
    frames.append(can.Message(arbitration_id=status.frame_id, is_extended_id=False,
                              data=status.encode({"ScanIndex": 1, "RadarFault": 0, "Blocked": 0})))
    for _ in range(scans):
        for f in frames:
            sender.send(f)

    def poll() -> bool:
        before = driver.frames_read
        driver._poll()
        return driver.frames_read > before
    seconds = _drain(ctx, driver, poll)
    result = {"frames": driver.frames_read, "scans": sink.n, "seconds": seconds,
              "frames_per_s": driver.frames_read / seconds, "scans_per_s": sink.n / seconds}
    sender.shutdown()
    ctx.shutdown()
    return result


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_nmea(epochs: int, batch: int = 200) -> dict[str, Any]:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "drivers" / "hardware"))
    from loopback_vehicle import nmea_epoch

    port = _free_port()
    ctx, driver, sink = _start("gnss", "hw_gnss_nmea", _params("gnss", source=f"udp://127.0.0.1:{port}",
                                                                  epoch_gap_s=1e6),
                               carma_msgs.GnssFix, "/veh1/drivers/gnss/fix")
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    seconds = 0.0
    sent = 0
    while sent < epochs:  # in batches: a socket buffer holds a few hundred datagrams
        for k in range(min(batch, epochs - sent)):
            out.sendto(nmea_epoch(36000.0 + 0.1 * (sent + k), 38.97, -77.1, 70.0, 25.0, 45.0), ("127.0.0.1", port))
        sent += min(batch, epochs - sent)
        t0 = time.perf_counter()
        driver._poll()
        ctx.spin_for(0.0)
        seconds += time.perf_counter() - t0
    out.close()
    result = {"sentences": driver.sentences_read, "seconds": seconds,
              "sentences_per_s": driver.sentences_read / seconds, "fixes": sink.n, "fixes_per_s": sink.n / seconds,
              "bad_counted": driver.errors.total}
    ctx.shutdown()
    return result


def bench_obu(datagrams: int, batch: int = 200) -> dict[str, Any]:
    from carma.drivers.hardware.dsrc_obu import DEFAULT_OBU_MESSAGES, encode_envelope

    port = _free_port()
    ctx, driver, sink = _start("dsrc", "hw_dsrc_obu", _params("dsrc", listen_host="127.0.0.1", listen_port=port,
                                                                 obu_host="127.0.0.1"),
                               carma_msgs.V2xFrame, "/veh1/drivers/comms/inbound")
    bsm = bytes([0x00, 0x14, 0x25]) + bytes(range(40))
    envelope = encode_envelope("BSM", DEFAULT_OBU_MESSAGES["BSM"], bsm)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    seconds = 0.0
    sent = 0
    while sent < datagrams:
        n = min(batch, datagrams - sent)
        for _ in range(n):
            out.sendto(envelope, ("127.0.0.1", port))
        sent += n
        t0 = time.perf_counter()
        driver._poll()
        ctx.spin_for(0.0)
        seconds += time.perf_counter() - t0
    out.close()
    result = {"datagrams": driver.rx_frames, "seconds": seconds, "datagrams_per_s": driver.rx_frames / seconds,
              "published": sink.n}
    ctx.shutdown()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller inputs (a smoke run)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    scale = 0.1 if args.quick else 1.0

    def best(fn: Any, *a: Any, key: str) -> dict[str, Any]:
        runs = [fn(*a) for _ in range(args.repeat)]
        return max(runs, key=lambda r: r[key])

    results = {
        "python": platform.python_version(), "python_can": can.__version__, "cantools": cantools.__version__,
        "hw_can": best(bench_can, int(40000 * scale), key="frames_per_s"),
        "hw_can_half_malformed": best(bench_can, int(40000 * scale), True, key="frames_per_s"),
        "hw_radar_can": best(bench_radar, int(2000 * scale), key="frames_per_s"),
        "hw_gnss_nmea": best(bench_nmea, int(10000 * scale), key="sentences_per_s"),
        "hw_dsrc_obu": best(bench_obu, int(10000 * scale), key="datagrams_per_s"),
    }
    for name in ("hw_can", "hw_can_half_malformed", "hw_radar_can"):
        r = results[name]
        print(f"{name:24s} {r['frames_per_s']:>10,.0f} frames/s  ({r['frames']} frames in {r['seconds']:.3f} s)")
    r = results["hw_radar_can"]
    print(f"{'hw_radar_can scans':24s} {r['scans_per_s']:>10,.0f} scans/s   (17 frames each)")
    r = results["hw_gnss_nmea"]
    print(f"{'hw_gnss_nmea':24s} {r['sentences_per_s']:>10,.0f} sentences/s ({r['fixes_per_s']:,.0f} fixes/s)")
    r = results["hw_dsrc_obu"]
    print(f"{'hw_dsrc_obu':24s} {r['datagrams_per_s']:>10,.0f} datagrams/s (immediate-forward envelopes)")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
