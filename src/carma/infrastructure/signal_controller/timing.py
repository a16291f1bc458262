"""Signal timing: a fixed-time and an actuated controller, pure logic (no node, no clock).

Phases are served in ring order; each phase gives green to its signal groups, then yellow
(``yellow_s``) and all red (``all_red_s``); every other group is red.

* **Fixed time** (``mode="fixed_time"``): each phase's green lasts ``green_s``; the cycle
  (sum of green + yellow + all red) repeats from ``offset_s``, so every change is known
  exactly in advance: a SPAT's minimum, maximum and likely end times are the same.
* **Actuated** (``mode="actuated"``): a phase's green lasts at least ``min_green_s`` and
  at most ``max_green_s``.  Between the two it is extended by detections: a detection at
  time ``t`` of a vehicle ``eta_s`` from the stop line holds green until
  ``t + eta_s + passage_s``; green ends (*gaps out*) once that has passed, if another phase
  is waiting; a phase without detectors (``detected_groups``) is never extended: its green
  is exactly its minimum.  A phase is served when it has a call (a detection while it was not green)
  or ``recall`` (minimum recall: served every cycle); with no other phase waiting the
  green rests (it never ends).  The end of a green is never earlier than
  :meth:`SignalTiming.predict`'s minimum end time: what a SPAT promised holds.

The controller is advanced with :meth:`SignalTiming.step` at a fixed period; it says the
state of every group now and predicts, per group, the earliest, latest and likely time
of its next change (absolute times on the caller's clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

__all__ = ["GREEN", "RED", "YELLOW", "GroupTiming", "PhaseSpec", "SignalTiming"]

#: Group states, numbered as J2735 MovementPhaseState.
RED = 3
GREEN = 6
YELLOW = 8

_GREEN, _YELLOW, _ALL_RED = "green", "yellow", "all_red"


@dataclass(frozen=True)
class PhaseSpec:
    """One phase: the signal groups it gives green to and its intervals [s]."""

    groups: list[int]
    green_s: float = field(default=30.0, metadata={"min": 1.0, "unit": "s", "help": "fixed-time green"})
    min_green_s: float = field(default=10.0, metadata={"min": 1.0, "unit": "s", "help": "actuated: shortest green"})
    max_green_s: float = field(default=40.0, metadata={"min": 1.0, "unit": "s", "help": "actuated: longest green"})
    yellow_s: float = field(default=4.0, metadata={"min": 0.1, "unit": "s"})
    all_red_s: float = field(default=2.0, metadata={"min": 0.0, "unit": "s"})
    recall: bool = field(default=True, metadata={"help": "actuated: serve every cycle even without a call"})

    def __post_init__(self) -> None:
        if not self.groups:
            raise ValueError("a phase needs at least one signal group")
        if self.max_green_s < self.min_green_s:
            raise ValueError(f"max_green_s {self.max_green_s} is below min_green_s {self.min_green_s}")


@dataclass(frozen=True, slots=True)
class GroupTiming:
    """A group's state now and its next change: earliest, latest (inf: unknown), likely [s]."""

    group_id: int
    state: int
    min_end_s: float
    max_end_s: float
    likely_end_s: float


