"""A distributed run gives the report of the in-process lockstep run; faults end it cleanly.

Everything on 127.0.0.1 (the coordinator listens on a free loopback port; Zenoh
scouting is off)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from carma.session import Session
from carma.sim.distributed.coordinator import run_distributed
from carma.sim.distributed.protocol import free_endpoint

SRC = Path(__file__).resolve().parents[3] / "src"
WALL_KEYS = ("wall_time_s", "real_time_factor", "distributed")


def _comparable(report):
    out = json.loads(json.dumps(report))  # what --report writes
    for key in WALL_KEYS:
        out.pop(key, None)
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("scenario,duration_s", [("lane-change", 8.0), ("platoon_disturbance", 4.0)])
def test_two_workers_give_the_in_process_report(scenario, duration_s):
    reference = Session(scenario, seed=1, lockstep=True).run(duration_s)
    report = run_distributed(scenario, workers=2, seed=1, duration_s=duration_s, barrier_timeout_s=20.0)
    d = report["distributed"]
    assert d["error"] is None and set(d["workers"]) == {"w1", "w2"}
    assert sorted(v for w in d["workers"].values() for v in w["vehicles"]) == sorted(d["placement"])
    for w in d["workers"].values():
        assert w["cpu_s"] > 0 and w["barrier_wait_s"] >= 0 and not _alive(w["pid"])
    assert d["barriers"] == 2 * round(duration_s / 0.1)
    # The vehicles really ran on the workers: their platform metrics are in the report.
    assert all("guidance_engaged_s" in v for vid, v in report["vehicles"].items() if vid in d["placement"])
    assert _comparable(report) == _comparable(reference)


def _cli(*args, env=None):
    return subprocess.Popen([sys.executable, "-m", "carma", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, PYTHONPATH=str(SRC), **(env or {})))


def _children(pid):
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
                cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if int(stat.split(")")[-1].split()[1]) == pid:
                out[int(entry.name)] = cmd
    return out


def _wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_worker_killed_mid_run_ends_it_with_a_partial_report(tmp_path):
    report_path = tmp_path / "r.json"
    proc = _cli("sim", "run", "lane-change", "--duration", "60", "--workers", "2", "--report", str(report_path),
                "--barrier-timeout", "20")
    try:
        workers = _wait_for(lambda: {p: c for p, c in _children(proc.pid).items() if "--name w2" in c}, 15, "w2")
        w2 = next(iter(workers))
        # Let it run (both workers built and stepping) before the kill.
        time.sleep(6.0)
        os.kill(w2, signal.SIGKILL)
        out, err = proc.communicate(timeout=25)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 4, err
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "worker w2 lost at barrier" in lines[0], err
    report = json.loads(report_path.read_text())
    assert report["interrupted"] is True and 0.0 < report["sim_time_s"] < 60.0
    d = report["distributed"]
    assert d["lost_worker"] == "w2" and d["workers"]["w2"]["lost"] is True
    # w1's part still arrived: its vehicle's platform metrics are in the partial report.
    assert d["workers"]["w1"]["cpu_s"] is not None
    assert "guidance_engaged_s" in report["vehicles"][d["workers"]["w1"]["vehicles"][0]]
    assert not _children(proc.pid) and not any(_alive(w["pid"]) for w in d["workers"].values() if w["pid"])


def test_a_worker_that_never_joins_ends_the_run_naming_it(tmp_path):
    placement = tmp_path / "placement.yaml"
    placement.write_text("vehicles: {veh2: far-away}\n")
    report_path = tmp_path / "r.json"
    proc = _cli("sim", "run", "lane-change", "--duration", "5", "--workers", "1", "--placement", str(placement),
                "--join-timeout", "4", "--report", str(report_path))
    out, err = proc.communicate(timeout=28)
    assert proc.returncode == 4, err
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "worker far-away did not join within 4 s" in lines[0]
    assert "carma sim worker --connect tcp/127.0.0.1:" in lines[0]
    report = json.loads(report_path.read_text())
    assert report["sim_time_s"] == 0.0 and report["distributed"]["lost_worker"] == "far-away"
    assert report["distributed"]["workers"]["w1"]["joined"] is True
    pid = report["distributed"]["workers"]["w1"]["pid"]
    assert pid and not _alive(pid)


def test_a_worker_with_other_message_definitions_is_refused(tmp_path):
    import shutil

    # "Another machine": a copy of the platform whose message definitions differ by one line.
    copy = tmp_path / "src"
    shutil.copytree(SRC / "carma", copy / "carma", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    msg = copy / "carma" / "msgs" / "carma_msgs" / "msg" / "SimFault.msg"
    msg.write_text(msg.read_text() + "# one more line\n")
    endpoint = free_endpoint()
    placement = tmp_path / "placement.yaml"
    placement.write_text("vehicles: {veh2: other}\n")
    report_path = tmp_path / "r.json"
    run = _cli("sim", "run", "lane-change", "--duration", "5", "--workers", "1", "--placement", str(placement),
               "--lockstep-listen", endpoint, "--join-timeout", "20", "--report", str(report_path))
    worker = subprocess.Popen([sys.executable, "-m", "carma", "sim", "worker", "--connect", endpoint, "--name", "other"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=str(copy)))
    try:
        w_out, w_err = worker.communicate(timeout=25)
        out, err = run.communicate(timeout=25)
    finally:
        for p in (worker, run):
            if p.poll() is None:
                p.kill()
    assert worker.returncode == 4 and "refused: worker other: message definitions differ" in w_err
    assert run.returncode == 4
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "worker other: message definitions differ" in lines[0], err
    report = json.loads(report_path.read_text())
    assert report["interrupted"] is True and report["distributed"]["lost_worker"] == "other"
    assert not _alive(report["distributed"]["workers"]["w1"]["pid"])


def test_no_worker_at_all_is_a_configuration_error():
    from carma.core.errors import ConfigError

    with pytest.raises(ConfigError, match="at least one worker"):
        run_distributed("lane-change", workers=0, duration_s=1.0)


def test_a_worker_started_by_hand_joins_through_the_placement_file(tmp_path):
    """'Another machine': a worker process started on its own (carma sim worker --connect),
    pinned by the placement file; the local worker hosts the rest; same report."""
    endpoint = free_endpoint()
    placement = tmp_path / "placement.yaml"
    placement.write_text("vehicles: {veh1: lab-pc}\n")
    worker = subprocess.Popen([sys.executable, "-m", "carma", "sim", "worker", "--connect", endpoint,
                               "--name", "lab-pc", "--join-timeout", "25"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=str(SRC)))
    try:
        report = run_distributed("lane-change", workers=1, placement_file=str(placement), seed=3, duration_s=3.0,
                                 endpoint=endpoint, barrier_timeout_s=20.0)
        _out, err = worker.communicate(timeout=10)
    finally:
        if worker.poll() is None:
            worker.kill()
    assert worker.returncode == 0, err
    d = report["distributed"]
    assert d["placement"] == {"veh1": "lab-pc", "veh2": "w1"}
    assert d["workers"]["lab-pc"]["local"] is False and d["workers"]["lab-pc"]["pid"] == worker.pid
    reference = Session("lane-change", seed=3, lockstep=True).run(3.0)
    assert _comparable(report) == _comparable(reference)


def test_node_list_names_the_worker_of_each_node():
    import threading

    from carma.core.transport.zenoh import ZenohTransport

    endpoint = free_endpoint()
    result = {}
    run = threading.Thread(target=lambda: result.update(
        report=run_distributed("lane-change", workers=2, duration_s=30.0, endpoint=endpoint, barrier_timeout_s=20.0)))
    run.start()
    hosts = {}
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not {"w1", "w2"} <= set(hosts.values()):
            time.sleep(0.5)
            try:
                tools = ZenohTransport(connect=[endpoint], mode="client")
            except Exception:
                continue
            try:
                hosts = {node: name for kind, node, name, _t in tools.graph_snapshot(1.0) if kind == "host"}
            finally:
                tools.close()
    finally:
        run.join(timeout=60)
    assert hosts["/sim/world"] == "coordinator"
    placement = result["report"]["distributed"]["placement"]
    assert hosts["/veh1/guidance/guidance"] == placement["veh1"]
    assert hosts["/veh2/guidance/guidance"] == placement["veh2"]


def test_realtime_paces_the_barriers_and_measures_the_link():
    """--realtime with workers: the barriers follow the wall clock (the nodes keep the
    simulated clock, so the report is still the in-process one); each worker's clock
    offset and one-way latency to the coordinator are measured."""
    t0 = time.monotonic()
    report = run_distributed("lane-change", workers=1, seed=2, duration_s=3.0, realtime=True, barrier_timeout_s=20.0)
    assert report["wall_time_s"] >= 3.0 - 0.05
    d = report["distributed"]
    assert "late_barriers" in d["realtime"] and d["realtime"]["worst_lag_s"] >= 0.0
    w1 = d["workers"]["w1"]
    assert abs(w1["clock_offset_ms"]) < 50.0  # one machine: one clock, asymmetric processing only
    assert 0.0 < w1["latency_ms"]["p50"] <= w1["latency_ms"]["p99"] and w1["latency_ms"]["samples"] == 61
    assert time.monotonic() - t0 >= 3.0
    assert _comparable(report) == _comparable(Session("lane-change", seed=2, lockstep=True).run(3.0))


def test_a_worker_stops_when_the_coordinator_dies(tmp_path):
    """A worker started by hand (no parent to die with) sees the coordinator's liveliness
    token go and stops at once, in one line, instead of waiting for the barrier timeout."""
    endpoint = free_endpoint()
    placement = tmp_path / "placement.yaml"
    placement.write_text("vehicles: {veh1: solo, veh2: solo}\n")
    run = _cli("sim", "run", "lane-change", "--duration", "60", "--workers", "0", "--placement", str(placement),
               "--lockstep-listen", endpoint, "--barrier-timeout", "60")
    worker = subprocess.Popen([sys.executable, "-m", "carma", "sim", "worker", "--connect", endpoint, "--name", "solo"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=str(SRC)))
    try:
        time.sleep(8.0)  # joined, built, stepping
        assert worker.poll() is None and run.poll() is None
        os.kill(run.pid, signal.SIGKILL)
        t0 = time.monotonic()
        _out, err = worker.communicate(timeout=15)
        took = time.monotonic() - t0
    finally:
        for p in (worker, run):
            if p.poll() is None:
                p.kill()
        run.wait()
    assert worker.returncode == 4
    assert err.strip().splitlines()[-1].startswith(f"error: worker solo: the coordinator at {endpoint} is gone")
    assert took < 10.0


def test_ctrl_c_stops_the_run_and_every_worker(tmp_path):
    report_path = tmp_path / "r.json"
    proc = _cli("sim", "run", "lane-change", "--duration", "60", "--workers", "2", "--report", str(report_path))
    try:
        workers = _wait_for(lambda: [p for p, c in _children(proc.pid).items() if "sim worker" in c and
                                     len(_children(proc.pid)) >= 2], 15, "two workers")
        time.sleep(5.0)  # running
        os.kill(proc.pid, signal.SIGINT)
        _out, err = proc.communicate(timeout=25)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted by SIGINT" in err
    report = json.loads(report_path.read_text())
    assert report["interrupted"] is True and report["distributed"]["error"] is None
    # Both workers sent their part before they ended: their vehicles' metrics are there.
    assert all(w["cpu_s"] is not None for w in report["distributed"]["workers"].values())
    assert not any(_alive(pid) for pid in workers)
