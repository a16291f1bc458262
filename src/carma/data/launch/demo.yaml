# Two demo nodes in two processes talking over Zenoh on 127.0.0.1.
transport: zenoh
clock: wall
duration_s: 3
zenoh: {hub: "tcp/127.0.0.1:17448"}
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
