"""Acceptance: a ``platoon`` recording opens with rosbags' AnyReader and with the ``mcap``
reader (Foxglove's conventions: ros2msg schemas, CDR), and every message decodes with the
schema in the file, in a Python that cannot import carma."""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig

from carma.bag import BagReader

ISOLATED = r"""
import json, sys
site, bag, mcap_file, expected = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
# -S: no site processing, so the editable install's .pth (which would put carma on the
# path) is not read; the libraries themselves come from site-packages.
sys.path[:] = [p for p in sys.path if p and "carma" not in p and not p.endswith("/src")] + [site]
try:
    import carma  # noqa: F401
except ImportError:
    pass
else:
    raise SystemExit("carma is importable: the test would prove nothing")

from pathlib import Path
from collections import Counter
from rosbags.highlevel import AnyReader

counts = Counter()
with AnyReader([Path(bag)]) as reader:
    types = {c.topic: c.msgtype for c in reader.connections}
    for connection, _t, raw in reader.messages():
        msg = reader.deserialize(raw, connection.msgtype)
        counts[connection.topic] += 1
        if connection.topic == "/sim/world_state":
            world = msg
assert dict(counts) == expected["counts"], ("rosbags", dict(counts))
assert {t: types[t] for t in expected["types"]} == expected["types"]
assert world.road == expected["road"] and len(world.vehicles) == expected["vehicles"]

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
counts = Counter()
with open(mcap_file, "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    summary = reader.get_summary()
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    for schema, channel, message, decoded in reader.iter_decoded_messages():
        counts[channel.topic] += 1
        if channel.topic.endswith("/drivers/comms/inbound"):
            assert len(decoded.payload) > 0  # the raw V2X bytes
assert dict(counts) == expected["counts"], ("mcap", dict(counts))
print("ok", sum(counts.values()))
"""


def test_platoon_recording_opens_without_the_platform(platoon_recording):
    bag, report, summary = platoon_recording
    info = BagReader(bag).info()
    counts = {t.topic: t.count for t in info.topics if t.count}
    assert sum(counts.values()) == summary.messages > 1000
    for topic in ("/rosout", "/sim/radio/tx", "/veh1/drivers/comms/inbound", "/veh1/drivers/comms/outbound",
                  "/veh1/sim/radio/rx", "/sim/world_state"):
        assert counts.get(topic), topic
    world = [m for _t, _s, m in BagReader(bag).decoded(["/sim/world_state"])][-1]
    expected = {"counts": counts, "road": world.road, "vehicles": len(world.vehicles),
                "types": {t.topic: t.typename for t in info.topics if t.topic in ("/sim/world_state", "/rosout")}}
    mcap_file = next(bag.glob("*.mcap"))
    site = sysconfig.get_paths()["purelib"]
    done = subprocess.run([sys.executable, "-S", "-c", ISOLATED, site, str(bag), str(mcap_file),
                           json.dumps(expected)], capture_output=True, text=True, cwd="/", timeout=240,
                          env={"PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split() == ["ok", str(summary.messages)]
