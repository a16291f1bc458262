"""String stability of the platoon CACC law: frequency domain and the standard disturbance.

Usage::

    PYTHONPATH=src python bench/bench_string_stability.py [--delay-s 0.1] [--loss 0.0]
        [--jitter-s 0.0] [--seed 1] [--time-gap-s 0.6] [--lag-s 0.5] [--actuation-steps 1] [--vehicles 8]

Part 1 prints peak |Gamma(j omega)| of the linearised loop (carma.plugins.platooning.control)
for the cases of docs/PLATOONING.md.  Part 2 simulates a string (leader + followers) through
REFERENCE.md's "Standard platoon disturbance" (25 m/s; at 60 s brake at 2 m/s^2 to 20 m/s,
hold 20 s, +1 m/s^2 back to 25 m/s, hold to 200 s) at 0.1 s steps and prints the peak
spacing error per follower during 60-200 s beside SUMO's Ploeg CACC figures, for the CACC
law and for the radar-only law (ACC, no feed-forward) at the same time gap.

The plant is sim/vehicles.py's, reimplemented here step for step (sim/phases.integrate
and sim/human's MODE_SPEED loop, which need a whole Fleet): the speed loop
``a_cmd = clip(k_v (v_cmd - v), -limit, +limit)`` (the controller driver's single limit:
the acceleration limit when speeding up, the deceleration limit when slowing down, each
clipped to the vehicle's), then the exact first-order lag ``a += (a_cmd - a)(1 - e^{-dt/tau})``
and the exact mean acceleration over the step for the position.  Parameters come from
``VehicleDynamics`` (lengths, limits, tau, k_v).

Communication: every vehicle broadcasts (speed, sent acceleration, stamp) every step; a
message arrives ``--delay-s`` + U(0, ``--jitter-s``) later, seen at the first step at or
after its arrival, unless lost (``--loss``; loss and jitter seeded);
a follower uses the newest message it has, and the law flags it stale when it is older
than ``max_data_age_s``.  ``--actuation-steps`` is how many steps a command takes to reach
the plant (1: computed at t, applied from t + 0.1 s).  Radar gives the gap and range rate
at once, without noise (as SUMO's figures: ideal sensing).
"""

from __future__ import annotations

import argparse
import math
import random
import sys
from dataclasses import dataclass

from carma.plugins.platooning.control import (
    CaccInputs,
    CaccLaw,
    CaccParams,
    GapPolicy,
    PredecessorData,
    peak_string_gain,
    smallest_stable_time_gap_s,
)
from carma.sim.vehicles import VehicleDynamics

SUMO_PLOEG_M = (1.11, 0.09, 0.08, 0.08, 0.07, 0.07, 0.06)  # REFERENCE.md, SUMO 1.28
DT_S = 0.1
END_S = 200.0


def leader_reference(t_s: float) -> tuple[float, float]:
    """The standard disturbance: the leader's reference (speed [m/s], acceleration [m/s^2])."""
    t1 = 60.0
    t2 = t1 + 5.0 / 2.0  # 25 -> 20 at 2 m/s^2
    t3 = t2 + 20.0  # hold
    t4 = t3 + 5.0 / 1.0  # 20 -> 25 at 1 m/s^2
    if t_s < t1:
        return 25.0, 0.0
    if t_s < t2:
        return 25.0 - 2.0 * (t_s - t1), -2.0
    if t_s < t3:
        return 20.0, 0.0
    if t_s < t4:
        return 20.0 + 1.0 * (t_s - t3), 1.0
    return 25.0, 0.0


@dataclass
class _Car:
    s_m: float
    v_mps: float
    a_mps2: float = 0.0
    cmd_speed_mps: float = 25.0
    cmd_accel_lim: float = 2.5
    cmd_decel_lim: float = 2.5


def _plant_step(car: _Car, dyn: VehicleDynamics, v_cmd: float, acc_lim: float, dec_lim: float) -> None:
    """One 0.1 s step of the sim's speed loop + first-order lag (see the module docstring)."""
    limit = min(acc_lim, dyn.max_accel_mps2) if v_cmd > car.v_mps else min(dec_lim, dyn.max_decel_mps2)
    a_cmd = min(max(dyn.speed_gain_per_s * (v_cmd - car.v_mps), -limit), limit)
    a_cmd = min(max(a_cmd, -dyn.max_decel_mps2), dyn.max_accel_mps2)
    tau = dyn.actuator_lag_s
    if tau > 0.0:
        decay = math.exp(-DT_S / tau)
        a_new = a_cmd + (car.a_mps2 - a_cmd) * decay
        a_mean = a_cmd + (car.a_mps2 - a_cmd) * (tau / DT_S) * (1.0 - decay)
    else:
        a_new = a_mean = a_cmd
    v_new = car.v_mps + a_mean * DT_S
    ds = 0.5 * (car.v_mps + v_new) * DT_S
    if v_new < 0.0:
        ds = car.v_mps ** 2 / (-2.0 * min(a_mean, -1e-9)) if a_mean < 0 else 0.0
        v_new, a_new = 0.0, 0.0
    car.s_m += ds
    car.v_mps = v_new
    car.a_mps2 = a_new