class SignalTiming:
    """The controller's state machine (see the module docstring)."""

    def __init__(self, phases: list[PhaseSpec], mode: Literal["fixed_time", "actuated"] = "fixed_time",
                 passage_s: float = 3.0, start_s: float = 0.0, offset_s: float = 0.0,
                 detected_groups: set[int] | None = None) -> None:
        if not phases:
            raise ValueError("a signal plan needs at least one phase")
        if mode not in ("fixed_time", "actuated"):
            raise ValueError(f"mode {mode!r} is not fixed_time or actuated")
        seen: set[int] = set()
        for p in phases:
            if seen & set(p.groups):
                raise ValueError(f"signal group(s) {sorted(seen & set(p.groups))} are in two phases")
            seen |= set(p.groups)
        self.phases = phases
        self.mode = mode
        self.passage_s = passage_s
        self.groups = sorted(seen)
        # A phase none of whose groups has a detector can never be extended: its green is
        # exactly its minimum (None: every group may be detected).
        self._longest = [p.max_green_s if detected_groups is None or set(p.groups) & set(detected_groups)
                         else p.min_green_s for p in phases]
        self._phase_of = {g: k for k, p in enumerate(phases) for g in p.groups}
        self.phase = 0
        self.interval = _GREEN
        self.interval_start_s = start_s
        self._extend_until_s = -math.inf
        self._calls: set[int] = set()
        if mode == "fixed_time":
            cycle = sum(p.green_s + p.yellow_s + p.all_red_s for p in phases)
            self._fast_forward(start_s, (start_s - offset_s) % cycle)

    # ----------------------------------------------------------------- inputs
    def detect(self, group_id: int, now_s: float, eta_s: float = 0.0) -> None:
        """A vehicle on an approach of ``group_id``, ``eta_s`` from its stop line (actuated)."""
        k = self._phase_of.get(group_id)
        if k is None:
            return
        if k == self.phase and self.interval == _GREEN:
            self._extend_until_s = max(self._extend_until_s, now_s + max(eta_s, 0.0) + self.passage_s)
        else:
            self._calls.add(k)

    # ----------------------------------------------------------------- the step
    def step(self, now_s: float) -> None:
        """Advance the intervals to ``now_s`` (call at the control period)."""
        for _ in range(4 * len(self.phases) + 4):  # a long gap may cross several intervals
            end = self._interval_end(now_s)
            if end > now_s + 1e-9:
                return
            self._advance(end)

    def state_of(self, group_id: int) -> int:
        if self._phase_of.get(group_id) != self.phase or self.interval == _ALL_RED:
            return RED
        return GREEN if self.interval == _GREEN else YELLOW

    def predict(self, now_s: float) -> list[GroupTiming]:
        """Every group's state and next change, from ``now_s``."""
        out = []
        for g in self.groups:
            state = self.state_of(g)
            if state != RED:
                lo = self._interval_end(now_s, "earliest")
                hi = self._interval_end(now_s, "latest")
                likely = lo if self.mode == "fixed_time" or state == YELLOW else min(hi, max(lo, self._likely_green_end()))
                out.append(GroupTiming(g, state, lo, hi, likely))
                continue
            lo, hi = self._until_green(self._phase_of[g], now_s)
            out.append(GroupTiming(g, RED, lo, hi, lo))
        return out

    # ----------------------------------------------------------------- internals
    def _likely_green_end(self) -> float:
        p = self.phases[self.phase]
        return max(self.interval_start_s + p.min_green_s, self._extend_until_s)

    def _others_waiting(self) -> bool:
        return any(k != self.phase and (self.phases[k].recall or k in self._calls) for k in range(len(self.phases)))

    def _interval_end(self, now_s: float, which: str = "actual") -> float:
        """When the current interval ends: exact for fixed time, yellow and all red.  For an
        actuated green: ``"actual"`` the end the controller will apply as things stand (inf
        while it rests), ``"earliest"`` / ``"latest"`` the bounds a SPAT announces."""
        p, t0 = self.phases[self.phase], self.interval_start_s
        if self.interval == _YELLOW:
            return t0 + p.yellow_s
        if self.interval == _ALL_RED:
            return t0 + p.all_red_s
        if self.mode == "fixed_time":
            return t0 + p.green_s
        longest = t0 + self._longest[self.phase]
        end = min(longest, self._likely_green_end())
        waiting = self._others_waiting()
        if which == "actual":
            return end if waiting else math.inf
        if which == "earliest":
            return end if waiting else max(end, now_s)
        return longest if waiting else math.inf

    def _advance(self, at_s: float) -> None:
        if self.interval == _GREEN:
            self.interval = _YELLOW
        elif self.interval == _YELLOW:
            self.interval = _ALL_RED
        else:
            self.phase = self._next_phase()
            self._calls.discard(self.phase)
            self.interval = _GREEN
            self._extend_until_s = -math.inf
        self.interval_start_s = at_s

    def _next_phase(self) -> int:
        n = len(self.phases)
        for j in range(1, n + 1):
            k = (self.phase + j) % n
            if self.mode == "fixed_time" or self.phases[k].recall or k in self._calls or k == self.phase:
                return k
        return self.phase

    def _fast_forward(self, start_s: float, into_cycle_s: float) -> None:
        """Fixed time: place the plan ``into_cycle_s`` into its cycle at ``start_s``."""
        t = start_s - into_cycle_s
        self.phase, self.interval, self.interval_start_s = 0, _GREEN, t
        self.step(start_s)

    def _until_green(self, phase: int, now_s: float) -> tuple[float, float]:
        """Earliest and latest start of ``phase``'s next green from now."""
        n = len(self.phases)
        lo = self._interval_end(now_s, "earliest")
        hi = self._interval_end(now_s, "latest")
        p = self.phases[self.phase]
        if self.interval == _GREEN:
            lo += p.yellow_s + p.all_red_s
            hi += p.yellow_s + p.all_red_s
        elif self.interval == _YELLOW:
            lo += p.all_red_s
            hi += p.all_red_s
        k = self.phase
        for _ in range(n):
            k = (k + 1) % n
            if k == phase:
                return lo, hi
            q = self.phases[k]
            served = self.mode == "fixed_time" or q.recall or k in self._calls
            if self.mode == "fixed_time":
                lo += q.green_s + q.yellow_s + q.all_red_s
                hi += q.green_s + q.yellow_s + q.all_red_s
            else:
                lo += (q.min_green_s + q.yellow_s + q.all_red_s) if served else 0.0
                # a phase without a call may still get one before its turn
                hi += self._longest[k] + q.yellow_s + q.all_red_s
        return lo, hi
