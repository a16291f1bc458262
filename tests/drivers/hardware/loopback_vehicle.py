"""A loopback "vehicle" for the end-to-end test: the devices of carma_demo_sedan, played on
this machine over the drivers' real protocols, in a thread (CAN on python-can's ``virtual``
bus) or in its own process (``python loopback_vehicle.py ...``: CAN served over TCP in the
socketcand protocol, which python-can's ``socketcand`` interface speaks).

* the vehicle bus: VEHICLE_SPEED, PEDALS, ACC_STATUS
  from the plant; it reads CONTROL_COMMAND and answers CONTROL_STATUS like the low-level
  controller; LIGHTS_STATUS echoes the light bar's mode;
* the radar bus (another channel or server): 16 empty track slots and RADAR_STATUS per 20 Hz scan;
* the GNSS receiver: one NMEA datagram per 10 Hz epoch (GGA, GST, RMC, VTG) to UDP;
* the OBU: listens for immediate-forward envelopes, forwards a neighbour's BSM every 0.1 s.

The plant: the car drives along the route's first segment (a straight line from its first
waypoint, on a fixed heading); while the command frame's Enable is set its acceleration
tracks the commanded speed within MaxAccel/MaxDecel through a first-order lag, otherwise
the human holds the speed.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from typing import Any

import can
import cantools

from carma.drivers.hardware.common import resolve_config_path
from carma.drivers.hardware.dsrc_obu import decode_datagram
from carma.drivers.sim.gnss import enu_offset_to_geodetic


def _checksum(body: str) -> str:
    x = 0
    for ch in body.encode():
        x ^= ch
    return f"{x:02X}"


def _nmea(body: str) -> bytes:
    return f"${body}*{_checksum(body)}\r\n".encode()


def nmea_epoch(utc_s: float, lat: float, lon: float, alt_m: float, speed_mps: float, course_deg: float) -> bytes:
    hh, rem = divmod(utc_s % 86400.0, 3600.0)
    mm, ss = divmod(rem, 60.0)
    utc = f"{int(hh):02d}{int(mm):02d}{ss:05.2f}"
    la = f"{int(abs(lat)):02d}{(abs(lat) % 1) * 60:010.7f}"
    lo = f"{int(abs(lon)):03d}{(abs(lon) % 1) * 60:010.7f}"
    ns, ew = ("N" if lat >= 0 else "S"), ("E" if lon >= 0 else "W")
    kn = speed_mps / 0.514444
    return b"".join([
        _nmea(f"GNGGA,{utc},{la},{ns},{lo},{ew},4,16,0.7,{alt_m:.2f},M,0.00,M,1.0,0000"),
        _nmea(f"GNGST,{utc},0.5,0.30,0.20,{course_deg:.1f},0.25,0.25,0.60"),
        _nmea(f"GNRMC,{utc},A,{la},{ns},{lo},{ew},{kn:.3f},{course_deg:.1f},181226,,,D"),
        _nmea(f"GNVTG,{course_deg:.1f},T,,M,{kn:.3f},N,{kn * 1.852:.3f},K,D"),
    ])


class LoopbackVehicle(threading.Thread):
    """Plays every device of the demo vehicle until :meth:`stop`."""

    def __init__(self, *, gnss_port: int, obu_port: int, driver_port: int, origin: tuple[float, float, float],
                 heading_deg: float, start_downtrack_m: float, speed_mps: float, neighbour_bsm: bytes,
                 powertrain_channel: str = "", radar_channel: str = "", powertrain_bus: Any = None,
                 radar_bus: Any = None, lag_s: float = 0.4) -> None:
        super().__init__(name="loopback-vehicle", daemon=True)
        self.pt_db = cantools.database.load_file(str(resolve_config_path("carma_demo_sedan/powertrain.dbc", "e2e")))
        self.radar_db = cantools.database.load_file(str(resolve_config_path("carma_demo_sedan/radar.dbc", "e2e")))
        self.pt = powertrain_bus or can.Bus(interface="virtual", channel=powertrain_channel)
        self.radar = radar_bus or can.Bus(interface="virtual", channel=radar_channel)
        self.gnss = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.obu = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.obu.bind(("127.0.0.1", obu_port))
        self.obu.setblocking(False)
        self.gnss_port, self.driver_port = gnss_port, driver_port
        self.origin, self.heading_deg = origin, heading_deg
        self.s_m, self.v_mps, self.a_mps2 = start_downtrack_m, speed_mps, 0.0
        self.lag_s = lag_s
        self.neighbour_bsm = neighbour_bsm
        self._stop_event = threading.Event()
        self.lock = threading.Lock()
        # what the vehicle saw (read by the test)
        self.commands: list[tuple[float, dict[str, Any]]] = []
        self.lights: list[int] = []
        self.obu_envelopes: list[tuple[bytes, int | None]] = []
        self.sent_frames = 0

    def stop(self) -> None:
        self._stop_event.set()

    def _send(self, bus: can.BusABC, db: Any, name: str, values: dict[str, Any]) -> None:
        m = db.get_message_by_name(name)
        bus.send(can.Message(arbitration_id=m.frame_id, data=m.encode(values), is_extended_id=False))
        self.sent_frames += 1

    def run(self) -> None:
        try:
            self._run()
        finally:
            self.pt.shutdown()
            self.radar.shutdown()
            self.gnss.close()
            self.obu.close()

    def _run(self) -> None:
        t0 = time.monotonic()
        last = t0
        next_due = {"speed": t0, "status": t0, "acc": t0, "gnss": t0, "radar": t0, "bsm": t0}
        command = {"Enable": 0, "SpeedCmd": 0.0, "MaxAccel": 0.0, "MaxDecel": 0.0}
        scan = 0
        while not self._stop_event.is_set():
            now = time.monotonic()
            dt, last = now - last, now
            # --- read the bus: commands and the light bar
            while (frame := self.pt.recv(timeout=0.0)) is not None:
                if frame.arbitration_id == 0x300:
                    command = self.pt_db.decode_message(0x300, frame.data, decode_choices=False)
                    with self.lock:
                        self.commands.append((now - t0, command))
                elif frame.arbitration_id == 0x320:
                    mode = self.pt_db.decode_message(0x320, frame.data, decode_choices=False)["LightBarMode"]
                    with self.lock:
                        self.lights.append(int(mode))
            # --- the plant
            if command["Enable"]:
                target = max(-command["MaxDecel"], min(command["MaxAccel"], 0.8 * (command["SpeedCmd"] - self.v_mps)))
            else:
                target = 0.0  # the human holds the speed
            self.a_mps2 += (target - self.a_mps2) * min(1.0, dt / self.lag_s)
            self.v_mps = max(0.0, self.v_mps + self.a_mps2 * dt)
            self.s_m += self.v_mps * dt
            # --- the vehicle bus
            if now >= next_due["speed"]:
                next_due["speed"] += 0.02
                self._send(self.pt, self.pt_db, "VEHICLE_SPEED", {"WheelSpeed": self.v_mps * 3.6,
                           "LongAccel": self.a_mps2, "YawRate": 0.0, "SpeedCounter": 0})
                self._send(self.pt, self.pt_db, "PEDALS", {"BrakePedal": 0.0, "ThrottlePedal": 15.0})
            if now >= next_due["status"]:
                next_due["status"] += 0.05
                on = int(command["Enable"])
                self._send(self.pt, self.pt_db, "CONTROL_STATUS", {"RobotEnabled": 1, "RobotActive": on,
                           "OverrideActive": 0, "ControllerFault": 0, "MeasuredSpeed": self.v_mps})
            if now >= next_due["acc"]:
                next_due["acc"] += 0.1
                self._send(self.pt, self.pt_db, "ACC_STATUS", {"AccMainSwitch": 1, "DriverOverride": 0,
                           "AccState": 2 if command["Enable"] else 1})
                self._send(self.pt, self.pt_db, "LIGHTS_STATUS", {"LightBarModeShown": self.lights[-1]
                           if self.lights else 0, "LightBarFault": 0})
            # --- the radar bus: an empty road ahead
            if now >= next_due["radar"]:
                next_due["radar"] += 0.05
                for k in range(1, 17):
                    self._send(self.radar, self.radar_db, f"RADAR_TRACK_{k:02d}", {
                        "TrackId": 0, "TrackStatus": 0, "TrackRange": 0.0, "TrackAngle": 0.0,
                        "TrackRangeRate": 0.0, "TrackWidth": 0.0})
                scan += 1
                self._send(self.radar, self.radar_db, "RADAR_STATUS", {"ScanIndex": scan % 65536,
                           "RadarFault": 0, "Blocked": 0})
            # --- GNSS: one epoch per 0.1 s
            if now >= next_due["gnss"]:
                next_due["gnss"] += 0.1
                h = math.radians(self.heading_deg)
                lat, lon, alt = enu_offset_to_geodetic(*self.origin, self.s_m * math.sin(h), self.s_m * math.cos(h),
                                                       0.0)
                self.gnss.sendto(nmea_epoch(time.time(), lat, lon, alt, self.v_mps, self.heading_deg),
                                 ("127.0.0.1", self.gnss_port))
            # --- the OBU
            while True:
                try:
                    datagram = self.obu.recv(65535)
                except BlockingIOError:
                    break
                with self.lock:
                    self.obu_envelopes.append(decode_datagram(datagram, "envelope"))
            if now >= next_due["bsm"]:
                next_due["bsm"] += 0.1
                self.obu.sendto(self.neighbour_bsm, ("127.0.0.1", self.driver_port))
            self._stop_event.wait(0.004)


# --------------------------------------------------------------- socketcand server

class SocketcandServer:
    """One CAN bus served over TCP on 127.0.0.1 in socketcand's raw mode, for python-can's
    ``socketcand`` clients: ``< hi >``, ``< open CHANNEL >`` / ``< ok >``, ``< rawmode >`` /
    ``< ok >``, then ``< frame ID SECONDS HEX >`` to the clients and ``< send ID DLC B0 B1 .. >``
    from them.  :meth:`send` puts a frame on the bus (to every client); :meth:`recv` returns
    the next frame a client sent (also relayed to the other clients, as a bus would)."""

    def __init__(self, port: int = 0) -> None:
        import select

        self._select = select.select
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(("127.0.0.1", port))
        self.listener.listen(8)
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.clients: dict[socket.socket, dict[str, Any]] = {}
        self.inbox: list[can.Message] = []

    def _pump(self) -> None:
        try:
            while True:
                conn, _ = self.listener.accept()
                conn.setblocking(True)
                conn.sendall(b"< hi >")
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self.clients[conn] = {"stage": "open", "buffer": ""}
        except BlockingIOError:
            pass
        if not self.clients:
            return
        readable, _, _ = self._select(list(self.clients), [], [], 0.0)
        for conn in readable:
            try:
                data = conn.recv(65536)
            except OSError:
                data = b""
            if not data:
                self._drop(conn)
                continue
            state = self.clients[conn]
            state["buffer"] += data.decode("ascii", "replace")
            while ">" in state["buffer"]:
                text, _, state["buffer"] = state["buffer"].partition(">")
                self._command(conn, state, text.strip().lstrip("<").strip())

    def _command(self, conn: socket.socket, state: dict[str, Any], command: str) -> None:
        words = command.split()
        if not words:
            return
        if words[0] in ("open", "rawmode"):
            conn.sendall(b"< ok >")
            state["stage"] = "raw" if words[0] == "rawmode" else "opened"
            # python-can's client reads each handshake answer with one recv(): no frame may
            # share the segment of the last "< ok >", so frames start a moment later
            state["frames_from"] = time.monotonic() + 0.2
        elif words[0] == "send" and len(words) >= 3:
            can_id = int(words[1], 16)
            frame = can.Message(arbitration_id=can_id, is_extended_id=len(words[1]) > 3,
                                data=bytes(int(b, 16) for b in words[3:3 + int(words[2], 16)]))
            self.inbox.append(frame)
            self._broadcast(frame, skip=conn)

    def _broadcast(self, frame: can.Message, skip: socket.socket | None = None) -> None:
        ident = f"{frame.arbitration_id:08X}" if frame.is_extended_id else f"{frame.arbitration_id:03X}"
        line = f"< frame {ident} {time.time():.6f} {bytes(frame.data).hex().upper()} >".encode()
        for conn, state in list(self.clients.items()):
            if conn is skip or state["stage"] != "raw" or time.monotonic() < state["frames_from"]:
                continue
            try:
                conn.sendall(line)
            except OSError:
                self._drop(conn)

    def _drop(self, conn: socket.socket) -> None:
        self.clients.pop(conn, None)
        conn.close()

    def send(self, frame: can.Message) -> None:
        self._pump()
        self._broadcast(frame)

    def recv(self, timeout: float = 0.0) -> can.Message | None:
        self._pump()
        return self.inbox.pop(0) if self.inbox else None

    def shutdown(self) -> None:
        for conn in list(self.clients):
            self._drop(conn)
        self.listener.close()


def main() -> None:
    """The vehicle in its own process: prints one JSON line with its ports, then plays its
    devices until stdin closes (the test's end) or ``--duration`` passes."""
    import argparse
    import json
    import sys

    parser = argparse.ArgumentParser(description="loopback vehicle for carma_demo_sedan")
    parser.add_argument("--gnss-port", type=int, required=True)
    parser.add_argument("--driver-port", type=int, required=True, help="the OBU driver's listen port")
    parser.add_argument("--origin", type=float, nargs=3, required=True)
    parser.add_argument("--heading-deg", type=float, required=True)
    parser.add_argument("--speed-mps", type=float, default=15.0)
    parser.add_argument("--downtrack-m", type=float, default=20.0)
    parser.add_argument("--neighbour-bsm", default="")
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    pt, radar = SocketcandServer(), SocketcandServer()
    obu = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    obu.bind(("127.0.0.1", 0))
    obu_port = obu.getsockname()[1]
    obu.close()
    vehicle = LoopbackVehicle(gnss_port=args.gnss_port, obu_port=obu_port, driver_port=args.driver_port,
                              origin=tuple(args.origin), heading_deg=args.heading_deg,
                              start_downtrack_m=args.downtrack_m, speed_mps=args.speed_mps,
                              neighbour_bsm=bytes.fromhex(args.neighbour_bsm), powertrain_bus=pt, radar_bus=radar)
    vehicle.start()
    print(json.dumps({"powertrain_port": pt.port, "radar_port": radar.port, "obu_port": obu_port}), flush=True)

    def report_on_request() -> None:
        for line in sys.stdin:  # "report": what the vehicle saw, as one JSON line
            if line.strip() == "report":
                with vehicle.lock:
                    enabled = [c for _t, c in vehicle.commands if c["Enable"]]
                    print(json.dumps({
                        "commands": len(vehicle.commands), "enabled_commands": len(enabled),
                        "max_speed_cmd_mps": max((c["SpeedCmd"] for c in enabled), default=0.0),
                        "max_accel_limit_mps2": max((c["MaxAccel"] for c in enabled), default=0.0),
                        "speed_mps": vehicle.v_mps, "lights": sorted(set(vehicle.lights)),
                        "bsm_envelopes": sum(1 for p, psid in vehicle.obu_envelopes
                                             if psid == 0x20 and p[:2] == b"\x00\x14"),
                    }), flush=True)
        vehicle.stop()
    threading.Thread(target=report_on_request, daemon=True).start()
    vehicle.join(args.duration)
    vehicle.stop()
    vehicle.join(2.0)


if __name__ == "__main__":
    main()