def simulate(*, vehicles: int = 8, time_gap_s: float = 0.6, lag_s: float = 0.5, delay_s: float = 0.1,
             loss: float = 0.0, jitter_s: float = 0.0, seed: int = 1, actuation_steps: int = 1, feedforward: bool = True,
             params: CaccParams | None = None) -> dict:
    """Run the standard disturbance; returns peak spacing errors per follower [m], the
    steady-state RMS gap error (40-60 s) [m], the minimum gap [m] and the stale-cycle count."""
    dyn = VehicleDynamics(actuator_lag_s=lag_s)
    policy = GapPolicy(time_gap_s=time_gap_s)
    rng = random.Random(seed)
    gap0 = policy.desired_gap_m(25.0)
    cars = [_Car(s_m=-(i * (gap0 + dyn.length_m)), v_mps=25.0) for i in range(vehicles)]
    laws = [None] + [CaccLaw(policy, params) for _ in range(vehicles - 1)]
    sent_u = [0.0] * vehicles  # each vehicle's sent (desired) acceleration
    inbox: list[list[tuple[float, PredecessorData]]] = [[] for _ in range(vehicles)]  # (arrival, msg)
    latest: list[PredecessorData | None] = [None] * vehicles
    pending: list[list[tuple[float, float, float]]] = [[] for _ in range(vehicles)]  # (apply_at, v_cmd, lim)
    peaks = [0.0] * (vehicles - 1)
    ss_sq, ss_n = 0.0, 0
    min_gap = math.inf
    stale_cycles = 0
    steps = round(END_S / DT_S)
    for k in range(steps + 1):
        t = k * DT_S
        # radio: this step's broadcasts, then deliveries due now
        for i, car in enumerate(cars[:-1]):
            msg = PredecessorData(speed_mps=car.v_mps, accel_mps2=sent_u[i], stamp_s=t,
                                  cmd_speed_mps=car.cmd_speed_mps)
            if loss <= 0.0 or rng.random() >= loss:
                arrival = t + delay_s + (rng.uniform(0.0, jitter_s) if jitter_s > 0.0 else 0.0)
                inbox[i + 1].append((arrival, msg))
        for j in range(1, vehicles):
            due = [m for m in inbox[j] if m[0] <= t + 1e-9]
            if due:
                inbox[j] = [m for m in inbox[j] if m[0] > t + 1e-9]
                latest[j] = max(due, key=lambda m: m[1].stamp_s)[1]
        # measurements and commands
        v_ref, a_ref = leader_reference(t)
        u0 = min(max(a_ref + 1.0 * (v_ref - cars[0].v_mps), -2.5), 2.5)
        sent_u[0] = u0
        cmds = [(cars[0].v_mps + u0 / dyn.speed_gain_per_s, 2.5, 2.5)]
        for j in range(1, vehicles):
            me, ahead = cars[j], cars[j - 1]
            gap = ahead.s_m - dyn.length_m - me.s_m
            min_gap = min(min_gap, gap)
            out = laws[j].step(CaccInputs(time_s=t, speed_mps=me.v_mps, accel_mps2=me.a_mps2, gap_m=gap,
                                          predecessor=latest[j] if feedforward else None,
                                          gap_rate_mps=ahead.v_mps - me.v_mps))
            stale_cycles += out.stale and feedforward
            sent_u[j] = out.accel_mps2
            cmds.append((out.speed_mps, out.max_accel_mps2, out.max_decel_mps2))
            err = abs(out.spacing_error_m)
            if 60.0 <= t <= END_S:
                peaks[j - 1] = max(peaks[j - 1], err)
            if 40.0 <= t < 60.0:
                ss_sq += out.spacing_error_m ** 2
                ss_n += 1
        for i, c in enumerate(cmds):
            pending[i].append((t + actuation_steps * DT_S, *c))
        # the plant: each car runs the newest command that has reached it
        for i, car in enumerate(cars):
            ready = [c for c in pending[i] if c[0] <= t + 1e-9]
            if ready:
                pending[i] = [c for c in pending[i] if c[0] > t + 1e-9]
                _, car.cmd_speed_mps, car.cmd_accel_lim, car.cmd_decel_lim = ready[-1]
            _plant_step(car, dyn, car.cmd_speed_mps, car.cmd_accel_lim, car.cmd_decel_lim)
    return {"peaks_m": peaks, "steady_rms_m": math.sqrt(ss_sq / max(ss_n, 1)), "min_gap_m": min_gap,
            "stale_cycles": stale_cycles}


