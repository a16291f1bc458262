"""The platoon follower's gap policy, leader choice and CACC law, with the law's
string-stability analysis (issue 11, item 3; the derivation is in docs/PLATOONING.md).

Everything here is pure and time-injected: the caller passes the time and the
measurements of each cycle, nothing reads a clock, a topic or the guidance context, so
the plug-in, the tests and ``bench/bench_string_stability.py`` drive the same code.

What sits between this law and the wheels (what the design is based on):

* guidance sends a ``LongitudinalCommand(speed_mps, max_accel_mps2, ...)`` at 10 Hz;
* the controller's low-level speed loop (``MODE_SPEED``) turns it into a commanded
  acceleration ``a_cmd = clip(k_v * (v_cmd - v), -decel, +accel)`` with
  ``k_v = speed_gain_per_s`` (1.0 /s in the simulator);
* a first-order actuator lag ``tau`` (0.5 s by default) takes ``a_cmd`` to the wheels.

:class:`CaccLaw` computes a desired acceleration ``u`` and hands it to that loop as the
speed command ``v_cmd = v + u / k_v`` (so ``a_cmd = u`` when the loop samples the speed
the law used): the plant seen by the law is ``u -> 1/(tau s + 1) -> a``.

The law is Ploeg's CACC (Ploeg et al., ITSC 2011; IEEE T-CST 2014) with one change::

    e    = gap - n (r + h v)                       spacing error to the vehicle followed
    h du/dt = -u + kp e + kd de/dt + F[u_p]         (time constant n h when n gaps ahead)
    F(s) = (1 + T_lead s) / (1 + T_lag s)           lead on the sent acceleration u_p

``u_p`` is the followed vehicle's *sent* (commanded) acceleration, which reaches this car
``D`` seconds late.  Ploeg's plain feed-forward (``F = 1``) is string unstable at
``h = 0.6 s`` with ``tau = 0.5 s`` once ``D`` is 0.1-0.2 s (peak ``|Gamma|`` 1.003-1.086);
the phase lead of ``F`` buys back the phase the delay costs and makes it stable
(:func:`peak_string_gain`).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from carma.guidance.plugins import speed_loop_accel_mps2

__all__ = [
    "FUTURE_STAMP_TOLERANCE_S",
    "CaccInputs",
    "CaccLaw",
    "CaccOutput",
    "CaccParams",
    "GapPolicy",
    "LeaderMode",
    "LeaderSelector",
    "MemberView",
    "PlatoonControlError",
    "PredecessorData",
    "closed_loop_poles",
    "gap_to_member_m",
    "peak_string_gain",
    "predicted_accel_mps2",
    "smallest_stable_time_gap_s",
    "string_transfer",
]


FUTURE_STAMP_TOLERANCE_S = 0.05  # clock offset between vehicles tolerated in a data stamp


class PlatoonControlError(ValueError):
    """A bad parameter or input of the platoon controller (the message names which)."""


def _finite(where: str, **values: float) -> None:
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise PlatoonControlError(f"{where}.{name} must be a finite number, got {value!r}")


def _positive(where: str, **values: float) -> None:
    _finite(where, **values)
    for name, value in values.items():
        if value <= 0.0:
            raise PlatoonControlError(f"{where}.{name} must be > 0, got {value!r}")


def _non_negative(where: str, **values: float) -> None:
    _finite(where, **values)
    for name, value in values.items():
        if value < 0.0:
            raise PlatoonControlError(f"{where}.{name} must be >= 0, got {value!r}")


# --------------------------------------------------------------------------- gap policy
@dataclass(frozen=True, slots=True)
class GapPolicy:
    """The constant time-gap spacing policy: desired bumper-to-bumper gap to the vehicle
    ``n`` gaps ahead is ``n * (standstill_m + time_gap_s * v)``.

    A time gap (not a constant distance) is what makes the string stable with a
    predecessor-following law, and keeps the gap a radar can defend at speed.
    """

    time_gap_s: float = 0.6
    standstill_m: float = 2.0

    def __post_init__(self) -> None:
        _positive("gap_policy", time_gap_s=self.time_gap_s)
        _non_negative("gap_policy", standstill_m=self.standstill_m)

    def desired_gap_m(self, speed_mps: float, gaps: int = 1) -> float:
        """The desired gap [m] at own speed ``speed_mps`` to the vehicle ``gaps`` ahead."""
        _finite("gap_policy.desired_gap_m", speed_mps=speed_mps)
        if isinstance(gaps, bool) or not isinstance(gaps, int) or gaps < 1:
            raise PlatoonControlError(f"gap_policy.desired_gap_m: gaps must be an integer >= 1, got {gaps!r}")
        return gaps * (self.standstill_m + self.time_gap_s * max(speed_mps, 0.0))

    def spacing_error_m(self, gap_m: float, speed_mps: float, gaps: int = 1) -> float:
        """Actual minus desired gap [m]: positive when the host is too far back."""
        _finite("gap_policy.spacing_error_m", gap_m=gap_m)
        return gap_m - self.desired_gap_m(speed_mps, gaps)


# -------------------------------------------------------------------------- leader choice
class LeaderMode(enum.Enum):
    """Which platoon member a follower tracks (CARMA v2's leader selection)."""

    LF = "LF"  # the platoon leader
    PF = "PF"  # the predecessor
    APF = "APF"  # adaptive: the predecessor or the leader, by the gaps ahead


@dataclass(frozen=True, slots=True)
class MemberView:
    """One platoon member ahead of the host, as the platoon's STATUS / INFO data give it.

    ``downtrack_m`` is the front bumper's downtrack distance, ``length_m`` the body length.
    """

    vehicle_id: str
    downtrack_m: float
    speed_mps: float
    length_m: float

    def __post_init__(self) -> None:
        _finite(f"member {self.vehicle_id!r}", downtrack_m=self.downtrack_m, speed_mps=self.speed_mps)
        _positive(f"member {self.vehicle_id!r}", length_m=self.length_m)


def gap_to_member_m(host_downtrack_m: float, ahead: Sequence[MemberView], index: int) -> float:
    """The gap [m] from the host's front bumper to the rear of ``ahead[index]``, minus the
    bodies of the members in between: the ``gap_m`` for :class:`CaccInputs` with
    ``gaps = len(ahead) - index``."""
    if not 0 <= index < len(ahead):
        raise PlatoonControlError(f"gap_to_member_m: index {index} outside the {len(ahead)} members ahead")
    _finite("gap_to_member_m", host_downtrack_m=host_downtrack_m)
    bodies = sum(m.length_m for m in ahead[index:])
    return ahead[index].downtrack_m - host_downtrack_m - bodies


class LeaderSelector:
    """Chooses the member a follower tracks; small, pure, with the APF hysteresis state.

    ``select`` takes the members ahead of the host in platoon order (``ahead[0]`` is the
    platoon leader, ``ahead[-1]`` the predecessor) and returns the index of the one to
    follow.

    APF (REFERENCE "Platooning in CARMA v2"): when the gap to the predecessor is under
    ``min_gap_m`` the host follows the predecessor (nothing else is safe that close).
    Otherwise, the time headway of every pair ahead (and of the host's own pair) is
    ``gap / rear speed``.  While following the leader, a headway under
    ``headway_lower_s`` makes the host follow the rear vehicle of the violating pair
    closest to it (its own pair: the predecessor), because that vehicle is about to brake
    harder than the leader did.  It goes back to the leader only when every headway ahead
    is at least ``headway_upper_s``: the band between the bounds is the hysteresis that
    keeps the choice from chattering.
    """

    def __init__(self, mode: LeaderMode = LeaderMode.APF, *, min_gap_m: float = 10.0,
                 headway_lower_s: float = 0.4, headway_upper_s: float = 0.7,
                 min_speed_mps: float = 0.5) -> None:
        if not isinstance(mode, LeaderMode):
            raise PlatoonControlError(f"leader_selector.mode must be a LeaderMode, got {mode!r}")
        _positive("leader_selector", min_gap_m=min_gap_m, headway_lower_s=headway_lower_s,
                  headway_upper_s=headway_upper_s, min_speed_mps=min_speed_mps)
        if headway_upper_s <= headway_lower_s:
            raise PlatoonControlError(
                f"leader_selector.headway_upper_s ({headway_upper_s}) must exceed headway_lower_s ({headway_lower_s})")
        self.mode = mode
        self.min_gap_m = float(min_gap_m)
        self.headway_lower_s = float(headway_lower_s)
        self.headway_upper_s = float(headway_upper_s)
        self.min_speed_mps = float(min_speed_mps)  # headways below this speed are not judged
        self._following_id: str | None = None  # APF: the member followed instead of the leader

    @property
    def following_id(self) -> str | None:
        """APF: the id of the member followed instead of the leader (None: the leader)."""
        return self._following_id

    def reset(self) -> None:
        """Forget the APF state (the host joined another platoon or became its leader)."""
        self._following_id = None

    def headways_s(self, host_downtrack_m: float, host_speed_mps: float,
                   ahead: Sequence[MemberView]) -> list[float]:
        """Time headways [s] of the pairs ahead, front to back: entry ``j - 1`` is the pair
        (``ahead[j-1]``, ``ahead[j]``), the last one the host's own pair.  Pairs whose rear
        vehicle is slower than ``min_speed_mps`` get ``inf`` (no headway to judge)."""
        rears = [(m.downtrack_m, m.speed_mps) for m in ahead[1:]] + [(host_downtrack_m, host_speed_mps)]
        out = []
        for front, (rear_dtd, rear_v) in zip(ahead, rears):
            gap = front.downtrack_m - front.length_m - rear_dtd
            out.append(gap / rear_v if rear_v >= self.min_speed_mps else math.inf)
        return out

    def select(self, host_downtrack_m: float, host_speed_mps: float, ahead: Sequence[MemberView]) -> int:
        """The index in ``ahead`` of the member to follow this cycle."""
        if not ahead:
            raise PlatoonControlError("leader_selector.select: no members ahead (the host leads)")
        _finite("leader_selector.select", host_downtrack_m=host_downtrack_m, host_speed_mps=host_speed_mps)
        last = len(ahead) - 1
        if self.mode is LeaderMode.LF:
            return 0
        if self.mode is LeaderMode.PF:
            return last
        ids = [m.vehicle_id for m in ahead]
        if self._following_id is not None and self._following_id not in ids:
            self._following_id = None  # the member we followed left: judge afresh
        gap_pred = ahead[-1].downtrack_m - ahead[-1].length_m - host_downtrack_m
        if gap_pred < self.min_gap_m:
            self._following_id = ahead[-1].vehicle_id if last > 0 else None
            return last
        heads = self.headways_s(host_downtrack_m, host_speed_mps, ahead)
        violations = [j for j, t in enumerate(heads, start=1) if t < self.headway_lower_s]
        if violations:
            # the rear vehicle of the violating pair closest to the host; the host's own pair -> predecessor
            closest = min(violations[-1], last)
            current = ids.index(self._following_id) if self._following_id is not None else 0
            index = max(closest, current)
        elif self._following_id is not None and all(t >= self.headway_upper_s for t in heads):
            index = 0  # every gap ahead has recovered past the upper bound
        else:
            index = ids.index(self._following_id) if self._following_id is not None else 0
        self._following_id = ids[index] if index > 0 else None
        return index


# ------------------------------------------------------------------------------ the law
@dataclass(frozen=True, slots=True)
class CaccParams:
    """Parameters of :class:`CaccLaw` (the defaults are the ones analysed in
    docs/PLATOONING.md).

    ``kp_per_s2`` / ``kd_per_s``: feedback on the spacing error and its rate (Ploeg's 0.2 /
    0.7); ``ff_lead_s`` / ``ff_lag_s``: the lead filter on the sent acceleration
    (``ff_lead_s == ff_lag_s``: Ploeg's plain feed-forward); ``max_accel_mps2`` /
    ``max_decel_mps2``: limits of the desired acceleration and of the command;
    ``speed_window_mps``: the commanded speed stays within this of the followed
    vehicle's (commanded) speed; ``max_data_age_s``: older platoon data are stale (seven
    100 ms STATUS periods: losses in a row must not drop the feed-forward, see
    docs/PLATOONING.md section 4); ``predict_after_s``: data older than this (a STATUS
    lost) are bridged by a prediction of the followed vehicle's acceleration from the
    data of the vehicle it follows itself (:func:`predicted_accel_mps2`);
    ``speed_gain_per_s``: the controller's speed-loop gain the law converts its
    acceleration with (the vehicle's ``speed_gain_per_s``).
    """

    kp_per_s2: float = 0.2
    kd_per_s: float = 0.7
    ff_lead_s: float = 0.4
    ff_lag_s: float = 0.2
    max_accel_mps2: float = 2.5
    max_decel_mps2: float = 2.5
    speed_window_mps: float = 10.0
    max_data_age_s: float = 0.7
    predict_after_s: float = 0.15
    speed_gain_per_s: float = 1.0

    def __post_init__(self) -> None:
        _positive("cacc", kp_per_s2=self.kp_per_s2, kd_per_s=self.kd_per_s, ff_lag_s=self.ff_lag_s,
                  max_accel_mps2=self.max_accel_mps2, max_decel_mps2=self.max_decel_mps2,
                  speed_window_mps=self.speed_window_mps, max_data_age_s=self.max_data_age_s,
                  speed_gain_per_s=self.speed_gain_per_s)
        _non_negative("cacc", ff_lead_s=self.ff_lead_s, predict_after_s=self.predict_after_s)


@dataclass(frozen=True, slots=True)
class PredecessorData:
    """The followed vehicle's latest platoon data (STATUS over V2X).

    ``accel_mps2`` is its *sent* (commanded) acceleration, ``cmd_speed_mps`` its commanded
    speed (None: use ``speed_mps``), ``stamp_s`` when it was measured, on the same clock
    as :attr:`CaccInputs.time_s`.
    """

    speed_mps: float
    accel_mps2: float
    stamp_s: float
    cmd_speed_mps: float | None = None

    def __post_init__(self) -> None:
        _finite("predecessor", speed_mps=self.speed_mps, accel_mps2=self.accel_mps2, stamp_s=self.stamp_s)
        if self.cmd_speed_mps is not None:
            _finite("predecessor", cmd_speed_mps=self.cmd_speed_mps)


@dataclass(frozen=True, slots=True)
class CaccInputs:
    """One cycle's inputs: own speed and acceleration, the gap to the followed vehicle
    (radar, or V2X downtrack; bodies in between already removed, see
    :func:`gap_to_member_m`), how many gaps ahead it is, the radar range rate if there is
    one, the followed vehicle's platoon data (None: none received) and those of the
    vehicle ahead of it (``upstream``)."""

    time_s: float
    speed_mps: float
    accel_mps2: float
    gap_m: float
    predecessor: PredecessorData | None
    gap_rate_mps: float | None = None
    gaps: int = 1
    #: The platoon data of the vehicle the followed one follows itself (None: none, or the
    #: followed vehicle is the leader); used only to bridge lost STATUS messages.
    upstream: PredecessorData | None = None

    def __post_init__(self) -> None:
        _finite("cacc_inputs", time_s=self.time_s, speed_mps=self.speed_mps,
                accel_mps2=self.accel_mps2, gap_m=self.gap_m)
        if self.gap_rate_mps is not None:
            _finite("cacc_inputs", gap_rate_mps=self.gap_rate_mps)
        if isinstance(self.gaps, bool) or not isinstance(self.gaps, int) or self.gaps < 1:
            raise PlatoonControlError(f"cacc_inputs.gaps must be an integer >= 1, got {self.gaps!r}")


@dataclass(frozen=True, slots=True)
class CaccOutput:
    """One cycle's output.

    ``speed_mps`` with ``max_accel_mps2`` / ``max_decel_mps2`` is the command for the
    speed loop (a ``LongitudinalCommand``); ``accel_mps2`` is the desired acceleration
    (what the host sends as its own STATUS acceleration); ``stale`` says the followed
    vehicle's data were missing or older than ``max_data_age_s``: the command then has no
    feed-forward (radar-only, string unstable at a platoon gap) and the plug-in must fall
    back to ACC and open the gap.  ``limited`` says a limit cut the command.
    """

    speed_mps: float
    max_accel_mps2: float
    max_decel_mps2: float
    accel_mps2: float
    spacing_error_m: float
    stale: bool
    data_age_s: float | None
    limited: bool


class CaccLaw:
    """The follower's CACC law (module docstring), one instance per follower.

    State: the filtered desired acceleration ``u`` and the feed-forward filter; both
    advance by the time between calls of :meth:`step` (the caller's clock).
    """

    def __init__(self, policy: GapPolicy | None = None, params: CaccParams | None = None) -> None:
        self.policy = policy if policy is not None else GapPolicy()
        self.params = params if params is not None else CaccParams()
        if not isinstance(self.policy, GapPolicy):
            raise PlatoonControlError(f"cacc.policy must be a GapPolicy, got {type(self.policy).__name__}")
        if not isinstance(self.params, CaccParams):
            raise PlatoonControlError(f"cacc.params must be CaccParams, got {type(self.params).__name__}")
        self.reset()

    def reset(self) -> None:
        """Start afresh (the next step initialises ``u`` from the own acceleration)."""
        self._time_s: float | None = None
        self._u_mps2 = 0.0
        self._ff_state_mps2: float | None = None  # low-pass part of F; None: not running
        self._last_gap_m: float | None = None

    def _feedforward(self, u_p: float, dt: float) -> float:
        """F(s) = (1 + T_lead s)/(1 + T_lag s) = T_lead/T_lag + (1 - T_lead/T_lag)/(1 + T_lag s),
        discretised exactly for an input held over the step."""
        p = self.params
        if self._ff_state_mps2 is None:
            self._ff_state_mps2 = u_p
        else:
            self._ff_state_mps2 = u_p + (self._ff_state_mps2 - u_p) * math.exp(-dt / p.ff_lag_s)
        ratio = p.ff_lead_s / p.ff_lag_s
        return ratio * u_p + (1.0 - ratio) * self._ff_state_mps2

    def step(self, inputs: CaccInputs) -> CaccOutput:
        """Advance the law to ``inputs.time_s`` and return the command for this cycle."""
        if not isinstance(inputs, CaccInputs):
            raise PlatoonControlError(f"cacc.step: inputs must be CaccInputs, got {type(inputs).__name__}")
        p, pol = self.params, self.policy
        first = self._time_s is None
        if not first and inputs.time_s <= self._time_s:
            raise PlatoonControlError(
                f"cacc.step: time must advance (got {inputs.time_s} after {self._time_s})")
        dt = 0.0 if first else inputs.time_s - self._time_s
        pred = inputs.predecessor
        age = None if pred is None else inputs.time_s - pred.stamp_s
        # a stamp from the future (beyond clock jitter) is as untrustworthy as an old one
        stale = pred is None or age > p.max_data_age_s + 1e-9 or age < -FUTURE_STAMP_TOLERANCE_S
        n = inputs.gaps
        v = inputs.speed_mps
        e = pol.spacing_error_m(inputs.gap_m, v, n)
        # gap rate: radar, else the fresh V2X speed, else the gap's own difference
        if inputs.gap_rate_mps is not None:
            gap_rate = inputs.gap_rate_mps
        elif not stale:
            gap_rate = pred.speed_mps - v
        elif self._last_gap_m is not None and dt > 0.0:
            gap_rate = (inputs.gap_m - self._last_gap_m) / dt
        else:
            gap_rate = 0.0
        e_rate = gap_rate - n * pol.time_gap_s * inputs.accel_mps2
        if stale:
            self._ff_state_mps2 = None  # never run the filter on old data
            u_ff = 0.0
        else:
            u_p = pred.accel_mps2
            up = inputs.upstream
            if age > p.predict_after_s + 1e-9 and up is not None and up.stamp_s > pred.stamp_s \
                    and inputs.time_s - up.stamp_s <= p.max_data_age_s + 1e-9:
                u_p = predicted_accel_mps2(pred.accel_mps2, age, up.accel_mps2, pol.time_gap_s)
            u_ff = self._feedforward(u_p, dt)
        target = p.kp_per_s2 * e + p.kd_per_s * e_rate + u_ff
        if first:
            self._u_mps2 = inputs.accel_mps2
        self._u_mps2 = target + (self._u_mps2 - target) * math.exp(-dt / (n * pol.time_gap_s))
        u = min(max(self._u_mps2, -p.max_decel_mps2), p.max_accel_mps2)
        limited = u != self._u_mps2
        self._u_mps2 = u  # no wind-up past the limits
        v_cmd = v + u / p.speed_gain_per_s
        if not stale:
            ref = pred.cmd_speed_mps if pred.cmd_speed_mps is not None else pred.speed_mps
        else:
            ref = v + gap_rate  # the followed vehicle's speed as the radar sees it
        lo, hi = max(ref - p.speed_window_mps, 0.0), max(ref + p.speed_window_mps, 0.0)
        v_clipped = min(max(v_cmd, lo), hi)
        decel_limit = p.max_decel_mps2
        if v_clipped != v_cmd:
            # the window (or standstill) cut the command: what the speed loop will do is the
            # acceleration to send and to keep as the filter state
            limited = True
            if v_clipped <= 0.0 < v and u < 0.0:
                # a stop: the speed loop brakes at the command's deceleration limit until the
                # vehicle stands (speed_loop_accel_mps2), so the limit carries the law's braking
                decel_limit = -u
            else:
                u = speed_loop_accel_mps2(v_clipped, v, p.max_accel_mps2, p.max_decel_mps2, p.speed_gain_per_s)
            self._u_mps2 = u
        self._time_s = inputs.time_s
        self._last_gap_m = inputs.gap_m
        return CaccOutput(speed_mps=v_clipped, max_accel_mps2=p.max_accel_mps2,
                          max_decel_mps2=decel_limit, accel_mps2=u, spacing_error_m=e,
                          stale=stale, data_age_s=age, limited=limited)


def predicted_accel_mps2(last_accel_mps2: float, age_s: float, upstream_accel_mps2: float,
                         time_gap_s: float) -> float:
    """The followed vehicle's acceleration ``age_s`` after its last STATUS, predicted from
    the fresh acceleration of the vehicle it follows itself.

    A member running this law moves its desired acceleration toward its own feed-forward
    with the time constant of the platoon's time gap (``h du/dt = -u + ... + u_up``); near
    steady state the feedback terms are small, so its acceleration relaxes from the last
    value it sent toward the one its predecessor sends::

        u(age) = u_up + (u_last - u_up) exp(-age / h)

    This bridges lost messages during a disturbance (a held value would be a step late);
    it never replaces data for longer than ``max_data_age_s``.
    """
    return upstream_accel_mps2 + (last_accel_mps2 - upstream_accel_mps2) * math.exp(-max(age_s, 0.0) / time_gap_s)


# ---------------------------------------------------------------- string-stability analysis
def string_transfer(omega_rps: np.ndarray, *, time_gap_s: float, actuator_lag_s: float,
                    comm_delay_s: float, actuation_delay_s: float = 0.05,
                    params: CaccParams | None = None, feedforward: bool = True) -> np.ndarray:
    """Gamma(j omega): predecessor -> follower of the linearised loop (PF, one gap).

    Plant ``G(s) = exp(-s theta) / (s^2 (tau s + 1))`` from the desired acceleration to
    position (``theta`` = ``actuation_delay_s``: half the 10 Hz command period plus the
    pipeline to the actuator; the speed loop is exact when ``v_cmd = v + u/k_v``);
    ``K = kp + kd s``; ``H = 1 + h s``; feed-forward ``F exp(-s D)``.  From
    ``H u_i = K (q_{i-1} - H q_i) + F e^{-sD} u_{i-1}`` and ``q = G u``::

        Gamma = (K G + F e^{-sD}) / (H (1 + K G))

    the same ratio for positions, speeds, accelerations and spacing errors.
    ``feedforward=False`` is the radar-only (stale data) law: ``Gamma = K G / (H (1 + K G))``.
    """
    p = params if params is not None else CaccParams()
    _positive("string_transfer", time_gap_s=time_gap_s)
    _non_negative("string_transfer", actuator_lag_s=actuator_lag_s, comm_delay_s=comm_delay_s,
                  actuation_delay_s=actuation_delay_s)
    s = 1j * np.asarray(omega_rps, dtype=float)
    g = np.exp(-s * actuation_delay_s) / (s ** 2 * (actuator_lag_s * s + 1.0))
    k = p.kp_per_s2 + p.kd_per_s * s
    h = 1.0 + time_gap_s * s
    ff = (1.0 + p.ff_lead_s * s) / (1.0 + p.ff_lag_s * s) * np.exp(-s * comm_delay_s) if feedforward else 0.0
    return (k * g + ff) / (h * (1.0 + k * g))


_OMEGA_RPS = np.logspace(-3.0, 2.0, 6000)


def peak_string_gain(*, time_gap_s: float, actuator_lag_s: float, comm_delay_s: float,
                     actuation_delay_s: float = 0.05, params: CaccParams | None = None,
                     feedforward: bool = True) -> float:
    """max over omega (1e-3..1e2 rad/s, log grid) of |Gamma(j omega)|; <= 1 is string
    stable (|Gamma(0)| = 1 for the time-gap policy, so the figure is never below 1)."""
    return float(np.abs(string_transfer(_OMEGA_RPS, time_gap_s=time_gap_s, actuator_lag_s=actuator_lag_s,
                                        comm_delay_s=comm_delay_s, actuation_delay_s=actuation_delay_s,
                                        params=params, feedforward=feedforward)).max())


def closed_loop_poles(*, actuator_lag_s: float, actuation_delay_s: float = 0.05,
                      params: CaccParams | None = None) -> np.ndarray:
    """Poles of ``1 + K G = 0`` (the follower's own loop; the delay by its (1,1) Pade
    approximant): all in the left half-plane is needed before |Gamma| means anything."""
    p = params if params is not None else CaccParams()
    a = actuation_delay_s / 2.0
    num = np.polymul([-a, 1.0], [p.kd_per_s, p.kp_per_s2])
    den = np.polymul([a, 1.0], [actuator_lag_s, 1.0, 0.0, 0.0])
    return np.roots(np.polyadd(den, num))


def smallest_stable_time_gap_s(*, actuator_lag_s: float, comm_delays_s: Sequence[float],
                               actuation_delay_s: float = 0.05, params: CaccParams | None = None,
                               step_s: float = 0.05, max_gap_s: float = 5.0,
                               feedforward: bool = True) -> float | None:
    """The smallest time gap on a ``step_s`` grid whose peak |Gamma| is <= 1 (+1e-6) for
    every delay in ``comm_delays_s``; None if none up to ``max_gap_s``."""
    _positive("smallest_stable_time_gap_s", step_s=step_s, max_gap_s=max_gap_s)
    h = step_s
    while h <= max_gap_s + 1e-9:
        if all(peak_string_gain(time_gap_s=h, actuator_lag_s=actuator_lag_s, comm_delay_s=d,
                                actuation_delay_s=actuation_delay_s, params=params,
                                feedforward=feedforward) <= 1.0 + 1e-6 for d in comm_delays_s):
            return round(h, 6)
        h += step_s
    return None
