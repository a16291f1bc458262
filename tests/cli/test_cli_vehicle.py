"""``carma vehicle check|run``: a vehicle on hardware drivers from the command line.

``check`` configures the demo sedan's drivers without opening a device and names the key of
a bad DBC reference; ``run`` drives the demo sedan against the loopback vehicle of the
hardware driver tests (tests/drivers/hardware): in process on python-can's virtual bus, and
as a user runs it -- its own process, the loopback vehicle in another serving the CAN buses
over TCP (socketcand), the operator engaging through the UI, SIGTERM ending the run."""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

HW_TESTS = Path(__file__).resolve().parents[1] / "drivers" / "hardware"
if str(HW_TESTS) not in sys.path:
    sys.path.insert(0, str(HW_TESTS))

from hw_devices import fresh_channel, free_udp_port  # noqa: E402
from loopback_vehicle import LoopbackVehicle  # noqa: E402
from test_hw_vehicle_e2e import NEIGHBOUR_BSM, ROUTE, _route_start, demo_stack  # noqa: E402

import carma  # noqa: E402
from carma.cli import main  # noqa: E402
from carma.core.vehicle import VEHICLES_DIR  # noqa: E402
from carma.msgs import topics  # noqa: E402

DEMO = VEHICLES_DIR / "carma_demo_sedan"
DRIVERS = ("gnss", "can", "controller", "steering", "radar", "dsrc", "lights")
ANNOUNCE = re.compile(r"^ui: rosbridge at ws://127\.0\.0\.1:(\d+)  operator token: (\S+)$")


def _driver_line(out: str, section: str, name: str) -> str:
    """The line of driver ``name`` in the summary section starting with ``section``."""
    block = out.split(section, 1)[1]
    for line in block.splitlines()[1:]:
        if line.split()[:1] == [name]:
            return line
    raise AssertionError(f"no line for driver {name!r} after {section!r} in:\n{out}")


def _up(line: str) -> bool:
    """A driver line of a healthy device: POST passed and OPERATIONAL or DEGRADED, or FAULT only
    because a stream was late for a moment (on 2 shared cores the loopback vehicle, a Python
    thread or process, can pause for a few hundred ms: the health monitor says so, as it should)."""
    state = line.split()[2]
    return "POST passed" in line and (state in ("OPERATIONAL", "DEGRADED")
                                      or (state == "FAULT" and "POST passed; no data on '" in line))


# ------------------------------------------------------------------------------- check

