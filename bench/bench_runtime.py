"""Runtime benchmark: in-process dispatch rate and latency; CDR codec cost; Zenoh latency
and throughput between two OS processes on 127.0.0.1 for a ~200-byte typed message.

    .venv/bin/python bench/bench_runtime.py [--quick] [--compare] [--repeat N] [--json out.json]

Targets (issue 2): in-process >= 1,000,000 deliveries/s; Zenoh >= 100,000 typed
messages/s and p50 < 300 us on loopback; issue 16: >= 150,000 typed messages/s received.

Every run also measures, right after the typed throughput, a raw-bytes Zenoh baseline
(``zenoh_raw_throughput``): the same number of samples of the typed message's CDR size,
published with a bare Zenoh publisher and counted by a bare Zenoh subscriber callback in
the other process -- what Zenoh itself carries on this machine at this moment, with no
CARMA code, so that ``typed_over_raw`` compares the two under the same load.  Both report
the receiver's CPU time per message.  ``zenoh_throughput`` publishes from node callbacks
(bursts coalesced into batch frames by the transport); ``zenoh_throughput_unbatched``
publishes the same messages from a plain thread, one sample each.

``--compare`` also measures, in the same run and interleaved, the Zenoh throughput of the
receive paths this repository had before (bench-only patches, applied in both processes):

- ``rosbags+zenoh-thread``: rosbags CDR, each sample decoded on the Zenoh callback thread
  and posted to the executor one by one (the transport before the compiled codecs);
- ``compiled+zenoh-thread``: compiled codecs, same hand-off;
- ``compiled+batched`` (the transport as shipped): the Zenoh thread only queues samples;
  the executor decodes and delivers them in batches.
"""

from __future__ import annotations

import argparse
import json
import platform
import socket
import statistics
import subprocess
import sys
import time
import timeit

from carma import msgs
from carma.core import Context, Node
from carma.msgs import carma_msgs


def sample_message(seq: int = 0):
    """A SimVehicleTruth: about 200 bytes in CDR."""
    return carma_msgs.SimVehicleTruth(
        header=msgs.header(1.0 + seq * 1e-3, "earth/map/odom/base_link/host-0001"),
        vehicle_id="USDOT-45100-research-vehicle-0001", latitude_deg=38.95,
        longitude_deg=-77.15, altitude_m=50.0, heading_deg=90.0, speed_mps=25.0, accel_mps2=0.1,
        lane_index=1, length_m=4.8, width_m=1.9, acc_switch_on=True)


# ---------------------------------------------------------------- in-process

