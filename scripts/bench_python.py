#!/usr/bin/env python3
"""Python-side timings of hydro (issue 5): medians of repeated runs.

- ``Controller.update`` from Python, per call (paper scenario, mid-run state);
- ``hydro.simulate`` of the 20 s paper scenario against the Rust run time
  it reports itself (``metrics["wall_s"]``, the simulation alone);
- ``hydro.simulate_many`` of 64 scenarios (2 s each) on 1 and on 2 threads.

Usage: python scripts/bench_python.py   (after ``pip install ./crates/hydro-py``)
"""
from __future__ import annotations

import statistics
import time

import hydro


def median_time(fn, repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def main() -> None:
    s = hydro.Scenario.paper()
    c = hydro.Controller(s, controller="ppf-rise-nn")
    plant = hydro.Plant(s)
    x = plant.initial_state()
    n = 2
    q, dq, p1, p2 = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
    qd, dqd, ddqd, dddqd = plant.reference(0.0)
    for k in range(1000):
        c.update(q, dq, p1, p2, qd, dqd, ddqd, dddqd, k * 1e-4, 1e-4)
    calls = 20000

    def loop() -> None:
        for k in range(calls):
            c.update(q, dq, p1, p2, qd, dqd, ddqd, dddqd, 0.1 + k * 1e-4, 1e-4)

    per_call = median_time(loop, 7) / calls
    print(f"Controller.update from Python: {per_call * 1e6:.2f} us per call (median of 7 x {calls})")

    walls, rust = [], []
    for _ in range(7):
        t0 = time.perf_counter()
        res = hydro.simulate(s, "ppf-rise-nn")
        walls.append(time.perf_counter() - t0)
        rust.append(res.metrics["wall_s"])
    w, rw = statistics.median(walls), statistics.median(rust)
    print(f"hydro.simulate 20 s paper: {w:.3f} s wall, of which the Rust run {rw:.3f} s: overhead {100 * (w / rw - 1):.1f} % (medians of 7)")

    batch = []
    for i in range(64):
        b = hydro.Scenario.paper()
        b.sim.duration_s = 2.0
        b.gains.kr1 = [100.0 + i, 100.0]
        batch.append(b)
    one = median_time(lambda: hydro.simulate_many(batch, threads=1), 5)
    two = median_time(lambda: hydro.simulate_many(batch, threads=2), 5)
    print(f"simulate_many 64 x 2 s: 1 thread {one:.2f} s, 2 threads {two:.2f} s: speed-up {one / two:.2f}x (medians of 5)")


if __name__ == "__main__":
    main()
