#!/usr/bin/env python3
"""Closed-loop LQR through the harness: 10 s at 1 kHz (10 000 communication steps) on the
nonlinear FMU, the flagship's case (RK, left foot flat, right leg lifted, push dq6 = 0.5 rad/s).

Prints the wall time of ``biped7.simulate`` (best of --repeat runs, no progress bar) and the
per-step split measured in the same run: the FMU's fmi2DoStep, reading the outputs (twice a step:
for the law, and the recorded row after the new torques), the law itself, and the rest of the loop.
Goal (issue 10): <= 0.3 s for the 10 s. The fmi2DoStep share is the C integrator's; the rest is
what the harness costs per step.

    .venv/bin/python benchmarks/bench_harness.py [--seconds 10] [--repeat 3]
"""
import argparse
import time

import numpy as np

import biped7
from biped7 import poses
from biped7.fmu import Instance, load

MODE = dict(knee="RK", contact_left="flat", contact_right="none")


def per_call(fn, n):
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time (s)")
    ap.add_argument("--repeat", type=int, default=3, help="runs; the best is reported")
    args = ap.parse_args()
    start = poses.one_leg_stance("RK")
    ctrl = biped7.lqr(start, **MODE)
    run_start = {**start, "dq6": 0.5}
    biped7.simulate(0.05, start=run_start, torques=ctrl, progress=False, **MODE)   # warm up
    walls = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        res = biped7.simulate(args.seconds, start=run_start, torques=ctrl, progress=False, **MODE)
        walls.append(time.perf_counter() - t)
    steps = len(res) - 1
    err = max(abs(res[n][-1] - start[n]) for n in biped7.X_NAMES[:7])

    inst = Instance(load())
    inst.initialize(start=run_start, params={}, inputs=ctrl.Gamma_eq, **MODE)
    n = 3000
    clock = [0.0]

    def step():
        inst.do_step(clock[0], 1e-3)
        clock[0] += 1e-3
    t_step = per_call(step, n)
    t_read = per_call(lambda: (inst.real_outputs(), inst.other_outputs()), n)
    y = inst.output_view()
    t_view = per_call(inst.output_view, n)
    t_law = per_call(lambda: ctrl(0.0, y), n)
    t_set = per_call(lambda: inst.set_inputs(ctrl.Gamma_eq), n)
    inst.free()
    best = min(walls)
    per = best / steps
    rest = per - (t_step + t_view + t_law + t_set + t_read)
    print(f"closed-loop LQR through biped7.simulate, {args.seconds:g} s at 1 kHz ({steps} steps), "
          f"final angle error {err:.1e} rad")
    print(f"  wall time: best {best:.3f} s of {args.repeat} ({', '.join(f'{w:.3f}' for w in walls)}); goal 0.3 s")
    print(f"  per step {per * 1e6:.1f} us = fmi2DoStep {t_step * 1e6:.1f} + outputs for the law "
          f"{t_view * 1e6:.1f} + law {t_law * 1e6:.1f} + set inputs {t_set * 1e6:.1f} + recorded row "
          f"{t_read * 1e6:.1f} + loop {rest * 1e6:.1f} us")
    print(f"  harness share (all but fmi2DoStep): {(per - t_step) / per:.0%}")
    return 0 if np.isfinite(best) else 1


if __name__ == "__main__":
    raise SystemExit(main())
