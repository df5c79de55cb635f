"""Per-sample cost of a Python callable controller, ``hydro.simulate(s,
controller=fn)``, against the built-in Rust laws on the paper scenario
(2 s, 20,001 samples, best of 3): the figures quoted in
``hydro.simulate``'s docstring. Usage: ``python scripts/callable_cost.py``."""

from __future__ import annotations

import time

import hydro


def pd(t, q, dq, p1, p2, qd, dqd, ddqd):
    """A NumPy PD law on the valve (six small-array operations)."""
    return -200.0 * (q - qd) - 5.0 * (dq - dqd)


def zero(t, *args):
    """The cheapest law: the call and its arrays alone."""
    return (0.0, 0.0)


def main() -> None:
    s = hydro.Scenario.paper()
    s.sim.duration_s = 2.0
    samples = round(s.sim.duration_s / s.sim.ts_s) + 1
    cost = {}
    for name, law in [("rise (Rust)", "rise"), ("ppf-rise-nn (Rust)", "ppf-rise-nn"),
                      ("python, zeros", zero), ("python, NumPy PD", pd)]:
        best = min(_timed(s, law) for _ in range(3))
        cost[name] = best / samples * 1e6
        print(f"{name:20s} {cost[name]:6.2f} µs/sample ({samples} samples, {s.sim.substeps} RK4 step each)")
    print(f"the call alone: {cost['python, zeros'] - cost['rise (Rust)']:+.2f} µs/sample against RISE")


def _timed(s: hydro.Scenario, law) -> float:
    t0 = time.perf_counter()
    hydro.simulate(s, controller=law)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
