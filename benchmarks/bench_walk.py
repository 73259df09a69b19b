#!/usr/bin/env python3
"""Closed-loop walking on the FMU (issue 17): 1000 steps (about 12 min of walking) with the periodic
LQR of biped7.orbit, both knees, against peers measured in the same run.

For each knee (gait CK / RK at --speed: the shipped 0.4 m/s gaits of examples/data/, else optimised at the
CI size unless --gait-dir holds them):

- the walk: ``biped7.orbit.Walker`` with the LQR's gain schedule (2 ms samples, the control grid
  restarted at every touchdown), 1000 steps; wall and CPU time, the real-time factor (walked time
  / wall time; goal >= 20x), the resident memory after 100 and after 1000 steps (flat: no growth
  with the walk's length, the event log cleared at each section);
- the step error: the section state z (p, p' of the stance frame just after each touchdown)
  against the orbit (the converged section state), over steps 10..1000, and the largest change
  of z between consecutive steps; no fall, every landing flat, xH at the end (~300 m);
- the controller's own work per sample (the law called on recorded states, us), against the
  FMU's fmi2DoStep per sample measured in the walk, and the time-indexed law's (orbit.lqr(index=
  "time")) beside the default phase-indexed one;
- the peer: the computed-torque controller (1 ms samples, its law in Python) for 5 steps.

Under load (other jobs on the machine) the wall times are not the program's: the CPU time of the
process and its real-time factor are reported beside them.

    .venv/bin/python benchmarks/bench_walk.py [--steps 1000] [--speed 0.4] [--gait-dir DIR]
"""
import argparse
import os
import resource
import time
from pathlib import Path

import numpy as np

from biped7 import gait as G
from biped7 import orbit


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


SHIPPED = Path(__file__).resolve().parents[1] / "examples" / "data"


def get_gait(knee, speed, gait_dir):
    """The gait shipped with the examples (examples/data/gait_<knee>_<speed>.npz) if there is one,
    else one saved in gait_dir, else a CI-size optimisation (saved there)."""
    for path in (SHIPPED / f"gait_{knee}_{speed}.npz", Path(gait_dir) / f"{knee}_{speed}.npz"):
        if path.exists():
            return G.load(path)
    path = Path(gait_dir) / f"{knee}_{speed}.npz"
    g = G.optimize(knee, speed, degree=4, starts=[0.3], n_grid=21)
    path.parent.mkdir(parents=True, exist_ok=True)
    g.save(path)
    return g


def bench_knee(knee, speed, steps, gait_dir):
    g = get_gait(knee, speed, gait_dir)
    t = time.perf_counter()
    c = orbit.lqr(g)
    t_design = time.perf_counter() - t
    w = orbit.Walker(g, dt=c.dt)
    w.start(g.start)
    zs, xs, mem = [], [], {}
    fmu_time = [0.0]
    inner = w.inst.do_step

    def timed_step(t0, h):
        a = time.perf_counter()
        inner(t0, h)
        fmu_time[0] += time.perf_counter() - a
    w.inst.do_step = timed_step

    def on_td(t_td, stance, X, Xd):
        zs.append(orbit.minimal_state(X, Xd, stance))
        xs.append(X[7])
        if len(zs) in (100, steps):
            mem[len(zs)] = rss_mb()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    w.walk(c.law, steps=steps, keep_log=False, on_touchdown=on_td)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    n_samples = int(round(w.t / c.dt))
    zs = np.array(zs)
    z_orbit = zs[-1]
    err = np.abs(zs[9:] - z_orbit).max(axis=1)
    dz = np.abs(np.diff(zs[9:], axis=0)).max()
    # the law alone on a recorded state
    X, Xd = w.state()[:2]
    n = 20000
    a = time.perf_counter()
    for j in range(n):
        c.law(j % 140, X, Xd, (1, 0))
    law_us = (time.perf_counter() - a) / n * 1e6
    # the peer law: the same design indexed by time (a gather and a product)
    lt = orbit.lqr(g, index="time").law
    a = time.perf_counter()
    for j in range(n):
        lt(j % 140, X, Xd, (1, 0))
    law_time_us = (time.perf_counter() - a) / n * 1e6
    landings = {tuple(x) for x in w.landings}
    return dict(knee=knee, speed=speed, steps=len(zs), walked=w.t, wall=wall, cpu=cpu, rt=w.t / wall,
                rt_cpu=w.t / cpu, design=t_design, mult=abs(c.multipliers[0]), err=err.max(), dz=dz,
                xH=float(xs[-1]), mem=mem, law_us=law_us, law_time_us=law_time_us,
                fmu_us=fmu_time[0] / n_samples * 1e6,
                loop_us=(wall - fmu_time[0]) / n_samples * 1e6, landings=landings, gait=g, ctrl=c)


def peer_ct(g, steps=5):
    a = time.perf_counter()
    r = G.walk(g, steps, progress=False)
    return float(r["time"][-1]) / (time.perf_counter() - a)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--speed", type=float, default=0.4)
    ap.add_argument("--knees", default="CK,RK")
    ap.add_argument("--gait-dir", default=os.path.join(os.environ.get("TMPDIR", "/tmp"), "biped7_bench_gaits"))
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    rows = []
    for knee in args.knees.split(","):
        b = bench_knee(knee, args.speed, args.steps, args.gait_dir)
        b["peer_ct"] = peer_ct(b["gait"])
        rows.append(b)
        print(f"{knee}: {b['steps']} steps, {b['walked']:.1f} s walked in {b['wall']:.1f} s wall ({b['rt']:.1f}x real "
              f"time; CPU {b['cpu']:.1f} s, {b['rt_cpu']:.1f}x), memory {b['mem']} MB, xH {b['xH']:.1f} m, "
              f"step error <= {b['err']:.2g} (largest change {b['dz']:.2g}), landings {b['landings']}", flush=True)
    print()
    print("| knee | steps | walked (s) | wall (s) | x real time | CPU x real time | computed torque, 1 ms "
          "(x real time) | law per sample (us) | time-indexed law (us) | fmi2DoStep per sample "
          "(us) | rest of the loop (us) | RSS after 100 / all steps (MB) | xH end (m) | section error (rad, rad/s) "
          "| largest multiplier (design) |")
    print("|" + "---|" * 15)
    for b in rows:
        m = b["mem"]
        print(f"| {b['knee']} | {b['steps']} | {b['walked']:.1f} | {b['wall']:.1f} | {b['rt']:.1f} | {b['rt_cpu']:.1f} | "
              f"{b['peer_ct']:.2f} | {b['law_us']:.1f} | {b['law_time_us']:.1f} | {b['fmu_us']:.0f} | {b['loop_us']:.0f} | "
              f"{m.get(100, float('nan')):.0f} / {m.get(b['steps'], float('nan')):.0f} | {b['xH']:.0f} | {b['err']:.1e} | "
              f"{b['mult']:.2g} |")
    print(f"\nmax RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