def test_check_demo_sedan_prints_ok_for_every_driver(capsys):
    started = time.monotonic()
    assert main(["vehicle", "check", "carma_demo_sedan", "--route", ROUTE]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert lines[0] == f"stack carma_demo_sedan/stack.yaml: vehicle 'default', 7 drivers, route {ROUTE}"
    for name in DRIVERS:
        assert _driver_line(out, "stack", name).split()[2] == "OK", out
    assert "bus socketcan:can0, DBC carma_demo_sedan/powertrain.dbc" in _driver_line(out, "stack", "can")
    assert "source udp://0.0.0.0:10110" in _driver_line(out, "stack", "gnss")
    assert lines[-1] == "every driver configures"
    assert time.monotonic() - started < 10.0


def _vehicle_copy(tmp_path: Path) -> Path:
    """The demo sedan's directory copied elsewhere, its stack naming the DBC files beside it."""
    car = tmp_path / "my_sedan"
    car.mkdir()
    for dbc in ("powertrain.dbc", "radar.dbc"):
        shutil.copy(DEMO / dbc, car / dbc)
    text = (DEMO / "stack.yaml").read_text().replace("carma_demo_sedan/powertrain.dbc", "powertrain.dbc")
    (car / "stack.yaml").write_text(text.replace("carma_demo_sedan/radar.dbc", "radar.dbc"))
    return car


def test_check_a_bad_dbc_signal_name_is_one_error_line_and_exit_1(tmp_path, capsys):
    car = _vehicle_copy(tmp_path)
    dbc = car / "powertrain.dbc"
    dbc.write_text(re.sub(r"\bWheelSpeed\b", "WheelSpeedKph", dbc.read_text()))  # the OEM renamed it
    assert main(["vehicle", "check", str(car)]) == 1
    out = capsys.readouterr().out
    errors = [line for line in out.splitlines() if " ERROR " in line]
    assert len(errors) == 1, out
    assert errors[0].split()[:3] == ["can", "hw_can", "ERROR"]
    assert errors[0].endswith("driver can: key 'signals.wheel_speed.signal': message 'VEHICLE_SPEED' has no "
                              "signal 'WheelSpeed' (signals: WheelSpeedKph, LongAccel, YawRate, SpeedCounter)")
    for name in set(DRIVERS) - {"can"}:
        assert _driver_line(out, "stack", name).split()[2] == "OK", out
    assert out.strip().splitlines()[-1] == "1 driver error"


def _edited(tmp_path: Path, edit) -> Path:
    data = yaml.safe_load((DEMO / "stack.yaml").read_text())
    edit(data)
    path = tmp_path / "stack.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_check_names_each_bad_driver_and_goes_on(tmp_path, capsys):
    def edit(d):
        d["drivers"]["radar"]["driver"] = "hw_radar_cn"
        d["drivers"]["gnss"]["params"]["source"] = "udp://0.0.0.0"
        d["drivers"]["dsrc"]["params"]["obu_port"] = 70000
    assert main(["vehicle", "check", str(_edited(tmp_path, edit))]) == 1
    out = capsys.readouterr().out
    assert "key 'drivers.radar.driver': unknown driver 'hw_radar_cn'" in _driver_line(out, "stack", "radar")
    assert "source 'udp://0.0.0.0': expected udp://HOST:PORT" in _driver_line(out, "stack", "gnss")
    dsrc = _driver_line(out, "stack", "dsrc")
    assert " ERROR " in dsrc and "obu_port" in dsrc and "70000" in dsrc
    assert _driver_line(out, "stack", "can").split()[2] == "OK"
    assert out.strip().splitlines()[-1] == "3 driver errors"


@pytest.mark.parametrize("args, expected", [
    (["vehicle", "run", "no_such_car", "--route", ROUTE], "error: stack no_such_car: no such file or directory, "
     "and no vehicle directory of that name in"),
    (["vehicle", "run", "carma_demo_sedan", "--route", "no_such_route"], "error: --route no_such_route: no such "
     "route in"),
    (["vehicle", "check", "carma_demo_sedan", "--route", "no_such_route"], "error: --route no_such_route: no "
     "such route in"),
    (["vehicle", "run", "carma_demo_sedan", "--route", ROUTE, "--duration", "-1"], "error: --duration: must be "
     ">= 0 s, got -1"),
    (["vehicle", "check", "carma_demo_sedan", "--vehicle-id", "veh 1"], "error: --vehicle-id 'veh 1': must be "
     "letters, digits or '_'"),
])
def test_bad_stack_route_or_option_is_one_line(args, expected, capsys):
    assert main(args) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(expected), lines


@pytest.mark.parametrize("edit, expected", [
    (lambda d: d.update(guidanse={}), "key 'guidanse'"),
    (lambda d: d.update(guidance={"max_acel_mps2": 1.0}), "key 'guidance.max_acel_mps2'"),
    (lambda d: d["drivers"]["radar"].update(driver="hw_radar_cn"),
     "key 'drivers.radar.driver': unknown driver 'hw_radar_cn'"),
    (lambda d: d["drivers"]["can"]["params"]["signals"]["wheel_speed"].update(signal="WheelSpd"),
     "driver can (hw_can): driver can: key 'signals.wheel_speed.signal': message 'VEHICLE_SPEED' has no signal "
     "'WheelSpd'"),
    (lambda d: d["drivers"]["controller"]["params"]["control"].update(max_accel_mps2=3.0),
     "key 'drivers.controller.params.control.max_accel_mps2': 3 exceeds the vehicle's max_accel_mps2 2"),
])
def test_run_refuses_a_bad_stack_with_one_line_before_opening_a_device(tmp_path, capsys, edit, expected):
    started = time.monotonic()
    code = main(["vehicle", "run", str(_edited(tmp_path, edit)), "--route", ROUTE, "--duration", "30"])
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], lines
    assert time.monotonic() - started < 10.0  # refused at once: no POST wait, no run


def test_a_taken_ui_port_is_one_line_before_any_device_opens(capsys):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["vehicle", "run", "carma_demo_sedan", "--route", ROUTE, "--ui", "--ui-port", str(port)])
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: ui server: cannot listen on 127.0.0.1:{port}"), lines


def test_the_demo_drivers_create_only_topics_of_the_topic_table():
    """Every topic the demo sedan's drivers create (lights/mode included) is in carma.msgs.topics,
    with the table's type."""
    from carma.cli.vehicle import load_vehicle_stack
    from carma.core import Context
    from carma.drivers.registry import default_registry
    from carma.platform import driver_params, stack_characteristics

    config, source, _ = load_vehicle_stack("carma_demo_sedan")
    vehicle = stack_characteristics(config, source)
    ctx = Context.simulated(seed=0, rosout=False)
    try:
        for name, entry in config.drivers.items():
            ctx.add_node(default_registry().load(entry.driver), name, "/veh1/drivers",
                         driver_params(name, entry, "veh1", vehicle, source), activate=False)
        assert ctx.failures == []
        known = {t.under("/veh1"): t for t in topics.VEHICLE_TOPICS}
        used = dict(ctx.graph.topics.items())
        assert "/veh1/drivers/lights/mode" in used
        assert sorted(n for n in used if n not in known) == []
        assert {n: e.type for n, e in used.items() if e.type != known[n].type_name} == {}
    finally:
        ctx.shutdown()


