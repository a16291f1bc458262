"""`carma sim run` is honest: configure failures exit non-zero with one line, bad output
paths are rejected before the run, SIGTERM / Ctrl-C still give a summary and an
interrupted report, faults appear in the summary, progress only on a terminal."""

import io
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from carma.cli.sim import Progress, _StopOnSignals, check_output_path, fault_lines, summary_text
from carma.core.errors import ConfigError


def carma(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "carma", *args], capture_output=True, text=True, timeout=timeout)


def test_configure_failure_exits_non_zero_with_one_line_and_writes_the_report(tmp_path):
    report = tmp_path / "r.json"
    out = carma("sim", "run", "cruise", "--duration", "5", "--report", str(report),
                "--set", "veh1.guidance.plugin_params.LaneChange.negotiaton_wait_s=5")
    assert out.returncode == 3
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: veh1: guidance failed to configure: ")
    assert "negotiaton_wait_s" in lines[0]
    data = json.loads(report.read_text())
    assert data["sim_time_s"] == 0.0 and data["node_failures"][0][1] == "configure"


@pytest.mark.parametrize("option", ["--report", "--log"])
def test_bad_output_path_is_rejected_before_the_run(tmp_path, option):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    started = time.monotonic()
    out = carma("sim", "run", "cruise", option, str(blocker / "out.json"))
    assert out.returncode == 1 and out.stdout == ""
    assert out.stderr.strip() == f"error: {option} {blocker / 'out.json'}: {blocker} is not a directory"
    assert time.monotonic() - started < 60  # rejected at once, not after a 60 s scenario


def test_output_path_checks(tmp_path):
    assert check_output_path("--report", None) is None
    assert check_output_path("--report", str(tmp_path / "new" / "dir" / "r.json")) == tmp_path / "new" / "dir" / "r.json"
    with pytest.raises(ConfigError, match="is a directory, not a file"):
        check_output_path("--log", str(tmp_path))
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # running as root: permissions do not bind
            pytest.skip("running as root")
        with pytest.raises(ConfigError, match="is not writable"):
            check_output_path("--report", str(locked / "r.json"))
    finally:
        locked.chmod(0o700)


