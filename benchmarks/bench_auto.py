"""Cost of contact_auto when no event happens: 1 ms steps of the core's integrator (b7_sim_step, the
code fmi2DoStep runs) in double support at rest under the equilibrium torques, with contact_auto
off and on, in the same run (interleaved, best of several rounds). Goal (issue 7): on <= 1.3 x off.

Run: .venv/bin/python benchmarks/bench_auto.py [--steps N] [--rounds R]
"""
import argparse
import time

import numpy as np

from biped7.core import Core


def bench(knee, steps, rounds):
    core = Core(knee)
    X, Xd = core.default_state()
    G = core.inverse_dynamics(X, Xd, np.zeros(9), "flat", "flat")[0]
    best = {False: np.inf, True: np.inf}
    for _ in range(rounds):
        for auto in (False, True):
            sim = core.simulator(X, Xd, "flat", "flat", contact_auto=auto, Gamma=G)
            sim.step(1e-3)                      # warm start of the step size
            t0 = time.perf_counter()
            for _ in range(steps):
                sim.step(1e-3)
            dt = (time.perf_counter() - t0) / steps
            assert not sim.events, "the benchmark case must have no event"
            best[auto] = min(best[auto], dt)
    return best[False], best[True]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    print(f"{'knee':4s} {'off (us/step)':>14s} {'on (us/step)':>13s} {'on/off':>7s}  (1 ms steps, double support, no event)")
    for knee in ("CK", "RK"):
        off, on = bench(knee, a.steps, a.rounds)
        print(f"{knee:4s} {off * 1e6:14.2f} {on * 1e6:13.2f} {on / off:7.3f}  {'ok' if on / off <= 1.3 else 'ABOVE the 1.3 goal'}")


if __name__ == "__main__":
    main()
