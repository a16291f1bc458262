"""The NMEA 0183 GNSS driver against a UDP stream, a TCP server and a pty, with bad checksums."""

from __future__ import annotations

import math
import os
import socket
import threading
from typing import Any

import numpy as np
import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.hardware.gnss_nmea import (EpochAssembler, NmeaError, ellipse_covariance_enu, nmea_checksum,
                                              parse_sentence)
from carma.msgs import carma_msgs
from driver_contract import CONTRACT_CHECKS, DriverHarness
from hw_devices import UdpDevice, free_udp_port


def sentence(body: str) -> bytes:
    return f"${body}*{nmea_checksum(body):02X}\r\n".encode()


def epoch_sentences(t_s: float, lat_deg: float = 38.955, lon_deg: float = -77.1475, speed_kn: float = 48.6,
                    course_deg: float = 45.0, gst: bool = True, quality: int = 4) -> list[bytes]:
    """One receiver epoch as a u-blox / Novatel-style receiver writes it (GGA, GST, RMC, VTG)."""
    hh, rem = divmod(t_s, 3600.0)
    mm, ss = divmod(rem, 60.0)
    utc = f"{int(hh):02d}{int(mm):02d}{ss:05.2f}"
    lat = f"{int(abs(lat_deg)):02d}{(abs(lat_deg) % 1) * 60:08.5f}"
    lon = f"{int(abs(lon_deg)):03d}{(abs(lon_deg) % 1) * 60:08.5f}"
    ns, ew = ("N" if lat_deg >= 0 else "S"), ("E" if lon_deg >= 0 else "W")
    out = [sentence(f"GNGGA,{utc},{lat},{ns},{lon},{ew},{quality},14,0.8,45.12,M,-33.50,M,1.0,0000")]
    if gst:
        out.append(sentence(f"GNGST,{utc},0.9,0.60,0.30,30.0,0.55,0.40,0.90"))
    out.append(sentence(f"GNRMC,{utc},A,{lat},{ns},{lon},{ew},{speed_kn:.2f},{course_deg:.1f},181226,,,D"))
    out.append(sentence(f"GNVTG,{course_deg:.1f},T,,M,{speed_kn:.2f},N,{speed_kn * 1.852:.2f},K,D"))
    return out


# ----------------------------------------------------------------------- parsing