# --------------------------------------------------------------------------------- run

def test_the_monitor_prints_readiness_on_change_and_counts_every_event_alert():
    """The interface manager re-announces readiness every 2 s: printed and counted on change
    only; an event alert repeating its text is printed again only after 30 s, always counted;
    guidance engagements are timed."""
    from carma.cli.vehicle import VehicleMonitor
    from carma.core import Context
    from carma.msgs import carma_msgs, header

    ctx = Context.simulated(seed=0, rosout=False)
    printed: list[str] = []
    monitor = VehicleMonitor(ctx, "veh1", echo=printed.append)
    alerts = ctx.transport.advertise("/veh1/system_alert", carma_msgs.SystemAlert)
    states = ctx.transport.advertise("/veh1/guidance/state", carma_msgs.GuidanceState)
    A = carma_msgs.SystemAlert

    def alert(kind: int, text: str) -> None:
        alerts(A(header=header(ctx.now()), type=kind, source="/veh1/interface_manager", description=text))
        ctx.spin_for(1.0)

    try:
        for text in ("ready", "ready", "ready"):
            alert(A.DRIVERS_READY, text)
        alert(A.NOT_READY, "missing position")
        alert(A.NOT_READY, "missing position")
        alert(A.DRIVERS_READY, "ready")
        for _ in range(3):
            alert(A.WARNING, "driver can FAULT")
        states(carma_msgs.GuidanceState(header=header(ctx.now()), state=3, state_name="ENGAGED"))
        ctx.spin_for(4.0)
        states(carma_msgs.GuidanceState(header=header(ctx.now()), state=2, state_name="ACTIVE",
                                        message="disengaged by the operator"))
        ctx.spin_for(1.0)
    finally:
        ctx.shutdown()
    texts = [line.split(" s  ", 1)[1] for line in printed]
    assert texts == ["alert DRIVERS_READY: ready (/veh1/interface_manager)",
                     "alert NOT_READY: missing position (/veh1/interface_manager)",
                     "alert DRIVERS_READY: ready (/veh1/interface_manager)",
                     "alert WARNING: driver can FAULT (/veh1/interface_manager)",
                     "guidance (none) -> ENGAGED",
                     "guidance ENGAGED -> ACTIVE (disengaged by the operator)"], printed
    assert monitor.alerts == {"DRIVERS_READY": 2, "NOT_READY": 1, "WARNING": 3}
    assert (monitor.engagements, monitor.disengagements) == (1, 1)
    assert monitor.engaged_time_s() == pytest.approx(4.0, abs=0.05)


def test_run_against_the_loopback_vehicle_in_process(tmp_path, capsys):
    """``carma vehicle run`` in this process for 5 s; the loopback vehicle plays the demo
    sedan's devices on python-can's virtual bus and 127.0.0.1 UDP in a thread."""
    origin, heading = _route_start()
    pt, radar = fresh_channel("cli_pt"), fresh_channel("cli_radar")
    gnss_port, obu_port, driver_port = free_udp_port(), free_udp_port(), free_udp_port()
    stack = tmp_path / "stack.yaml"
    stack.write_text(yaml.safe_dump(demo_stack(pt, radar, gnss_port, obu_port, driver_port)))
    vehicle = LoopbackVehicle(powertrain_channel=pt, radar_channel=radar, gnss_port=gnss_port, obu_port=obu_port,
                              driver_port=driver_port, origin=origin, heading_deg=heading, start_downtrack_m=20.0,
                              speed_mps=15.0, neighbour_bsm=NEIGHBOUR_BSM)
    log = tmp_path / "vehicle.log"
    vehicle.start()
    started = time.monotonic()
    try:
        code = main(["vehicle", "run", str(stack), "--route", ROUTE, "--duration", "5", "--log", str(log)])
    finally:
        vehicle.stop()
        vehicle.join(2.0)
    elapsed = time.monotonic() - started
    out = capsys.readouterr().out
    assert code == 0, out
    assert 5.0 <= elapsed < 15.0
    assert f"vehicle veh1: stack {stack}, route {ROUTE} (3.00 km), transport inproc" in out
    assert re.search(r"drivers after POST \(\d of 7 up\):", out), out
    assert "running: until --duration 5 s or Ctrl-C / SIGTERM" in out
    assert re.search(rf"vehicle veh1: ran 5\.\d s on route {ROUTE}, stopped by --duration", out), out
    for name in DRIVERS:
        assert _up(_driver_line(out, "drivers after POST", name)), out
        assert _up(_driver_line(out, "drivers at the end", name)), out
    can_line = _driver_line(out, "drivers at the end", "can")
    frames_in = int(re.search(r"\[(\d+) frames in", can_line).group(1))
    assert frames_in > 200, can_line  # 5 s of a bus with VEHICLE_SPEED and PEDALS at 50 Hz and more
    assert re.search(r"\d+ fixes", _driver_line(out, "drivers at the end", "gnss"))
    guidance = next(line for line in out.splitlines() if line.startswith("  guidance: "))
    assert guidance.startswith(("  guidance: DRIVERS_READY;", "  guidance: ACTIVE;")), guidance
    assert "engaged 0x for 0.0 s, disengaged 0x" in guidance
    faults = next(line for line in out.splitlines() if line.startswith("  faults: "))
    assert "callback errors" not in faults, faults
    assert "Traceback" not in out
    assert "POST passed" in log.read_text()


