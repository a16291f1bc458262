"""The host filter: one extended Kalman filter for where the host is and how it moves.

State, in the map frame (ENU at the map origin) with a compass heading::

    0 east_m     1 north_m     2 speed_mps (true forward speed)    3 accel_mps2
    4 wheel_scale (CAN wheel speed reads (1 + wheel_scale) x the true speed)
    5 heading_rad (clockwise from north)    6 heading_rate_rps (clockwise)

Prediction is dead reckoning: the host moves ``v dt + a dt^2 / 2`` along the heading at
the middle of the step (steps of at most ``MAX_PREDICT_STEP_S``); speed and acceleration
follow a white-jerk model; the heading rate is a first-order Gauss-Markov process
(white heading acceleration, decaying with ``heading_rate_tau_s``: vehicles do not turn
for ever, so a coast through a GNSS outage does not extrapolate a turn); the wheel scale
is a slow random walk, and a small white velocity noise on east and north stands for
what the model leaves out (slip, curvature).  The speed, acceleration and heading
uncertainties therefore enter the position covariance through the state transition,
not as guesses.  There is no yaw-rate input (CanVehicleData carries none), so across
track a coast relies on the last heading and rate: the covariance says how far.

Measurements:

* CAN wheel speed ``(1 + wheel_scale) * speed`` (linearised), CAN acceleration and CAN
  yaw rate (``heading_rate = -yaw_rate``: the state's rate is clockwise);
* GNSS ground speed ``speed`` (unbiased), heading (wrapped residual) and position
  ``[east, north]`` with the fix's covariance.  Because GNSS speed is unbiased, the
  wheel scale is observable whenever the host moves, so a tyre-size error does not bias
  speed or the position along track.

GNSS position errors are taken as white, with the covariance the receiver reports.  A
receiver whose errors are correlated in time (multipath, atmosphere, a drifting bias)
and that reports them as white makes the filter average what does not average out: its
covariance is then optimistic (no bias states are estimated).

A position fix whose normalised innovation squared exceeds ``position_gate_nis``
(chi-square, 2 degrees of freedom) is rejected as an outlier; while no fix is accepted
the filter coasts on CAN and heading, and its covariance grows.  A fix that fails the
gate when none has been accepted for ``position_reset_after_s`` re-initialises the
position at the fix (a jump after a long dropout, or a filter that lost the vehicle).

Readings may arrive out of order (a GNSS fix is stamped with its measurement epoch and
arrives after later CAN frames): the filter keeps the readings of the last
``max_lateness_s`` with the state after each, and a late reading is inserted at its time
and the later ones re-applied, so the result does not depend on arrival order.  The same
history answers :meth:`HostFilter.state_at` for a time in the recent past (where a radar
scan is placed).  Readings older than that window are dropped.

The class is pure: time is the readings' stamps and the times asked for.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from carma.environment.sensor_fusion import kalman
from carma.environment.sensor_fusion.errors import FusionInputError
from carma.environment.sensor_fusion.host_observations import (
    OBSERVATION_TYPES,
    AccelObservation,
    HeadingObservation,
    HostEstimatorConfig,
    Observation,
    PositionObservation,
    SpeedObservation,
    WheelSpeedObservation,
    YawRateObservation,
)

__all__ = [
    "EAST",
    "NORTH",
    "SPEED",
    "ACCEL",
    "SCALE",
    "HEADING",
    "RATE",
    "STATE_NAMES",
    "MAX_PREDICT_STEP_S",
    "HostEstimatorConfig",
    "WheelSpeedObservation",
    "SpeedObservation",
    "AccelObservation",
    "HeadingObservation",
    "YawRateObservation",
    "PositionObservation",
    "Observation",
    "FilterState",
    "HostFilter",
]

EAST, NORTH, SPEED, ACCEL, SCALE, HEADING, RATE = range(7)   # state indices
STATE_NAMES = ("east_m", "north_m", "speed_mps", "accel_mps2", "wheel_scale", "heading_rad",
               "heading_rate_rps")
_DIM = 7
_EYE = np.eye(_DIM)
_EYE.setflags(write=False)
MAX_PREDICT_STEP_S = 0.1     # longer predictions are taken in steps of at most this
_TWO_PI = 2.0 * math.pi
_POSITION = np.array([EAST, NORTH])
_SPEED_BLOCK = np.array([SPEED, ACCEL])
_HEADING_BLOCK = np.array([HEADING, RATE])


# ------------------------------------------------------------------ state
@dataclass(slots=True)
class FilterState:
    """Everything the filter knows at ``time_s``; copied into the replay history.

    Blocks (position, speed, heading) start uninitialised and are set by their first
    measurement.  ``last_fix_s`` is the stamp of the last accepted (or re-initialising)
    fix; the counters count what happened to position fixes.
    """

    x: np.ndarray
    p: np.ndarray
    time_s: float | None = None
    position_init: bool = False
    speed_init: bool = False
    heading_init: bool = False
    up_m: float = 0.0
    up_variance: float = math.inf
    last_fix_s: float | None = None
    last_speed_s: float | None = None
    last_heading_s: float | None = None
    fixes_accepted: int = 0
    fixes_rejected: int = 0
    position_resets: int = 0
    last_nis: float | None = None

    def copy(self) -> FilterState:
        return FilterState(
            x=self.x.copy(), p=self.p.copy(), time_s=self.time_s,
            position_init=self.position_init, speed_init=self.speed_init,
            heading_init=self.heading_init, up_m=self.up_m, up_variance=self.up_variance,
            last_fix_s=self.last_fix_s, last_speed_s=self.last_speed_s,
            last_heading_s=self.last_heading_s, fixes_accepted=self.fixes_accepted,
            fixes_rejected=self.fixes_rejected, position_resets=self.position_resets,
            last_nis=self.last_nis,
        )

    @property
    def heading_deg(self) -> float:
        return math.degrees(float(self.x[HEADING])) % 360.0

    def horizontal_std_m(self) -> float:
        """The largest 1-sigma axis of the horizontal position covariance (m)."""
        if not self.position_init:
            return math.inf
        # the larger eigenvalue of the symmetric 2x2 block, in closed form
        (a, b), (_, d) = self.p[:2, :2].tolist()
        largest = 0.5 * (a + d) + math.hypot(0.5 * (a - d), b)
        return math.sqrt(max(0.0, largest))

    def lateral_std_m(self) -> float:
        """The 1-sigma of the position across the heading (m); the largest axis without one."""
        if not self.position_init:
            return math.inf
        if not self.heading_init:
            return self.horizontal_std_m()
        h = float(self.x[HEADING])
        c, s = math.cos(h), -math.sin(h)              # across = (cos h, -sin h)
        (a, b), (b2, d) = self.p[:2, :2].tolist()
        return math.sqrt(max(0.0, c * c * a + c * s * (b + b2) + s * s * d))


@dataclass(slots=True)
class _Entry:
    stamp_s: float
    observations: tuple[Observation, ...]
    after: FilterState


def _wrap_pi(angle: float) -> float:
    return (angle + math.pi) % _TWO_PI - math.pi


def _gauss_markov(dt: float, tau_s: float, psd: float
                  ) -> tuple[float, float, float, float, float]:
    """Exact discretisation of heading ``h`` and a first-order Gauss-Markov rate ``r``
    (``dr = -r / tau dt + dW``, ``dW`` of spectral density ``psd``) over ``dt``.

    Returns ``(decay, turn_per_rate, q_hh, q_hr, q_rr)``: ``r`` decays by ``decay``,
    ``h`` grows by ``turn_per_rate * r``, and the noise covariance of ``[h, r]``.
    Negative ``dt`` retrodicts the means; the noise always grows with ``|dt|``.
    """
    beta = 1.0 / tau_s
    decay = math.exp(-beta * dt)
    turn_per_rate = -math.expm1(-beta * dt) * tau_s
    ad = abs(dt)
    x = beta * ad
    if x < 1e-3:                                     # series: cancellation otherwise
        q_hh, q_hr, q_rr = psd * ad ** 3 / 3.0, psd * ad ** 2 / 2.0, psd * ad
    else:
        one_minus = -math.expm1(-x)                  # 1 - e^{-beta |dt|}
        one_minus_sq = -math.expm1(-2.0 * x)         # 1 - e^{-2 beta |dt|}
        q_rr = psd * one_minus_sq / (2.0 * beta)
        q_hr = psd * one_minus ** 2 / (2.0 * beta ** 2)
        q_hh = psd / beta ** 2 * (ad - 2.0 * one_minus / beta + one_minus_sq / (2.0 * beta))
    return decay, turn_per_rate, q_hh, q_hr, q_rr


@dataclass(slots=True)
class _Noise:
    """Process-noise densities in state units (radians)."""

    jerk: float
    heading: float
    heading_tau_s: float
    position: float
    scale: float


class HostFilter:
    """The host filter; see the module docstring.

    ``ingest(stamp_s, observations)`` fuses one reading (all its observations share the
    stamp) and returns ``False`` when it is too late to use; ``state_at(t_s)`` is the
    state predicted (or, within the history, retrodicted) to ``t_s``.
    """

    def __init__(self, config: HostEstimatorConfig | None = None) -> None:
        self.config = config if config is not None else HostEstimatorConfig()
        cfg = self.config
        self._noise = _Noise(
            jerk=cfg.jerk_psd_m2ps5,
            heading=math.radians(1.0) ** 2 * cfg.heading_rate_psd_deg2ps3,
            heading_tau_s=cfg.heading_rate_tau_s,
            position=cfg.position_psd_m2ps,
            scale=cfg.wheel_scale_psd_1ps if cfg.wheel_scale_initial_std > 0.0 else 0.0,
        )
        x = np.zeros(_DIM)
        x[SCALE] = cfg.wheel_scale_initial
        p = np.zeros((_DIM, _DIM))
        p[SCALE, SCALE] = cfg.wheel_scale_initial_std ** 2
        self._base = FilterState(x=x, p=p)     # the state before the oldest history entry
        self._state = self._base.copy()
        self._history: list[_Entry] = []
        self._stamps: list[float] = []
        self._ahead: FilterState | None = None   # the last prediction past the latest reading
        self.replays = 0

    @property
    def state(self) -> FilterState:
        """The state at the latest reading (do not modify)."""
        return self._state

    # ------------------------------------------------------------- ingestion
    def ingest(self, stamp_s: float, observations: Sequence[Observation]) -> bool:
        """Fuse the observations of one reading taken at ``stamp_s``.

        Returns ``False`` (and changes nothing) when the reading is older than the
        latest by more than ``max_lateness_s``.
        """
        if not (isinstance(stamp_s, (int, float)) and math.isfinite(stamp_s)):
            raise FusionInputError(
                f"HostFilter.ingest: stamp must be a finite time, got {stamp_s!r}")
        obs = tuple(observations)
        for item in obs:
            if not isinstance(item, OBSERVATION_TYPES):
                raise TypeError(f"HostFilter: unknown observation {type(item).__name__}")
        self._ahead = None
        latest = self._state.time_s
        if latest is not None and latest - stamp_s > self.config.max_lateness_s:
            return False
        if latest is None or stamp_s >= latest:
            state = self._state.copy()
            self._apply(state, stamp_s, obs)
            self._history.append(_Entry(stamp_s, obs, state))
            self._stamps.append(stamp_s)
            self._state = state
        else:
            self._insert(stamp_s, obs)
        self._prune()
        return True

    def _insert(self, stamp_s: float, obs: tuple[Observation, ...]) -> None:
        """Insert a late reading at its time and re-apply the readings after it."""
        self.replays += 1
        index = bisect.bisect_right(self._stamps, stamp_s)
        state = (self._history[index - 1].after if index > 0 else self._base).copy()
        self._apply(state, stamp_s, obs)
        self._history.insert(index, _Entry(stamp_s, obs, state))
        self._stamps.insert(index, stamp_s)
        for entry in self._history[index + 1:]:
            state = state.copy()
            self._apply(state, entry.stamp_s, entry.observations)
            entry.after = state
        self._state = state

    def _prune(self) -> None:
        latest = self._state.time_s
        if latest is None:
            return
        # readings older than the horizon can no longer be preceded by a late one: the
        # state after the newest of them becomes the base
        drop = bisect.bisect_left(self._stamps, latest - self.config.max_lateness_s)
        if drop:
            self._base = self._history[drop - 1].after
            del self._history[:drop]
            del self._stamps[:drop]

    def _apply(self, state: FilterState, stamp_s: float, obs: tuple[Observation, ...]) -> None:
        self._predict(state, stamp_s)
        for item in obs:
            if isinstance(item, WheelSpeedObservation):
                self._wheel_speed(state, stamp_s, item)
            elif isinstance(item, SpeedObservation):
                self._speed(state, stamp_s, item)
            elif isinstance(item, AccelObservation):
                self._accel(state, item)
            elif isinstance(item, HeadingObservation):
                self._heading(state, stamp_s, item)
            elif isinstance(item, YawRateObservation):
                self._yaw_rate(state, item)
            else:
                self._position(state, stamp_s, item)

    # ------------------------------------------------------------- output
    def state_at(self, t_s: float) -> FilterState:
        """A copy of the state predicted to ``t_s``.

        For a time before the latest reading but inside the history, the prediction
        starts from the state after the last reading not later than ``t_s``.
        """
        latest = self._state.time_s
        if latest is None or t_s >= latest:
            # predictions past the latest reading continue from the previous one, so a
            # long outage costs one step per query, not one per 0.1 s since the reading
            ahead = self._ahead
            start = ahead if ahead is not None and ahead.time_s <= t_s else self._state
        else:
            index = bisect.bisect_right(self._stamps, t_s)
            start = self._history[index - 1].after if index > 0 else self._base
        state = start.copy()
        if state.time_s is not None:
            self._predict(state, t_s)
            if latest is not None and t_s >= latest:
                self._ahead = state.copy()
        return state

    # ------------------------------------------------------------- prediction
    def _predict(self, s: FilterState, t_s: float) -> None:
        if s.time_s is None:
            s.time_s = t_s
            return
        total = t_s - s.time_s
        steps = max(1, math.ceil(abs(total) / MAX_PREDICT_STEP_S - 1e-9))
        for k in range(1, steps + 1):
            self._step(s, s.time_s + (t_s - s.time_s) / (steps - k + 1))
        s.time_s = t_s

    def _step(self, s: FilterState, t_s: float) -> None:
        dt = t_s - s.time_s
        s.time_s = t_s
        if dt == 0.0:
            return
        x, noise = s.x, self._noise
        v, a, h, r = x[SPEED].item(), x[ACCEL].item(), x[HEADING].item(), x[RATE].item()
        ad = abs(dt)
        # F and Q as rows of floats, made arrays once (element writes into arrays cost more)
        f = [[1.0 if i == j else 0.0 for j in range(_DIM)] for i in range(_DIM)]
        q = [[0.0] * _DIM for _ in range(_DIM)]
        d = v * dt + 0.5 * a * dt * dt
        if s.speed_init:
            f[SPEED][ACCEL] = dt
            x[SPEED] = v + a * dt
            qj = noise.jerk
            q[SPEED][SPEED] = qj * ad ** 3 / 3.0
            q[SPEED][ACCEL] = q[ACCEL][SPEED] = qj * ad ** 2 / 2.0
            q[ACCEL][ACCEL] = qj * ad
        turn = 0.0                       # heading change over the step
        turn_per_rate = 0.0
        if s.heading_init:
            decay, turn_per_rate, q_hh, q_hr, q_rr = _gauss_markov(
                dt, noise.heading_tau_s, noise.heading)
            f[HEADING][RATE] = turn_per_rate
            f[RATE][RATE] = decay
            turn = r * turn_per_rate
            x[HEADING] = (h + turn) % _TWO_PI
            x[RATE] = r * decay
            q[HEADING][HEADING], q[RATE][RATE] = q_hh, q_rr
            q[HEADING][RATE] = q[RATE][HEADING] = q_hr
        q[SCALE][SCALE] = noise.scale * ad
        if s.position_init:
            q[EAST][EAST] = q[NORTH][NORTH] = noise.position * ad
            if s.speed_init and s.heading_init:
                mid = h + 0.5 * turn
                sh, ch = math.sin(mid), math.cos(mid)
                x[EAST] += d * sh
                x[NORTH] += d * ch
                fe, fn = f[EAST], f[NORTH]
                fe[SPEED], fn[SPEED] = dt * sh, dt * ch
                fe[ACCEL], fn[ACCEL] = 0.5 * dt * dt * sh, 0.5 * dt * dt * ch
                fe[HEADING], fn[HEADING] = d * ch, -d * sh
                half = 0.5 * turn_per_rate
                fe[RATE], fn[RATE] = half * d * ch, -half * d * sh
                qj = noise.jerk
                qh = noise.heading
                # white jerk integrated three times along track (along = (sh, ch)) and
                # white heading acceleration integrated across track at speed v
                # (across = (ch, -sh); steps are short against the rate's correlation time)
                j5, h5 = qj * ad ** 5 / 20.0, v * v * qh * ad ** 5 / 20.0
                qe, qn = q[EAST], q[NORTH]
                qe[EAST] += j5 * (sh * sh) + h5 * (ch * ch)
                qn[NORTH] += j5 * (ch * ch) + h5 * (sh * sh)
                qe[NORTH] = qn[EAST] = (j5 - h5) * (sh * ch)
                j4, j3 = qj * ad ** 4 / 8.0, qj * ad ** 3 / 6.0
                h4, h3 = v * qh * ad ** 4 / 8.0, v * qh * ad ** 3 / 6.0
                for row, along, across in ((EAST, sh, ch), (NORTH, ch, -sh)):
                    q[row][SPEED] = q[SPEED][row] = j4 * along
                    q[row][ACCEL] = q[ACCEL][row] = j3 * along
                    q[row][HEADING] = q[HEADING][row] = h4 * across
                    q[row][RATE] = q[RATE][row] = h3 * across
            elif s.speed_init:
                # moving in an unknown direction: the distance spreads evenly on both axes
                q[EAST][EAST] += 0.5 * d * d
                q[NORTH][NORTH] += 0.5 * d * d
        fa = np.array(f)
        p = fa @ s.p @ fa.T
        p += np.array(q)
        s.p = 0.5 * (p + p.T)

    # ------------------------------------------------------------- updates
    @staticmethod
    def _update(s: FilterState, h: np.ndarray, residual: float, variance: float) -> None:
        """Scalar EKF update with measurement row ``h``: ``P - (P h)(P h)^T / S``, which
        for the optimal gain equals the Joseph form ``(I - k h) P (I - k h)^T + k r k^T``
        (one outer product instead of two 7x7 products; exactly symmetric)."""
        ph = s.p @ h
        innovation_var = float(h @ ph) + variance
        s.x += ph * (residual / innovation_var)
        s.p = s.p - np.outer(ph, ph) / innovation_var

    @staticmethod
    def _update_component(s: FilterState, k: int, residual: float, variance: float) -> None:
        """:meth:`_update` for a measurement of state component ``k`` alone (``h = e_k``,
        so ``P h`` is column ``k``)."""
        ph = s.p[:, k].copy()
        innovation_var = float(ph[k]) + variance
        s.x += ph * (residual / innovation_var)
        s.p = s.p - np.outer(ph, ph) / innovation_var

    @staticmethod
    def _init_block(s: FilterState, index: np.ndarray, values: Sequence[float],
                    covariance: np.ndarray) -> None:
        s.x[index] = values
        s.p[index, :] = 0.0
        s.p[:, index] = 0.0
        s.p[np.ix_(index, index)] = covariance

    def _init_speed(self, s: FilterState, speed_mps: float, variance: float) -> None:
        self._init_block(s, _SPEED_BLOCK, (speed_mps, 0.0),
                         np.diag([variance, self.config.initial_accel_std_mps2 ** 2]))
        s.speed_init = True

    def _wheel_speed(self, s: FilterState, t_s: float, obs: WheelSpeedObservation) -> None:
        scale = 1.0 + float(s.x[SCALE])
        if not s.speed_init:
            # speed = z / (1 + k): its variance includes the scale's, and they correlate
            speed = obs.speed_mps / scale
            d_scale = -obs.speed_mps / scale ** 2
            p_kk = float(s.p[SCALE, SCALE])
            self._init_speed(s, speed, obs.variance / scale ** 2 + d_scale ** 2 * p_kk)
            s.p[SPEED, SCALE] = s.p[SCALE, SPEED] = d_scale * p_kk
        else:
            h = np.zeros(_DIM)
            h[SPEED] = scale
            h[SCALE] = float(s.x[SPEED])
            self._update(s, h, obs.speed_mps - scale * float(s.x[SPEED]), obs.variance)
        s.last_speed_s = t_s if s.last_speed_s is None else max(s.last_speed_s, t_s)

    def _speed(self, s: FilterState, t_s: float, obs: SpeedObservation) -> None:
        if not s.speed_init:
            self._init_speed(s, obs.speed_mps, obs.variance)
        else:
            self._update_component(s, SPEED, obs.speed_mps - float(s.x[SPEED]), obs.variance)
        s.last_speed_s = t_s if s.last_speed_s is None else max(s.last_speed_s, t_s)

    def _accel(self, s: FilterState, obs: AccelObservation) -> None:
        if not s.speed_init:
            return                  # acceleration alone does not start the speed block
        self._update_component(s, ACCEL, obs.accel_mps2 - float(s.x[ACCEL]), obs.variance)

    def _heading(self, s: FilterState, t_s: float, obs: HeadingObservation) -> None:
        if not s.heading_init:
            rate_var = math.radians(self.config.initial_heading_rate_std_dps) ** 2
            self._init_block(s, _HEADING_BLOCK, (obs.heading_rad % _TWO_PI, 0.0),
                             np.diag([obs.variance, rate_var]))
            s.heading_init = True
        else:
            self._update_component(s, HEADING, _wrap_pi(obs.heading_rad - float(s.x[HEADING])),
                                   obs.variance)
            s.x[HEADING] %= _TWO_PI
        s.last_heading_s = t_s if s.last_heading_s is None else max(s.last_heading_s, t_s)

    def _yaw_rate(self, s: FilterState, obs: YawRateObservation) -> None:
        if not s.heading_init:
            return                  # a rate alone does not start the heading block
        self._update_component(s, RATE, -obs.yaw_rate_rps - float(s.x[RATE]), obs.variance)

    def _reset_position(self, s: FilterState, t_s: float, obs: PositionObservation) -> None:
        self._init_block(s, _POSITION, obs.enu_m[:2], obs.covariance[:2, :2])
        s.position_init = True
        s.last_fix_s = t_s
        s.up_m, s.up_variance = float(obs.enu_m[2]), float(obs.covariance[2, 2])

    def _position(self, s: FilterState, t_s: float, obs: PositionObservation) -> None:
        if not s.position_init:
            self._reset_position(s, t_s, obs)
            s.last_nis = None
            return
        residual = obs.enu_m[:2] - s.x[:2]
        r = obs.covariance[:2, :2]
        innovation_cov = s.p[:2, :2] + r
        nis = float(residual @ kalman.solve(innovation_cov, residual))   # S is PD
        s.last_nis = nis
        if not nis <= self.config.position_gate_nis:
            s.fixes_rejected += 1
            last = s.last_fix_s if s.last_fix_s is not None else t_s
            if t_s - last >= self.config.position_reset_after_s:
                s.position_resets += 1
                self._reset_position(s, t_s, obs)
            return
        pht = s.p[:2, :]
        gain = kalman.solve(innovation_cov, pht).T      # P H^T S^-1
        s.x += gain @ residual
        p = s.p - gain @ pht        # = the Joseph form for the optimal gain
        s.p = 0.5 * (p + p.T)
        s.x[HEADING] %= _TWO_PI
        s.fixes_accepted += 1
        s.last_fix_s = t_s
        s.up_m, s.up_variance = float(obs.enu_m[2]), float(obs.covariance[2, 2])
