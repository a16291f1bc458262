"""Loop CPU time of bench_scale's cases, and where it goes, for machines too loaded for wall time.

On a shared machine the wall time of one run moves by up to 2x with the other sessions'
load, far more than most speed-ups.  CPU time (``time.process_time`` of the measured
process, from the first ``Context.spin_until`` to the end of the run: start-up excluded,
waiting for a core excluded) moves much less.  Two reports:

* ``ab`` (default): each ``--src NAME=DIR`` tree runs the case ``--repeats`` times,
  interleaved (tree A, tree B, tree A, ...), one process per run; prints every run and the
  median loop CPU time per tree, with the ratio against the first tree::

      python bench/bench_cpu.py --case 20 --duration 10 --repeats 5 \\
          --src old=/tmp/base/src --src new=src

* ``--callbacks``: one run of this checkout's ``src`` with every executor callback timed
  (wall time, ``perf_counter`` around each call: about 1 us overhead per callback, so
  the split is faithful where cProfile's per-function overhead is not), summed per
  callback (node class and method); the top ``--top`` rows, and the share of the
  garbage collector::

      python bench/bench_cpu.py --case 20 --duration 20 --callbacks

* ``--write-worker PATH``: write bench_scale's worker (``python PATH CASE DURATION SEED``
  runs one case) for tools that need a script, e.g. instruction counts, which no load
  moves (a long run less a short one is the loop's)::

      python bench/bench_cpu.py --write-worker out/worker.py
      PYTHONPATH=src valgrind --tool=callgrind --callgrind-out-file=out/cg.out \
          python out/worker.py 20 2.5 1

``--case`` is what ``bench/bench_scale.py`` runs: a number N (N CARMA vehicles + about
100 traffic on ``freeway_long``) or ``platoon`` (``platoon_disturbance``).  Only public,
long-standing API is used (``carma.session.run_session``, ``Context.spin_until``,
``Executor._run_ready`` for ``--callbacks``), so older trees run ``ab`` too.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from bench_scale import WORKER  # noqa: E402  (the scenario each case runs)

# Runs in the measured process: bench_scale's worker, with the loop's CPU time measured.
MEASURE = r"""
import contextlib, gc, io, json, sys, time
import carma.core.context as _ctx
box = {"gc_s": 0.0}
_spin = _ctx.Context.spin_until
def _spin_until(self, t_s):
    box.setdefault("cpu0", time.process_time())
    return _spin(self, t_s)
_ctx.Context.spin_until = _spin_until
_gc_start = [0.0]
def _gc_cb(phase, info):
    if "cpu0" not in box:
        return
    if phase == "start":
        _gc_start[0] = time.perf_counter()
    else:
        box["gc_s"] += time.perf_counter() - _gc_start[0]
gc.callbacks.append(_gc_cb)
CALLBACKS = @CALLBACKS@
if CALLBACKS:
    import collections
    from carma.core import executor as _ex
    costs = collections.defaultdict(float)
    counts = collections.Counter()
    def _name(cb):
        d = getattr(cb, "__defaults__", None)
        if d and len(d) == 2 and callable(d[1]):      # Node.create_subscription's deliver
            cb = d[1]
        owner = getattr(cb, "__self__", None)
        if owner is not None and type(owner).__name__ == "Timer":
            cb = owner.callback
        module = (getattr(cb, "__module__", "") or "").replace("carma.", "")
        return module + ":" + getattr(cb, "__qualname__", repr(cb))
    def _run_ready(self):
        ready = self._ready
        popleft = ready.popleft
        clock = time.perf_counter
        while ready:
            callback, args = popleft()
            t0 = clock()
            try:
                callback(*args)
            except Exception as exc:
                self.error_handler(exc, callback)
            key = _name(callback)
            costs[key] += clock() - t0
            counts[key] += 1
            self.callbacks_run += 1
    _ex.Executor._run_ready = _run_ready
with contextlib.redirect_stdout(io.StringIO()):
    exec(compile(WORKER_SOURCE, "bench_scale_worker", "exec"), {"__name__": "__main__"})