def test_run_with_a_device_missing_degrades_and_says_why(tmp_path, capsys):
    """No GNSS receiver and no CAN radar: the run goes on, those drivers are FAULT with the
    reason, the interface manager's alerts are printed and counted; never a traceback.  Over
    Zenoh, so the monitor hears the vehicle through the transport's serialised messages."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    origin, heading = _route_start()
    pt = fresh_channel("cli_pt")
    gnss_port, obu_port, driver_port = free_udp_port(), free_udp_port(), free_udp_port()
    data = demo_stack(pt, "unused", free_udp_port(), obu_port, driver_port)  # GNSS to a port nobody sends to
    data["drivers"]["radar"]["params"]["bus"] = {"interface": "no_such_can_interface", "channel": "can1"}
    stack = tmp_path / "stack.yaml"
    stack.write_text(yaml.safe_dump(data))
    vehicle = LoopbackVehicle(powertrain_channel=pt, radar_channel=fresh_channel("cli_radar"), gnss_port=gnss_port,
                              obu_port=obu_port, driver_port=driver_port, origin=origin, heading_deg=heading,
                              start_downtrack_m=20.0, speed_mps=15.0, neighbour_bsm=NEIGHBOUR_BSM)
    vehicle.start()
    try:
        code = main(["vehicle", "run", str(stack), "--route", ROUTE, "--duration", "4",
                     "--transport", "zenoh", "--zenoh-listen", endpoint])
    finally:
        vehicle.stop()
        vehicle.join(2.0)
    captured = capsys.readouterr()
    out = captured.out
    assert code == 0 and "Traceback" not in out + captured.err
    assert re.search(r"drivers after POST \([0-5] of 7 up\):", out), out
    assert f"transport zenoh (listening on {endpoint})" in out
    radar = _driver_line(out, "drivers at the end", "radar")
    assert radar.split()[2] == "FAULT" and "cannot open CAN bus no_such_can_interface:can1" in radar
    gnss = _driver_line(out, "drivers at the end", "gnss")
    assert gnss.split()[2] == "FAULT" and "no data on 'nmea'" in gnss
    assert re.search(r"alert WARNING: driver /veh1/drivers/radar FAULT: .*\(capability sensor unavailable\)", out)
    faults = next(line for line in out.splitlines() if line.startswith("  faults: "))
    assert "alerts WARNING" in faults, faults
    down = re.search(r"drivers down: ([\w, ]+)", faults)
    assert down and {"gnss", "radar"} <= set(down.group(1).split(", ")), faults
    guidance = next(line for line in out.splitlines() if line.startswith("  guidance: "))
    assert "cannot engage: position" in guidance, guidance


class _Proc:
    """A subprocess whose stdout lines arrive on a queue (kept in :attr:`seen`)."""

    def __init__(self, argv: list[str], env: dict[str, str], stdin: bool = False) -> None:
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     stdin=subprocess.PIPE if stdin else None, text=True, env=env)
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def wait_line(self, pattern: str | re.Pattern, timeout_s: float) -> re.Match:
        pattern = re.compile(pattern) if isinstance(pattern, str) else pattern
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.proc.poll() is not None and self.lines.empty():
                    break
                continue
            self.seen.append(line)
            match = pattern.search(line)
            if match:
                return match
        raise AssertionError(f"no line like {pattern.pattern!r}; saw {self.seen}")

    def rest(self, timeout_s: float) -> str:
        """Everything printed until the process ends."""
        self.proc.wait(timeout=timeout_s)
        time.sleep(0.2)
        while not self.lines.empty():
            self.seen.append(self.lines.get())
        return "\n".join(self.seen)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5.0)


def test_run_as_a_user_does_engage_from_the_ui_and_stop_with_sigterm(tmp_path):
    """Three processes, as on a bench: the loopback vehicle serving its CAN buses over TCP
    (socketcand), ``carma vehicle run ... --ui``, and an operator engaging through rosbridge
    (roslibpy).  SIGTERM ends the run with the final summary and exit status 0."""
    roslibpy = pytest.importorskip("roslibpy", reason="roslibpy is in the test extra")
    origin, heading = _route_start()
    gnss_port, driver_port = free_udp_port(), free_udp_port()
    env = dict(os.environ, PYTHONPATH=str(Path(carma.__file__).resolve().parents[1]))
    env.pop("CARMA_UI_TOKEN", None)
    car = _Proc([sys.executable, str(HW_TESTS / "loopback_vehicle.py"), "--gnss-port", str(gnss_port),
                 "--driver-port", str(driver_port), "--origin", *map(str, origin), "--heading-deg", str(heading),
                 "--neighbour-bsm", NEIGHBOUR_BSM.hex(), "--duration", "40"], env, stdin=True)
    run = None
    started = time.monotonic()
    try:
        ports = json.loads(car.wait_line(r"^\{", 10.0).string)
        bus = {"interface": "socketcand", "channel": "can0",
               "options": {"host": "127.0.0.1", "port": ports["powertrain_port"]}}
        radar = {"interface": "socketcand", "channel": "can1",
                 "options": {"host": "127.0.0.1", "port": ports["radar_port"]}}
        stack = tmp_path / "stack.yaml"
        stack.write_text(yaml.safe_dump(demo_stack(bus, radar, gnss_port, ports["obu_port"], driver_port)))
        run = _Proc([sys.executable, "-m", "carma", "vehicle", "run", str(stack), "--route", ROUTE,
                     "--ui", "--ui-port", "0"], env)
        port, token = run.wait_line(ANNOUNCE, 20.0).groups()
        for name in DRIVERS:
            assert _up(_driver_line("\n".join(run.seen), "drivers after POST", name)), run.seen
        ros = roslibpy.Ros("127.0.0.1", int(port), transport="asyncio")
        ros.authenticate(token, "", "", "", 0, "operator", 0)
        ros.run(timeout=10)
        try:
            engage = roslibpy.Service(ros, "/veh1/guidance/engage", "carma_msgs/SetGuidanceEngaged")
            answer = {"success": False}
            deadline = time.monotonic() + 8.0
            while not answer["success"] and time.monotonic() < deadline:  # guidance may still be starting
                try:
                    answer = engage.call(roslibpy.ServiceRequest({"engage": True}), timeout=5)
                except roslibpy.core.ServiceException as exc:
                    # roslibpy sends the queued auth on its own 'ready' event, which a loaded
                    # machine may run after this first call: refused as an observer, try again
                    if "authenticate" not in str(exc):
                        raise
                if not answer["success"]:
                    time.sleep(0.3)
            assert answer["success"], answer
        finally:
            ros.close()
        run.wait_line(r"guidance \w+ -> ENGAGED", 5.0)
        time.sleep(2.0)  # guidance drives for a while
        run.proc.send_signal(signal.SIGTERM)
        out = run.rest(15.0)
        assert run.proc.returncode == 0, (out, run.proc.stderr.read())
        car.proc.stdin.write("report\n")
        car.proc.stdin.flush()
        seen = json.loads(car.wait_line(r"^\{", 5.0).string)
    finally:
        if run is not None:
            run.kill()
        if car.proc.stdin:
            car.proc.stdin.close()
        try:
            car.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            car.kill()
    assert re.search(rf"vehicle veh1: ran \d+\.\d s on route {ROUTE}, stopped by SIGTERM", out), out
    guidance = next(line for line in out.splitlines() if line.startswith("  guidance: "))
    assert re.match(r"  guidance: ENGAGED; engaged 1x for \d", guidance), \
        guidance
    assert _up(_driver_line(out, "drivers at the end", "controller")), out
    assert seen["enabled_commands"] > 0 and seen["max_speed_cmd_mps"] > 15.5, seen  # speed commands on CAN
    assert 2 in seen["lights"], seen  # the light bar showed ENGAGED
    assert time.monotonic() - started < 30.0
