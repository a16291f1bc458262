"""Radio channel models: a DSRC-like broadcast medium and a cellular point-to-point link.

Bytes only: frames carry an opaque payload; the channel decides who hears it and when.

DSRC: a frame from a sender reaches every other radio node within ``range_m`` of it at
transmit time.  Each receiver independently loses it with probability::

    p_loss(d) = base_loss + (1 - base_loss) * (d / range_m) ** distance_loss_exponent

(1 beyond the range; ``distance_loss_exponent`` 0 means ``base_loss`` everywhere in range),
and hears it ``latency_s + U(0, jitter_s)`` later.

Cellular: a frame goes to one named peer.  The first frame between two peers opens a
connection (``setup_delay_s`` + ``U(0, setup_jitter_s)``, like placing a call); frames sent
while it opens wait.  Afterwards delivery is in order, after ``latency_s + U(0, jitter_s)``,
and lost only with probability ``loss`` (default 0: a reliable link).

Degradations (scenario events) add loss and latency and shrink the DSRC range for a time
window, for all nodes or only frames to or from the named ones.

Every (sender, receiver) link draws from its own random stream, so adding a node does not
change what the others hear.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from carma.sim.errors import RadioError
from carma.sim.rng import RngStreams

__all__ = [
    "CHANNEL_DSRC",
    "CHANNEL_CELLULAR",
    "DsrcConfig",
    "CellularConfig",
    "Degradation",
    "Frame",
    "Delivery",
    "RadioStats",
    "RadioChannel",
]

CHANNEL_DSRC = 0
CHANNEL_CELLULAR = 1


@dataclass(frozen=True, slots=True)
class DsrcConfig:
    """DSRC broadcast channel settings."""

    range_m: float = 300.0
    base_loss: float = 0.0
    distance_loss_exponent: float = 6.0
    latency_s: float = 0.002
    jitter_s: float = 0.001

    def __post_init__(self) -> None:
        _check_config("dsrc", range_m=(self.range_m, 0.0, math.inf, False),
                      base_loss=(self.base_loss, 0.0, 1.0, True),
                      distance_loss_exponent=(self.distance_loss_exponent, 0.0, math.inf, True),
                      latency_s=(self.latency_s, 0.0, math.inf, True),
                      jitter_s=(self.jitter_s, 0.0, math.inf, True))

    def loss_probability(self, distance_m: float, extra_loss: float = 0.0,
                         range_scale: float = 1.0) -> float:
        """Probability that a receiver at ``distance_m`` loses a frame."""
        rng_m = self.range_m * range_scale
        if distance_m > rng_m or rng_m <= 0.0:
            return 1.0
        if self.distance_loss_exponent == 0.0:  # no distance dependence inside the range
            p = self.base_loss
        else:
            p = self.base_loss + (1.0 - self.base_loss) * (
                distance_m / rng_m) ** self.distance_loss_exponent
        return min(1.0, p + extra_loss * (1.0 - p))


@dataclass(frozen=True, slots=True)
class CellularConfig:
    """Cellular link settings."""

    setup_delay_s: float = 3.0
    setup_jitter_s: float = 0.0
    latency_s: float = 0.06
    jitter_s: float = 0.02
    loss: float = 0.0

    def __post_init__(self) -> None:
        _check_config("cellular", setup_delay_s=(self.setup_delay_s, 0.0, math.inf, True),
                      setup_jitter_s=(self.setup_jitter_s, 0.0, math.inf, True),
                      latency_s=(self.latency_s, 0.0, math.inf, True),
                      jitter_s=(self.jitter_s, 0.0, math.inf, True),
                      loss=(self.loss, 0.0, 1.0, True))


def _check_config(where: str, **fields: tuple[float, float, float, bool]) -> None:
    for name, (value, lo, hi, lo_inclusive) in fields.items():
        ok = (value >= lo if lo_inclusive else value > lo) and value <= hi
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not ok:
            bound = "[" if lo_inclusive else "("
            raise RadioError(f"{where}.{name} = {value!r} is outside {bound}{lo}, {hi}]")


@dataclass(frozen=True, slots=True)
class Degradation:
    """A time window of worse radio conditions.

    ``nodes`` empty means everybody; otherwise frames sent or received by a named node.
    ``channel`` is "dsrc", "cellular" or "all".
    """

    start_s: float
    end_s: float
    extra_loss: float = 0.0
    range_scale: float = 1.0
    extra_latency_s: float = 0.0
    nodes: frozenset[str] = frozenset()
    channel: str = "all"

    def __post_init__(self) -> None:
        if self.end_s < self.start_s:
            raise RadioError(f"degradation ends ({self.end_s}) before it starts ({self.start_s})")
        if not 0.0 <= self.extra_loss <= 1.0:
            raise RadioError(f"degradation extra_loss {self.extra_loss} not in [0, 1]")
        if self.range_scale < 0.0 or self.extra_latency_s < 0.0:
            raise RadioError("degradation range_scale and extra_latency_s must be >= 0")
        if self.channel not in ("dsrc", "cellular", "all"):
            raise RadioError(f"degradation channel {self.channel!r} not dsrc, cellular or all")

    def applies(self, now_s: float, channel: int, sender: str, receiver: str) -> bool:
        if not self.start_s <= now_s < self.end_s:
            return False
        if self.channel == "dsrc" and channel != CHANNEL_DSRC:
            return False
        if self.channel == "cellular" and channel != CHANNEL_CELLULAR:
            return False
        return not self.nodes or sender in self.nodes or receiver in self.nodes


@dataclass(frozen=True, slots=True)
class Frame:
    """Bytes on the air."""

    channel: int
    sender_id: str
    payload: bytes
    target_id: str = ""
    psid: int = 0
    tx_time_s: float = 0.0


@dataclass(frozen=True, slots=True, order=True)
class Delivery:
    """A frame arriving at a receiver at ``time_s``."""

    time_s: float
    seq: int
    receiver_id: str = field(compare=False)
    frame: Frame = field(compare=False)


@dataclass(slots=True)
class RadioStats:
    """Counters per channel: frames sent, receptions scheduled, receptions lost."""

    sent: dict[int, int] = field(default_factory=lambda: {CHANNEL_DSRC: 0, CHANNEL_CELLULAR: 0})
    delivered: dict[int, int] = field(default_factory=lambda: {CHANNEL_DSRC: 0, CHANNEL_CELLULAR: 0})
    lost: dict[int, int] = field(default_factory=lambda: {CHANNEL_DSRC: 0, CHANNEL_CELLULAR: 0})
    undeliverable: int = 0


class RadioChannel:
    """The shared radio medium of the world.

    ``transmit(frame, now_s, positions)`` schedules the receptions of one frame;
    ``due(now_s)`` pops the receptions whose time has come, in time order.  ``positions``
    maps every radio node id (vehicles and infrastructure) to its (east_m, north_m) at
    transmit time.
    """

    def __init__(self, streams: RngStreams, dsrc: DsrcConfig | None = None,
                 cellular: CellularConfig | None = None) -> None:
        self.dsrc = dsrc or DsrcConfig()
        self.cellular = cellular or CellularConfig()
        self._streams = streams
        # (time_s, seq, delivery): tuples compare in C, in the order Delivery defines
        # (time, then send order; seq is unique so the delivery itself is never compared)
        self._queue: list[tuple[float, int, Delivery]] = []
        self._link_streams: dict[tuple[str, str], np.random.Generator] = {}
        self._seq = 0
        self._degradations: list[Degradation] = []
        self._cell_ready_s: dict[frozenset[str], float] = {}
        self._cell_last_s: dict[tuple[str, str], float] = {}
        self.stats = RadioStats()

    def add_degradation(self, degradation: Degradation) -> None:
        self._degradations.append(degradation)

    def cellular_ready_time(self, a: str, b: str) -> float | None:
        """When the cellular connection between ``a`` and ``b`` is (or was) open; None if never used."""
        return self._cell_ready_s.get(frozenset((a, b)))

    def pending(self) -> int:
        return len(self._queue)

    def _conditions(self, now_s: float, channel: int, sender: str,
                    receiver: str) -> tuple[float, float, float]:
        extra_loss, scale, extra_latency = 0.0, 1.0, 0.0
        for deg in self._degradations:
            if deg.applies(now_s, channel, sender, receiver):
                extra_loss = 1.0 - (1.0 - extra_loss) * (1.0 - deg.extra_loss)
                scale *= deg.range_scale
                extra_latency += deg.extra_latency_s
        return extra_loss, scale, extra_latency

    def _push(self, time_s: float, receiver: str, frame: Frame) -> Delivery:
        self._seq += 1
        delivery = Delivery(time_s, self._seq, receiver, frame)
        heapq.heappush(self._queue, (time_s, self._seq, delivery))
        return delivery

    def _dsrc_stream(self, sender: str, receiver: str) -> np.random.Generator:
        """The random stream of one DSRC link (the same object as ``radio/dsrc/<s>-><r>``)."""
        rng = self._link_streams.get((sender, receiver))
        if rng is None:
            rng = self._link_streams[(sender, receiver)] = self._streams.stream(f"radio/dsrc/{sender}->{receiver}")
        return rng

    def transmit(self, frame: Frame, now_s: float,
                 positions: Mapping[str, tuple[float, float]]) -> list[Delivery]:
        """Schedule the receptions of ``frame`` sent at ``now_s``; returns them."""
        if frame.channel == CHANNEL_DSRC:
            return self._transmit_dsrc(frame, now_s, positions)
        if frame.channel == CHANNEL_CELLULAR:
            return self._transmit_cellular(frame, now_s, positions)
        raise RadioError(f"radio frame from {frame.sender_id!r}: unknown channel {frame.channel}")

    def _transmit_dsrc(self, frame: Frame, now_s: float,
                       positions: Mapping[str, tuple[float, float]]) -> list[Delivery]:
        self.stats.sent[CHANNEL_DSRC] += 1
        origin = positions.get(frame.sender_id)
        if origin is None:
            self.stats.undeliverable += 1
            return []
        out = []
        for receiver in sorted(positions):
            if receiver == frame.sender_id:
                continue
            pos = positions[receiver]
            dist = math.hypot(pos[0] - origin[0], pos[1] - origin[1])
            extra_loss, scale, extra_latency = self._conditions(
                now_s, CHANNEL_DSRC, frame.sender_id, receiver)
            if dist > self.dsrc.range_m * scale:
                continue  # out of range: not a reception attempt
            rng = self._dsrc_stream(frame.sender_id, receiver)
            u_loss, u_jitter = rng.random(2)
            if u_loss < self.dsrc.loss_probability(dist, extra_loss, scale):
                self.stats.lost[CHANNEL_DSRC] += 1
                continue
            latency = self.dsrc.latency_s + extra_latency + u_jitter * self.dsrc.jitter_s
            out.append(self._push(now_s + latency, receiver, frame))
            self.stats.delivered[CHANNEL_DSRC] += 1
        return out

    def _transmit_cellular(self, frame: Frame, now_s: float,
                           positions: Mapping[str, tuple[float, float]]) -> list[Delivery]:
        self.stats.sent[CHANNEL_CELLULAR] += 1
        sender, target = frame.sender_id, frame.target_id
        if not target:
            raise RadioError(f"cellular frame from {sender!r} has no target_id")
        if target not in positions or sender not in positions or target == sender:
            self.stats.undeliverable += 1
            return []
        rng = self._streams.stream(f"radio/cellular/{sender}->{target}")
        u_setup, u_loss, u_jitter = rng.random(3)
        pair = frozenset((sender, target))
        ready = self._cell_ready_s.get(pair)
        if ready is None:
            ready = now_s + self.cellular.setup_delay_s + u_setup * self.cellular.setup_jitter_s
            self._cell_ready_s[pair] = ready
        extra_loss, _, extra_latency = self._conditions(now_s, CHANNEL_CELLULAR, sender, target)
        p_loss = 1.0 - (1.0 - self.cellular.loss) * (1.0 - extra_loss)
        if u_loss < p_loss:
            self.stats.lost[CHANNEL_CELLULAR] += 1
            return []
        start = max(now_s, ready)
        arrive = start + self.cellular.latency_s + extra_latency + u_jitter * self.cellular.jitter_s
        arrive = max(arrive, self._cell_last_s.get((sender, target), -math.inf))  # in order
        self._cell_last_s[(sender, target)] = arrive
        delivery = self._push(arrive, target, frame)
        self.stats.delivered[CHANNEL_CELLULAR] += 1
        return [delivery]

    def due(self, now_s: float) -> list[Delivery]:
        """Pop every reception with ``time_s <= now_s`` (time order, then send order)."""
        out = []
        queue, limit = self._queue, now_s + 1e-9
        while queue and queue[0][0] <= limit:
            out.append(heapq.heappop(queue)[2])
        return out