box["cpu_s"] = time.process_time() - box.pop("cpu0")
if CALLBACKS:
    box["callbacks"] = [[k, costs[k], counts[k]] for k in costs]
print("BENCH_CPU " + json.dumps(box))
"""


def run(src: str, case: str, duration: float, seed: int, callbacks: bool = False) -> dict:
    code = "WORKER_SOURCE = " + repr(WORKER) + "\n" + MEASURE.replace("@CALLBACKS@", repr(callbacks))
    env = dict(os.environ, PYTHONPATH=str(Path(src).resolve()), PYTHONHASHSEED="0")
    proc = subprocess.run([sys.executable, "-c", code, case, str(duration), str(seed)],
                          capture_output=True, text=True, env=env, cwd=str(ROOT))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("BENCH_CPU ")]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise SystemExit(f"bench_cpu: case {case} with {src} failed (exit {proc.returncode}): {tail}")
    return json.loads(lines[-1][len("BENCH_CPU "):])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="20", help="a number of CARMA vehicles, or 'platoon'")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated s")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=5, help="runs per tree (ab)")
    parser.add_argument("--src", action="append", default=[], metavar="NAME=DIR",
                        help="source tree(s) to compare (default: this checkout's src)")
    parser.add_argument("--callbacks", action="store_true", help="per-callback wall time of one run of src")
    parser.add_argument("--top", type=int, default=25, help="rows of the --callbacks table")
    parser.add_argument("--write-worker", metavar="PATH", help="write bench_scale's worker script and exit")
    args = parser.parse_args(argv)
    if args.write_worker:
        Path(args.write_worker).write_text(WORKER)
        print(f"wrote {args.write_worker}: python {args.write_worker} CASE DURATION SEED")
        return 0
    if args.case != "platoon" and not (args.case.isdigit() and int(args.case) >= 1):
        parser.error(f"--case: {args.case!r} is neither a positive number nor 'platoon'")
    if args.repeats < 1:
        parser.error("--repeats: need at least 1")

    if args.callbacks:
        r = run(str(ROOT / "src"), args.case, args.duration, args.seed, callbacks=True)
        rows = sorted(r["callbacks"], key=lambda row: -row[1])
        total = sum(row[1] for row in rows)
        print(f"# case {args.case}, {args.duration:g} simulated s: loop CPU {r['cpu_s']:.2f} s, "
              f"callbacks {total:.2f} s wall, garbage collector {r['gc_s']:.2f} s wall "
              f"({100 * r['gc_s'] / total:.1f} % of the callbacks)")
        print(f"{'wall s':>8} {'share':>6} {'calls':>8} {'us/call':>9}  callback")
        for name, cost, count in rows[:args.top]:
            print(f"{cost:8.2f} {100 * cost / total:5.1f}% {count:8d} {1e6 * cost / count:9.1f}  {name}")
        return 0

    trees = []
    for item in args.src or [f"this={ROOT / 'src'}"]:
        name, sep, path = item.partition("=")
        if not sep or not Path(path).is_dir():
            parser.error(f"--src {item!r}: expected NAME=DIR with an existing directory")
        trees.append((name, path))
    runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
    for k in range(args.repeats):
        for name, src in trees:
            r = run(src, args.case, args.duration, args.seed)
            runs[name].append(r)
            print(f"{name:>8} run {k + 1}: loop CPU {r['cpu_s']:7.2f} s (GC {r['gc_s']:5.2f} s wall)", flush=True)
    base = statistics.median(r["cpu_s"] for r in runs[trees[0][0]])
    print(f"\ncase {args.case}, {args.duration:g} simulated s, median of {args.repeats}:")
    for name, _ in trees:
        med = statistics.median(r["cpu_s"] for r in runs[name])
        gc_med = statistics.median(r["gc_s"] for r in runs[name])
        print(f"  {name:>8}: loop CPU {med:7.2f} s  ({base / med:5.3f}x {trees[0][0]})  "
              f"GC {gc_med:5.2f} s  runs {[round(r['cpu_s'], 2) for r in runs[name]]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
