"""A process for the Zenoh tests: a talker that also serves a status service.

Run as ``python zenoh_peer.py ENDPOINT SECONDS``; it listens on ENDPOINT (the hub)."""

import sys

from carma.core import Context
from carma.core.demo import Talker

endpoint, seconds = sys.argv[1], float(sys.argv[2])
ctx = Context.realtime(transport="zenoh", transport_options={"listen": [endpoint], "connect": []})
ctx.add_node(Talker, "talker", "/demo", {"period_s": 0.02})
print("ready", flush=True)
ctx.spin_for(seconds)
ctx.shutdown()