def test_checksums_and_fields() -> None:
    s = parse_sentence(b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47")
    assert (s.talker, s.kind, s.fields[1]) == ("GP", "GGA", "4807.038")
    with pytest.raises(NmeaError) as bad:
        parse_sentence(b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*48")
    assert bad.value.kind == "bad_checksum_sentences"
    with pytest.raises(NmeaError, match="no checksum"):
        parse_sentence(b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")
    with pytest.raises(NmeaError) as garbage:
        parse_sentence(b"\xff\xfe\x00garbage")
    assert garbage.value.kind == "malformed_sentences"


def test_epoch_assembly_and_values() -> None:
    a = EpochAssembler()
    for line in epoch_sentences(45296.5):
        assert a.add(parse_sentence(line)) is None
    done = a.add(parse_sentence(epoch_sentences(45296.6)[0]))
    assert done is not None and done.sentences == 4 and done.valid
    assert done.latitude_deg == pytest.approx(38.955, abs=1e-7)
    assert done.longitude_deg == pytest.approx(-77.1475, abs=1e-7)
    assert done.altitude_msl_m + done.geoid_separation_m == pytest.approx(11.62)
    assert done.speed_knots == pytest.approx(48.6) and done.course_deg == pytest.approx(45.0)


def test_ellipse_covariance() -> None:
    cov = ellipse_covariance_enu(2.0, 1.0, 90.0, 3.0).reshape(3, 3)  # semi-major pointing east
    assert np.allclose(cov, np.diag([4.0, 1.0, 9.0]))
    cov = ellipse_covariance_enu(2.0, 1.0, 45.0, 1.0).reshape(3, 3)
    assert cov[0, 0] == pytest.approx(2.5) and cov[0, 1] == pytest.approx(1.5)
    assert np.all(np.linalg.eigvalsh(cov[:2, :2]) > 0)


# ----------------------------------------------------------------------- UDP rig

class _Fixes(Node):
    def on_configure(self) -> None:
        self.fixes: list[Any] = []
        self.create_subscription(carma_msgs.GnssFix, "/veh1/drivers/gnss/fix", self.fixes.append)


def _udp_stream(port: int, *, bad_every: int = 0, state: dict | None = None):
    count = {"n": 0}
    state = state if state is not None else {}

    def datagrams(now: float) -> list[bytes]:
        lines = epoch_sentences(36000.0 + now, quality=state.get("quality", 4), gst=state.get("gst", True),
                                speed_kn=state.get("speed_kn", 48.6), course_deg=state.get("course_deg", 45.0))
        if state.get("frozen"):
            lines = epoch_sentences(36000.0, quality=state.get("quality", 4))
        count["n"] += 1
        if bad_every and count["n"] % bad_every == 0:
            lines[2] = lines[2].replace(b"*", b"*F")[:-4] + b"\r\n"  # corrupt the RMC checksum
        return [b"".join(lines)]  # one datagram per epoch, as receivers send over UDP
    return datagrams


PORT = free_udp_port()


def start_udp_receiver(ctx: Context, vehicle: str) -> UdpDevice:
    return ctx.add_node(UdpDevice, "receiver", "/test", {"port": PORT, "datagrams": _udp_stream(PORT)})


HARNESS = DriverHarness("hw_gnss_nmea", "hw_gnss_nmea", "gnss", frozenset({"position"}), start_udp_receiver,
                        {"source": f"udp://127.0.0.1:{PORT}"})


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_hw_gnss_contract(check) -> None:
    check(HARNESS)


def _rig(**state: Any) -> tuple[Context, Any, Any, Any, dict]:
    from carma.drivers.registry import load_driver

    port = free_udp_port()
    ctx = Context.simulated(seed=1)
    device = ctx.add_node(UdpDevice, "receiver", "/test",
                          {"port": port, "datagrams": _udp_stream(port, bad_every=state.pop("bad_every", 0),
                                                                  state=state)})
    driver = ctx.add_node(load_driver("hw_gnss_nmea"), "gnss", "/veh1/drivers",
                          {"source": f"udp://127.0.0.1:{port}", "post_timeout_s": 1.0})
    sink = ctx.add_node(_Fixes, "sink", "/test")
    return ctx, device, driver, sink, state


def test_fix_with_gst_covariance_speed_in_knots_and_heading() -> None:
    ctx, _device, driver, sink, _state = _rig()
    try:
        ctx.spin_for(2.0)
        assert 18 <= len(sink.fixes) <= 21  # one per 10 Hz epoch
        f = sink.fixes[-1]
        assert f.status == f.STATUS_FIX
        assert f.latitude_deg == pytest.approx(38.955, abs=1e-7) and f.altitude_m == pytest.approx(11.62)
        assert f.speed == pytest.approx(48.6) and f.speed_unit == "kn" and f.heading_deg == pytest.approx(45.0)
        cov = np.asarray(f.position_covariance).reshape(3, 3)
        assert np.allclose(cov, ellipse_covariance_enu(0.6, 0.3, 30.0, 0.9).reshape(3, 3))
        assert driver.health.state.name == "OPERATIONAL"
    finally:
        ctx.shutdown()


def test_course_at_a_standstill_is_held_and_uninformative() -> None:
    ctx, _device, _driver, sink, state = _rig()
    try:
        ctx.spin_for(0.5)
        assert sink.fixes[-1].heading_variance_deg2 == pytest.approx(4.0)
        state.update(speed_kn=0.2, course_deg=300.0)  # stopped: the course wanders
        ctx.spin_for(0.5)
        assert sink.fixes[-1].heading_deg == pytest.approx(45.0)  # the last good course
        assert sink.fixes[-1].heading_variance_deg2 == pytest.approx(180.0**2)
    finally:
        ctx.shutdown()


def test_without_gst_the_covariance_comes_from_hdop() -> None:
    ctx, _device, _driver, sink, _state = _rig(gst=False)
    try:
        ctx.spin_for(1.0)
        cov = np.asarray(sink.fixes[-1].position_covariance).reshape(3, 3)
        h = 0.8 * 1.5
        assert np.allclose(np.diag(cov), [h * h, h * h, (1.7 * h) ** 2])
    finally:
        ctx.shutdown()


def test_bad_checksums_are_counted_logged_once_per_interval_and_degrade() -> None:
    ctx, _device, driver, sink, _state = _rig(bad_every=3)
    warnings: list[str] = []
    driver.errors._log = warnings.append
    try:
        ctx.spin_for(3.0)
        bad = driver.errors.totals["bad_checksum_sentences"]
        assert 8 <= bad <= 11 and len(warnings) == 1 and "bad checksum sentences" in warnings[0]
        assert driver.health.state.name == "DEGRADED" and "bad NMEA input" in driver.health.message
        assert len(sink.fixes) >= 28  # the other sentences of those epochs still make fixes
        assert ctx.callback_errors == []
    finally:
        ctx.shutdown()


def test_garbage_datagrams_never_crash_the_driver() -> None:
    ctx, device, driver, sink, _state = _rig()
    try:
        ctx.spin_for(1.0)
        for junk in (b"\x00\xff" * 300, b"$GPGGA,,,,*00\r\n", b"$GPGGA,1,2,3,4*" + b"\n",
                     sentence("GPGGA,999999,9000.0,N,18100.0,E,1,08,0.9,1,M,0,M,,"),
                     sentence("GPRMC,120000,X,,,,,,,,,"), b"\r\n\r\n", os.urandom(1400)):
            device.send(junk)
        ctx.spin_for(1.0)
        assert driver.errors.total >= 6 and ctx.callback_errors == [] and driver.is_active
        assert sink.fixes[-1].status == sink.fixes[-1].STATUS_FIX
    finally:
        ctx.shutdown()


def test_no_fix_and_a_frozen_fix_are_stale_and_degrade() -> None:
    ctx, _device, driver, sink, state = _rig()
    try:
        ctx.spin_for(1.5)
        assert driver.health.state.name == "OPERATIONAL"
        state["quality"] = 0
        ctx.spin_for(1.0)
        assert sink.fixes[-1].status == sink.fixes[-1].STATUS_NO_FIX
        ctx.spin_for(2.0)
        assert driver.health.state.name == "DEGRADED" and "no valid fix" in driver.health.message
        state["quality"] = 4
        ctx.spin_for(0.5)
        assert driver.health.state.name == "OPERATIONAL"
        state["frozen"] = True  # the receiver repeats one epoch: its solution stopped
        ctx.spin_for(3.0)
        assert driver.health.state.name == "DEGRADED"
    finally:
        ctx.shutdown()


# ----------------------------------------------------------------------- TCP and pty

def test_tcp_stream_with_reconnect() -> None:
    from carma.drivers.registry import load_driver

    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    ctx = Context.realtime(seed=1)
    driver = ctx.add_node(load_driver("hw_gnss_nmea"), "gnss", "/veh1/drivers",
                          {"source": f"tcp://127.0.0.1:{port}", "post_timeout_s": 2.0, "reconnect_period_s": 0.1})
    sink = ctx.add_node(_Fixes, "sink", "/test")
    stop = threading.Event()

    def serve() -> None:
        for round_ in range(2):  # the second connection after the server dropped the first
            conn, _ = server.accept()
            with conn:
                for k in range(8):
                    if stop.is_set():
                        return
                    conn.sendall(b"".join(epoch_sentences(100.0 + round_ * 10 + k * 0.1)))
                    stop.wait(0.1)
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        ctx.spin_until_done(lambda: len(sink.fixes) >= 12, timeout_s=8.0)
        # 8 epochs per connection: 12 fixes need the second one
        assert len(sink.fixes) >= 12 and all(f.status == f.STATUS_FIX for f in sink.fixes)
        assert driver.errors.total == 0
    finally:
        stop.set()
        ctx.shutdown()
        server.close()
        thread.join(2.0)


def test_serial_port_through_a_pty() -> None:
    """pyserial on a pty's slave side; the test writes the receiver's output to the master.  On
    the wall clock: the kernel hands pty data over asynchronously."""
    from carma.drivers.registry import load_driver

    master, slave = os.openpty()
    path = os.ttyname(slave)
    ctx = Context.realtime(seed=1)
    driver = ctx.add_node(load_driver("hw_gnss_nmea"), "gnss", "/veh1/drivers",
                          {"source": f"serial://{path}", "baud_rate": 115200, "post_timeout_s": 2.0})
    sink = ctx.add_node(_Fixes, "sink", "/test")

    class Writer(Node):
        def on_configure(self) -> None:
            self.create_timer(0.1, lambda: os.write(master, b"".join(epoch_sentences(500.0 + self.now() % 1000))))

    ctx.add_node(Writer, "pty_writer", "/test")
    try:
        ctx.spin_until_done(lambda: len(sink.fixes) >= 12, timeout_s=8.0)
        assert len(sink.fixes) >= 12 and driver.health.state.name == "OPERATIONAL"
        assert math.isclose(sink.fixes[-1].speed, 48.6) and driver.errors.total == 0
    finally:
        ctx.shutdown()
        os.close(master)
        os.close(slave)
