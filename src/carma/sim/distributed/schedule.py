"""When the lockstep barriers are: the simulated instants at which every process stops,
exchanges its cross-partition messages and goes on.

Every world step ``k`` (the world ticks at ``T_k = k * step_s`` from the run's start) has
``1 + substeps`` barriers:

- at ``T_k`` itself, after every callback due at ``T_k`` (the world's tick among them)
  and everything they caused: the world's outputs of step ``k`` (truth, surroundings,
  events) reach the vehicles, which react to them at once, at ``T_k``, as in one process;
- ``substeps`` barriers just *before* later instants ``T_k + j * step_s / substeps``
  (``j = 1 .. substeps``; the last one is just before ``T_{k+1}``): what the vehicles sent
  after ``T_k`` (actuator commands, radio frames) reaches the world before its next tick,
  so a command published in reaction to the truth of step ``k`` is applied at ``k + 1``,
  as in one process.  More substeps make a message cross sooner (the world hears a radio
  frame at most ``step_s / substeps`` after it was sent) at the cost of more barriers.

"Just before" is :data:`BEFORE_S` earlier: far below any timer period, far above the
rounding of ``origin + count * period`` due times.
"""

from __future__ import annotations

__all__ = ["barrier_times", "BEFORE_S"]

BEFORE_S = 1e-7
"""How much earlier than its instant a "just before" barrier is [s]."""


def barrier_times(step_s: float, duration_s: float, substeps: int = 1) -> list[float]:
    """Every barrier time (relative to the run's start) up to ``duration_s``, in order."""
    if not step_s > 0.0:
        raise ValueError(f"lockstep: step_s must be > 0, got {step_s!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"lockstep: substeps must be an integer >= 1, got {substeps!r}")
    out: list[float] = []
    k = 0
    while True:
        base = k * step_s
        for j in range(1, substeps + 1):
            t = (base + j * step_s / substeps if j < substeps else (k + 1) * step_s) - BEFORE_S
            if t > duration_s:
                return out
            out.append(t)
        k += 1
        t = k * step_s
        if t > duration_s + 1e-9:
            return out
        out.append(t)
