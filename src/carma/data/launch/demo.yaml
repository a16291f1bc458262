# Two demo nodes in two processes talking over Zenoh on 127.0.0.1, on the endpoint the
# carma node/topic/service tools use by default.  Runs until Ctrl-C (or SIGTERM).
transport: zenoh
clock: wall
zenoh: {hub: "tcp/127.0.0.1:7447"}
nodes:
  - class: carma.core.demo:Talker
    name: talker
    namespace: /demo
    process: talker
    params: {period_s: 0.1}
  - class: carma.core.demo:Listener
    name: listener
    namespace: /demo
    process: listener
