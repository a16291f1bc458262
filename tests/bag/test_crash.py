"""The SIGKILL test: a recording process killed mid-run leaves a readable file that holds
everything but (at most) the last second."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import NonSeekingReader, make_reader

from carma.bag import BagReader

SRC = str(Path(__file__).resolve().parents[2] / "src")

CHILD = r"""
import sys, time
from carma import msgs
from carma.bag import Recorder
from carma.msgs import std_msgs
rec = Recorder(sys.argv[1])   # wall-clock stamps, default bounds (1 s recorded, 0.5 s wall)
i = 0
while True:
    t = time.time_ns()
    rec.write_raw("/counter", "std_msgs/msg/Float64", msgs.serialize(std_msgs.Float64(data=float(i))), t)
    if i % 20 == 0:
        print(i, t, flush=True)
    i += 1
    time.sleep(0.001)
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _kill_after(proc: subprocess.Popen, seconds: float) -> list[tuple[int, int]]:
    """Read the child's reports for ``seconds`` after its first one (start-up excluded), then SIGKILL it."""
    reported = []
    first = proc.stdout.readline()
    if first:
        i, t = first.split()
        reported.append((int(i), int(t)))
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        i, t = line.split()
        reported.append((int(i), int(t)))
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    return reported


def test_sigkill_loses_at_most_the_last_second(tmp_path):
    bag = tmp_path / "killed"  # a rosbag2 directory: rosbags opens it too
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(bag)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env())
    reported = _kill_after(proc, 3.0)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read()[-2000:]
    assert len(reported) > 20
    last_t = reported[-1][1]
    # every message written more than one second before the last report must be there
    must_have = max(i for i, t in reported if t <= last_t - 1_000_000_000)
    mcap_file = bag / "killed_0.mcap"

    values = [msg.data for _t, _s, msg in BagReader(bag).decoded()]
    assert values[: must_have + 1] == [float(i) for i in range(must_have + 1)]
    info = BagReader(bag).info()
    assert not info.truncated and not info.has_summary

    data = mcap_file.read_bytes()
    linear = [m.log_time for _s, _c, m in NonSeekingReader(io.BytesIO(data)).iter_messages()]
    assert len(linear) == len(values)
    with mcap_file.open("rb") as f:  # the seeking reader falls back to its linear path
        assert sum(1 for _ in make_reader(f).iter_messages()) == len(values)

    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        got = [reader.deserialize(raw, c.msgtype).data for c, _t, raw in reader.messages()]
    assert got[: must_have + 1] == [float(i) for i in range(must_have + 1)]


def test_sigkill_of_carma_sim_run_record(tmp_path):
    out = tmp_path / "run.mcap"
    err = tmp_path / "stderr.txt"
    with err.open("w") as err_file:
        proc = subprocess.Popen([sys.executable, "-m", "carma", "sim", "run", "platoon", "--duration", "120",
                                 "--record", str(out)], stdout=subprocess.DEVNULL, stderr=err_file,
                                env=_env())
        deadline = time.monotonic() + 60.0
        # wait for several seconds of simulated time on disk, then kill
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.3)
            if out.exists() and BagReader(out).info().duration_s >= 2.0:
                break
        exited = proc.poll()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert exited is None and out.exists(), f"the run exited ({exited}) or wrote nothing: {err.read_text()[-2000:]}"
    info = BagReader(out).info()
    assert info.duration_s >= 2.0 and not info.truncated and not info.has_summary
    topics = {t.topic: t.count for t in info.topics}
    assert topics["/sim/world_state"] >= 10 * int(info.duration_s) - 1 and topics["/rosout"] > 0
    assert topics["/veh1/drivers/comms/inbound"] > 0 and topics["/sim/radio/tx"] > 0
    with out.open("rb") as f:
        n = sum(1 for _ in NonSeekingReader(f).iter_messages())
    assert n == info.messages