def _row(label: str, values: list[float] | tuple[float, ...]) -> str:
    return f"{label:<34}" + "".join(f"{v:7.2f}" for v in values)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--delay-s", type=float, default=0.1, help="V2X delay (rounded up to 0.1 s steps)")
    ap.add_argument("--jitter-s", type=float, default=0.0, help="V2X delay jitter, uniform 0..this")
    ap.add_argument("--loss", type=float, default=0.0, help="message loss probability 0..1")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--time-gap-s", type=float, default=0.6)
    ap.add_argument("--lag-s", type=float, default=0.5, help="actuator lag tau")
    ap.add_argument("--actuation-steps", type=int, default=1, help="0.1 s steps from command to plant")
    ap.add_argument("--vehicles", type=int, default=8)
    ap.add_argument("--skip-frequency", action="store_true", help="only the time-domain runs")
    a = ap.parse_args(argv)
    if not 0.0 <= a.loss < 1.0 or a.vehicles < 2 or min(a.delay_s, a.jitter_s) < 0.0 or a.actuation_steps < 0:
        print("bench_string_stability: --loss must be in [0, 1), --vehicles >= 2, delays >= 0", file=sys.stderr)
        return 2

    if not a.skip_frequency:
        print("== peak |Gamma(jw)| (<= 1: string stable); theta = actuation delay")
        print(f"{'tau [s]':>8}{'h [s]':>7}{'D [s]':>7}{'theta':>7}{'CACC':>9}{'Ploeg F=1':>11}{'no FF':>8}")
        plain = CaccParams(ff_lead_s=0.2, ff_lag_s=0.2)
        for tau, h in ((0.5, 0.6), (0.8, 0.6)):
            for d in (0.1, 0.15, 0.2):
                for th in (0.05, 0.1, 0.15):
                    kw = {"time_gap_s": h, "actuator_lag_s": tau, "comm_delay_s": d, "actuation_delay_s": th}
                    print(f"{tau:8.2f}{h:7.2f}{d:7.2f}{th:7.2f}{peak_string_gain(**kw):9.4f}"
                          f"{peak_string_gain(params=plain, **kw):11.4f}"
                          f"{peak_string_gain(feedforward=False, **kw):8.4f}")
        for tau in (0.5, 0.8):
            for th in (0.05, 0.15):
                h_min = smallest_stable_time_gap_s(actuator_lag_s=tau, comm_delays_s=(0.1, 0.15, 0.2),
                                                   actuation_delay_s=th)
                h_acc = smallest_stable_time_gap_s(actuator_lag_s=tau, comm_delays_s=(0.0,),
                                                   actuation_delay_s=th, feedforward=False, step_s=0.1)
                print(f"smallest stable h, tau {tau} s, theta {th} s, D 0.1-0.2 s: CACC {h_min} s; "
                      f"radar-only (ACC) {h_acc} s")

    print(f"\n== standard disturbance: {a.vehicles} vehicles, h {a.time_gap_s} s, tau {a.lag_s} s, "
          f"delay {a.delay_s} s + U(0, {a.jitter_s}) s, loss {a.loss:.0%}, actuation {a.actuation_steps} step(s), seed {a.seed}")
    n = a.vehicles - 1
    print(f"{'peak spacing error [m], follower':<34}" + "".join(f"{i:7d}" for i in range(1, n + 1)))
    print(_row("SUMO Ploeg (h 0.5, ideal comms)", SUMO_PLOEG_M[:n]))
    kw = {"vehicles": a.vehicles, "time_gap_s": a.time_gap_s, "lag_s": a.lag_s, "delay_s": a.delay_s,
          "loss": a.loss, "jitter_s": a.jitter_s, "seed": a.seed, "actuation_steps": a.actuation_steps}
    cacc = simulate(**kw)
    acc = simulate(feedforward=False, **kw)
    print(_row("this CACC", cacc["peaks_m"]))
    print(_row(f"radar-only ACC (h {a.time_gap_s})", acc["peaks_m"]))
    for name, r in (("CACC", cacc), ("ACC", acc)):
        p = r["peaks_m"]
        print(f"{name}: last/first {p[-1] / p[0]:.2f}, steady RMS {r['steady_rms_m']:.3f} m, "
              f"min gap {r['min_gap_m']:.2f} m, stale cycles {r['stale_cycles']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