def inproc_rate(subscribers: int, messages: int) -> float:
    ctx = Context.simulated(rosout=False)
    counter = [0]

    def on_msg(msg, c=counter):
        c[0] += 1

    class Sub(Node):
        def on_configure(self):
            self.create_subscription(carma_msgs.SimVehicleTruth, "/bench", on_msg)

    for i in range(subscribers):
        ctx.add_node(Sub, f"sub{i}")
    pub_node = ctx.add_node(Node, "pub")
    pub = pub_node.create_publisher(carma_msgs.SimVehicleTruth, "/bench")
    msg = sample_message()
    publish = pub.publish
    batch = 1000
    t0 = time.perf_counter()
    for _ in range(messages // batch):
        for _ in range(batch):
            publish(msg)
        ctx.executor.spin_once()
    elapsed = time.perf_counter() - t0
    ctx.shutdown()
    assert counter[0] == subscribers * (messages // batch) * batch
    return counter[0] / elapsed


def inproc_latency(round_trips: int) -> list[float]:
    """Ping-pong between two nodes through the executor; one-way latency per hop in s."""
    ctx = Context.simulated(rosout=False)
    samples: list[float] = []

    class Ponger(Node):
        def on_configure(self):
            self.pub = self.create_publisher(carma_msgs.SimVehicleTruth, "/pong")
            self.create_subscription(carma_msgs.SimVehicleTruth, "/ping", self.pub.publish)

    class Pinger(Node):
        def on_configure(self):
            self.pub = self.create_publisher(carma_msgs.SimVehicleTruth, "/ping")
            self.create_subscription(carma_msgs.SimVehicleTruth, "/pong", self.on_pong)
            self.t0 = 0.0

        def on_pong(self, msg):
            samples.append((time.perf_counter() - self.t0) / 2)

    ctx.add_node(Ponger, "ponger")
    pinger = ctx.add_node(Pinger, "pinger")
    msg = sample_message()
    for _ in range(round_trips):
        pinger.t0 = time.perf_counter()
        pinger.pub.publish(msg)
        ctx.executor.spin_once()
    ctx.shutdown()
    return samples


# ---------------------------------------------------------------- CDR codecs

def codec_costs(number: int) -> dict:
    """Per-message cost in us of serialise and deserialise: compiled codec vs rosbags."""
    msg = sample_message()
    name = msgs.typename_of(msg)
    raw = msgs.serialize(msg)
    store = msgs._store
    cases = {
        "serialize_compiled": lambda: msgs.serialize(msg),
        "serialize_rosbags": lambda: bytes(store.serialize_cdr(msg, name)),
        "deserialize_compiled": lambda: msgs.deserialize(raw, name),
        "deserialize_rosbags": lambda: store.deserialize_cdr(raw, name),
    }
    best = {k: min(timeit.repeat(f, number=number, repeat=5)) / number * 1e6 for k, f in cases.items()}
    best["serialize_speedup"] = best["serialize_rosbags"] / best["serialize_compiled"]
    best["deserialize_speedup"] = best["deserialize_rosbags"] / best["deserialize_compiled"]
    return best


# ---------------------------------------------------------------- zenoh (two processes)

VARIANTS = ("compiled+batched", "compiled+zenoh-thread", "rosbags+zenoh-thread")


def apply_variant(variant: str) -> None:
    """Bench-only: put back an earlier codec and/or receive path, in this process."""
    if variant not in VARIANTS:
        raise SystemExit(f"unknown variant {variant!r} (choose from {', '.join(VARIANTS)})")
    codec, handoff = variant.split("+")
    if codec == "rosbags":
        store = msgs._store

        def serialize(msg):
            return bytes(store.serialize_cdr(msg, msgs.typename_of(msg)))

        def deserialize(data, msg_type):
            name = msg_type if isinstance(msg_type, str) else msgs.typename_of(msg_type)
            try:
                return store.deserialize_cdr(data, name)
            except Exception as exc:
                raise msgs.MessageError(str(exc)) from exc

        msgs.serialize, msgs.deserialize = serialize, deserialize
    if handoff == "zenoh-thread":
        from carma.core.transport.zenoh import ZenohTransport

        def subscribe(self, topic, msg_type, deliver):  # the transport's former subscribe
            post = self._executor.call_soon_threadsafe
            typename = msgs.typename_of(msg_type)
            deserialize = msgs.deserialize

            def on_sample(sample):
                try:
                    msg = deserialize(sample.payload.to_bytes(), typename)
                except msgs.MessageError:
                    return
                post(deliver, msg)

            subscriber = self.session.declare_subscriber(self.key(topic), on_sample)
            self._subs[id(subscriber)] = subscriber
            return id(subscriber)

        ZenohTransport.subscribe = subscribe


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def raw_sink(endpoint: str, count: int) -> None:
    """The baseline's receiver: a bare Zenoh subscriber callback that counts samples (and
    touches the payload, as a decoder would) -- no CARMA code."""
    import threading

    import zenoh

    from carma.core.transport.zenoh import loopback_config

    session = zenoh.open(loopback_config([], [endpoint], "peer"))
    state = {"received": 0, "first": 0.0, "cpu0": 0.0, "last": time.perf_counter()}
    done = threading.Event()

    def on_sample(sample):
        if state["received"] == 0:
            state["first"], state["cpu0"] = time.perf_counter(), time.process_time()
        sample.payload.to_bytes()
        state["received"] += 1
        state["last"] = time.perf_counter()
        if state["received"] == count:
            done.set()

    sub = session.declare_subscriber("bench/raw", on_sample)
    print("ready", flush=True)
    while not done.wait(0.5):
        if state["received"] and time.perf_counter() - state["last"] > 5.0:
            break
    elapsed = (state["last"] if not done.is_set() else time.perf_counter()) - state["first"]
    cpu = time.process_time() - state["cpu0"]
    print(json.dumps({"received": state["received"], "elapsed_s": elapsed, "cpu_s": cpu}), flush=True)
    sub.undeclare()
    session.close()


def zenoh_raw_throughput(count: int, size: int) -> dict:
    """The raw-bytes baseline: ``count`` samples of ``size`` bytes, bare Zenoh both ends."""
    import zenoh

    from carma.core.transport.zenoh import loopback_config

    endpoint = _endpoint()
    session = zenoh.open(loopback_config([endpoint], [], "peer"))
    child = subprocess.Popen([sys.executable, __file__, "--child", "rawsink", endpoint, str(count), VARIANTS[0]],
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    pub = session.declare_publisher("bench/raw", congestion_control=zenoh.CongestionControl.BLOCK)
    time.sleep(1.0)
    payload = bytes(size)
    put = pub.put
    t0 = time.perf_counter()
    for _ in range(count):
        put(payload)
    send_s = time.perf_counter() - t0
    line = child.stdout.readline()
    child.wait(timeout=60)
    pub.undeclare()
    session.close()
    result = json.loads(line)
    return {"payload_bytes": size, "sent_per_s": count / send_s,
            "received_per_s": result["received"] / result["elapsed_s"],
            "receiver_cpu_us_per_msg": result["cpu_s"] / max(1, result["received"]) * 1e6,
            "received": result["received"], "lost": count - result["received"]}


def zenoh_child(role: str, endpoint: str, count: int, variant: str) -> None:
    """Runs in the second process: 'echo' answers pings; 'sink' counts a burst and reports
    when all arrived or after 5 s without a message (then some were lost); 'rawsink' is
    the raw-bytes baseline's receiver."""
    if role == "rawsink":
        raw_sink(endpoint, count)
        return
    apply_variant(variant)
    ctx = Context.realtime(transport="zenoh", rosout=False,
                           transport_options={"connect": [endpoint], "listen": []})
    state = {"received": 0, "count_seen": 0, "first": 0.0, "last_seen": time.perf_counter(), "cpu0": 0.0}

    class Echo(Node):
        def on_configure(self):
            self.pub = self.create_publisher(carma_msgs.SimVehicleTruth, "/bench/pong")
            self.create_subscription(carma_msgs.SimVehicleTruth, "/bench/ping", self.pub.publish)

    class Sink(Node):
        def on_configure(self):
            self.create_subscription(carma_msgs.SimVehicleTruth, "/bench/burst", self.on_msg)
            self.create_timer(0.5, self.check_quiet)

        def on_msg(self, msg):
            if state["received"] == 0:
                state["first"], state["cpu0"] = time.perf_counter(), time.process_time()
            state["received"] += 1
            if state["received"] == count:
                self.report()

        def check_quiet(self):
            now = time.perf_counter()
            if state["received"] != state["count_seen"]:
                state["count_seen"], state["last_seen"] = state["received"], now
            elif state["received"] and now - state["last_seen"] > 5.0:
                self.report()

        def report(self):
            elapsed = time.perf_counter() - state["first"]
            cpu = time.process_time() - state["cpu0"]
            print(json.dumps({"received": state["received"], "elapsed_s": elapsed, "cpu_s": cpu}), flush=True)
            ctx.stop()

    ctx.add_node(Echo if role == "echo" else Sink, role)
    print("ready", flush=True)
    ctx.spin_for(300.0)
    ctx.shutdown()


def zenoh_latency(round_trips: int) -> list[float]:
    endpoint = _endpoint()
    ctx = Context.realtime(transport="zenoh", rosout=False,
                           transport_options={"listen": [endpoint], "connect": []})
    child = subprocess.Popen([sys.executable, __file__, "--child", "echo", endpoint, "0", VARIANTS[0]],
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    samples: list[float] = []
    state = {"t0": 0.0, "got": False}

    class Pinger(Node):
        def on_configure(self):
            self.pub = self.create_publisher(carma_msgs.SimVehicleTruth, "/bench/ping")
            self.create_subscription(carma_msgs.SimVehicleTruth, "/bench/pong", self.on_pong)

        def on_pong(self, msg):
            samples.append((time.perf_counter() - state["t0"]) / 2)
            state["got"] = True

    pinger = ctx.add_node(Pinger, "pinger")
    msg = sample_message()
    time.sleep(1.0)  # let the two sessions learn each other's interests
    for i in range(round_trips + 50):
        state["got"] = False
        state["t0"] = time.perf_counter()
        pinger.pub.publish(msg)
        ctx.spin_until_done(lambda: state["got"], timeout_s=1.0)
    child.terminate()
    child.wait()
    ctx.shutdown()
    return samples[50:]  # drop warm-up


def zenoh_throughput(count: int, variant: str = VARIANTS[0], from_executor: bool = True) -> dict:
    """One process publishes ``count`` messages as fast as it can; the other counts them.
    Publishers block on congestion, so the sender runs at the receiver's pace once the
    buffers are full.  ``from_executor``: published by a node callback on the spinning
    executor, 1,000 per callback (bursts are coalesced into batch frames, as every node's
    publishing is); otherwise from the main thread while the executor does not spin (each
    message its own sample, as before batching)."""
    endpoint = _endpoint()
    ctx = Context.realtime(transport="zenoh", rosout=False,
                           transport_options={"listen": [endpoint], "connect": []})
    child = subprocess.Popen([sys.executable, __file__, "--child", "sink", endpoint, str(count), variant],
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    node = ctx.add_node(Node, "source")
    pub = node.create_publisher(carma_msgs.SimVehicleTruth, "/bench/burst")
    time.sleep(1.0)
    msg = sample_message()
    t0 = time.perf_counter()
    if from_executor:
        left = [count]

        def burst() -> None:
            n = min(1000, left[0])
            for _ in range(n):
                pub.publish(msg)
            left[0] -= n
            if left[0]:
                ctx.executor.call_soon(burst)

        ctx.executor.call_soon_threadsafe(burst)
        ctx.spin_until_done(lambda: left[0] == 0, timeout_s=120.0)
        ctx.transport.flush()
    else:
        for _ in range(count):
            pub.publish(msg)
    send_s = time.perf_counter() - t0
    line = child.stdout.readline()
    child.wait(timeout=60)
    ctx.shutdown()
    result = json.loads(line)
    return {"variant": variant, "published_from": "executor" if from_executor else "thread",
            "sent_per_s": count / send_s,
            "received_per_s": result["received"] / result["elapsed_s"],
            "receiver_cpu_us_per_msg": result["cpu_s"] / max(1, result["received"]) * 1e6,
            "received": result["received"], "lost": count - result["received"]}


def compare_throughput(count: int, repeat: int) -> dict:
    """Every variant ``repeat`` times, interleaved; medians and ratios to the first one."""
    runs: dict[str, list[dict]] = {v: [] for v in VARIANTS}
    for _ in range(repeat):
        for variant in VARIANTS:
            runs[variant].append(zenoh_throughput(count, variant))
    out: dict = {}
    for variant, results in runs.items():
        rates = [r["received_per_s"] for r in results]
        out[variant] = {"received_per_s_median": statistics.median(rates),
                        "received_per_s_runs": [round(r) for r in rates],
                        "receiver_cpu_us_per_msg_median":
                            statistics.median(r["receiver_cpu_us_per_msg"] for r in results),
                        "lost": sum(r["lost"] for r in results)}
    base = out[VARIANTS[0]]["received_per_s_median"]
    for variant in VARIANTS[1:]:
        out[variant]["shipped_speedup"] = base / out[variant]["received_per_s_median"]
    return out


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        zenoh_child(sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5])
        return
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer iterations")
    parser.add_argument("--compare", action="store_true", help="also time the earlier Zenoh receive paths")
    parser.add_argument("--repeat", type=int, default=3, help="runs per variant with --compare (default 3)")
    parser.add_argument("--json", help="write results to this file")
    args = parser.parse_args()
    scale = 0.1 if args.quick else 1.0
    size = len(msgs.serialize(sample_message()))
    results: dict = {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()} {platform.processor()}",
                     "python": platform.python_version(), "message": "carma_msgs/SimVehicleTruth",
                     "message_cdr_bytes": size}
    results["inproc_rate_1_sub_per_s"] = inproc_rate(1, int(1_000_000 * scale))
    results["inproc_rate_10_subs_per_s"] = inproc_rate(10, int(300_000 * scale))
    lat = inproc_latency(int(100_000 * scale))
    results["inproc_latency_us"] = {"p50": pct(lat, 0.5) * 1e6, "p99": pct(lat, 0.99) * 1e6}
    results["cdr_us_per_msg"] = codec_costs(int(20_000 * scale))
    zlat = zenoh_latency(int(5_000 * scale))
    results["zenoh_latency_us"] = {"p50": pct(zlat, 0.5) * 1e6, "p99": pct(zlat, 0.99) * 1e6,
                                   "mean": statistics.fmean(zlat) * 1e6, "samples": len(zlat)}
    results["zenoh_throughput"] = zenoh_throughput(int(200_000 * scale))
    results["zenoh_throughput_unbatched"] = zenoh_throughput(int(200_000 * scale), from_executor=False)
    results["zenoh_raw_throughput"] = zenoh_raw_throughput(int(200_000 * scale), size)
    results["typed_over_raw"] = (results["zenoh_throughput"]["received_per_s"]
                                 / results["zenoh_raw_throughput"]["received_per_s"])
    if args.compare:
        results["zenoh_throughput_variants"] = compare_throughput(int(200_000 * scale), args.repeat)
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