def _wait_for_run(proc, log, timeout_s=120):
    """Until the run is spinning: the route node logs ROUTE_STARTED once the host's
    position arrives, which needs the world to step."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"carma exited early: {proc.communicate()}")
        if log.exists() and "ROUTE_STARTED" in log.read_text(errors="replace"):
            return
        time.sleep(0.2)
    raise AssertionError("the run did not start")


@pytest.mark.parametrize("extra", [[], ["--realtime", "--transport", "zenoh"]], ids=["deterministic", "realtime-zenoh"])
def test_sigterm_stops_the_run_and_writes_an_interrupted_report(tmp_path, extra):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    report, log = tmp_path / "r.json", tmp_path / "run.log"
    args = ["sim", "run", "cruise", "--duration", "600", "--report", str(report), "--log", str(log), *extra]
    if "--transport" in extra:
        args += ["--zenoh-listen", f"tcp/127.0.0.1:{port}"]
    proc = subprocess.Popen([sys.executable, "-m", "carma", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_run(proc, log)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143, stderr
    data = json.loads(report.read_text())
    assert data["interrupted"] is True
    assert 1.0 < data["sim_time_s"] < 600.0
    assert "veh1" in data["vehicles"] and "alerts" in data["vehicles"]["veh1"]
    assert "(INTERRUPTED)" in stdout.splitlines()[0]
    assert stderr.strip().splitlines()[-1].startswith("interrupted by SIGTERM at ")


class _FakeSession:
    def __init__(self):
        self.stops = 0

    def stop(self):
        self.stops += 1


def test_ctrl_c_asks_the_session_to_stop_and_a_second_aborts():
    session = _FakeSession()
    before = signal.getsignal(signal.SIGINT)  # default_int_handler, or SIG_IGN when started in the background
    with _StopOnSignals() as stopper:
        stopper.attach(session)
        signal.raise_signal(signal.SIGINT)
        assert stopper.received == "SIGINT" and session.stops == 1
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before  # restored as it was


def test_a_signal_during_the_build_stops_the_session_once_attached():
    session = _FakeSession()
    with _StopOnSignals() as stopper:
        signal.raise_signal(signal.SIGTERM)
        assert session.stops == 0
        stopper.attach(session)
        assert session.stops == 1


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_line_on_a_terminal_only_for_long_runs():
    tty = _Tty()
    progress = Progress(tty)
    progress(10.0, 60.0, 2.0)
    progress(10.5, 60.0, 2.1)  # within the refresh interval: not rewritten
    progress(20.0, 60.0, 4.0)
    assert tty.getvalue() == "\rsim    10.0 / 60.0 s  5.0x real time\rsim    20.0 / 60.0 s  5.0x real time"
    progress.clear()
    assert tty.getvalue().endswith("\r" + " " * len("sim    20.0 / 60.0 s  5.0x real time") + "\r")
    short = _Tty()
    Progress(short)(5.0, 20.0, 1.0)
    pipe = io.StringIO()
    Progress(pipe)(10.0, 60.0, 2.0)
    assert short.getvalue() == "" and pipe.getvalue() == ""


def test_fault_lines_list_what_went_wrong():
    v = {"collisions": [{"t_s": 41.0, "with": "lead", "relative_speed_mps": 3.5, "detail": ""}],
         "alerts": {"DRIVERS_READY": 3, "WARNING": 2, "FATAL": 1},
         "node_failures": [],
         "disengagements": [{"t_s": 35.2, "to_state": "ACTIVE", "reason": "driver override"}],
         "takeover_requests": [{"t_s": 34.0, "last_t_s": 35.0, "source": "g", "message": "take control"}],
         "overrides": [{"t_s": 35.1, "guidance_state": "ENGAGED"}],
         "emergency_interventions": [{"t_s": 40.0, "level": "EMERGENCY_STOP", "reason": "stopped car"}],
         "safety_interventions": {"LIMIT": 4, "EMERGENCY_STOP": 1},
         "planning_failures": 2,
         "unavailable_plugins": [{"plugin": "LaneChange: no lateral control", "first_t_s": 3.0}],
         "left_route": [{"t_s": 50.0}],
         "capability_losses": [{"reason": "forward_sensing: radar FAULT", "first_t_s": 39.0}]}
    assert fault_lines(v) == [
        "faults: COLLISIONS 1: 41.0 s with lead at 3.5 m/s",
        "alerts: FATAL 1, WARNING 2",
        "disengaged 1x: 35.2 s driver override",
        "take-over requests 1: 34.0 s take control",
        "driver overrides 1 (first at 35.1 s)",
        "emergency interventions 1: 40.0 s stopped car",
        "safety interventions: LIMIT 4, EMERGENCY_STOP 1",
        "planning failures 2",
        "plug-ins unavailable: LaneChange: no lateral control",
        "LEFT_ROUTE 1x (first at 50.0 s)",
        "capabilities lost: forward_sensing: radar FAULT",
    ]
    assert fault_lines({"alerts": {"DRIVERS_READY": 1}, "node_failures": []}) == ["faults: none"]
    assert fault_lines({"distance_m": 1.0}) == []  # no platform (world-only run)


def test_summary_marks_an_interrupted_run():
    report = {"scenario": "s", "seed": 1, "sim_time_s": 3.0, "wall_time_s": 1.0, "real_time_factor": 3.0,
              "collisions": 0, "interrupted": True, "vehicles": {}}
    assert summary_text(report, None).startswith("scenario s (seed 1): 3.0 s simulated (INTERRUPTED) in 1.0 s")


def test_summary_shows_signal_approaches_and_red_violations() -> None:
    from carma.cli.sim import vehicle_signal_line
    line = vehicle_signal_line([{"intersection_id": 1001, "group_id": 2, "stops": 1, "time_stopped_s": 12.34,
                                 "red_violations": 0, "passed": True},
                                {"intersection_id": 1001, "group_id": 4, "stops": 0, "time_stopped_s": 0.0,
                                 "red_violations": 1, "passed": False}])
    assert line == ("signals: intersection 1001 group 2: 1 stops, stopped 12.3 s, passed; "
                    "intersection 1001 group 4: 0 stops, stopped 0.0 s, RED VIOLATIONS 1, not passed")
