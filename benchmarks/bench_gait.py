"""Gait optimisation speed (issues 9 and 16): the new optimiser (direct transcription, IPOPT with exact
first and second derivatives from the C core) against the old one (Bezier degree 5, SLSQP with finite-difference
gradients, three starts), measured in the same run: one gait (knee, speed) from a cold start ('ipopt-1':
the first default start alone; 'ipopt': the default, starts until two agree), and the
gait library of each knee (0.1 m/s upwards in steps of 0.05 to the fastest feasible speed).

Wall and CPU time are printed: on a shared machine the wall time includes waiting for a core; CPU time
(this process; numpy/IPOPT run single-threaded here) is what the work costs.

Targets (issue 16): one gait <= 1 s, a library <= 60 s, on 2 cores.

Run: .venv/bin/python benchmarks/bench_gait.py [--speed 0.4] [--knees CK,RK] [--no-library]
     [--old-library] (the old optimiser's library too: ~20 x its one-gait time per knee)
"""
import argparse
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")     # one BLAS thread (see examples/gait_ck_vs_rk.py)

from biped7 import gait as G


def timed(fn, *a, **kw):
    t, c = time.perf_counter(), time.process_time()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t, time.process_time() - c


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, default=0.4)
    ap.add_argument("--knees", default="CK,RK")
    ap.add_argument("--no-library", action="store_true")
    ap.add_argument("--old-library", action="store_true")
    a = ap.parse_args()
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"cores: {os.cpu_count()}  load average {load:.1f}  speed {a.speed} m/s")
    print(f"{'knee':4} {'method':13} {'C (N2m2s/m)':>12} {'feasible':>8} {'wall (s)':>9} {'CPU (s)':>8} {'evals':>6}")
    for knee in a.knees.split(","):
        res = {}
        d0 = min(max(0.2 + 0.3 * a.speed, 0.15), 0.6)      # optimize's first default start
        for m in ("ipopt-1", "ipopt", "slsqp-bezier"):
            kw = dict(starts=[d0]) if m == "ipopt-1" else {}
            g, wall, cpu = timed(G.optimize, knee, a.speed, method=m.split("-1")[0], strict=False, **kw)
            n_eval = sum(h.get("n_eval", 0) for h in g.history)
            res[m] = (g, wall, cpu)
            its = [r[1] for h in g.history for r in h.get("rounds", [])]
            print(f"{knee:4} {m:13} {g.cost:12.2f} {str(g.feasible):>8} {wall:9.1f} {cpu:8.1f} {n_eval:6d}"
                  + (f"  IPOPT iterations per solve {its}" if its else ""), flush=True)
        (gn, wn, cn), (go, wo, co), (g1, w1, c1) = res["ipopt"], res["slsqp-bezier"], res["ipopt-1"]
        print(f"     new / old: cost x{gn.cost / go.cost:.3f}, CPU time x{cn / co:.3f} (old {co / cn:.1f} x slower); "
              f"one gait {'meets' if cn <= 1 else 'MISSES'} the 1 s target ({cn:.1f} s CPU; one start "
              f"{c1:.1f} s, C {g1.cost:.2f})")
        if a.no_library:
            continue
        lib, wall, cpu = timed(G.library, knee, progress=False)
        vmax, why = G.fastest(lib)
        for v, g in lib.items():
            if not isinstance(g, Exception):
                print(f"       {v:.2f} m/s  C {g.cost:9.2f}  {g.history[-1].get('time', 0):5.2f} s  "
                      f"{[r[1] for h in g.history for r in h.get('rounds', [])]}", flush=True)
        n = len(lib)
        print(f"     library {knee}: {n} speeds 0.1..{max(lib):.2f} m/s, wall {wall:.1f} s, CPU {cpu:.1f} s "
              f"({cpu / n:.2f} s CPU a speed); {'meets' if cpu <= 60 else 'MISSES'} the 60 s target; "
              f"fastest {vmax} m/s; next: {why.constraint if why else '-'}", flush=True)
        if why is not None:
            print(f"       {why}")
        if a.old_library:
            speeds = [v for v in lib]
            _, wall_o, cpu_o = timed(lambda: {v: G.optimize(knee, v, method="slsqp-bezier", strict=False)
                                              for v in speeds})
            print(f"     old optimiser, same speeds: wall {wall_o:.1f} s, CPU {cpu_o:.1f} s (x{cpu_o / cpu:.1f})")
        else:
            print(f"     old optimiser, same {n} speeds (estimate: {n} x its one-gait CPU time): {n * co:.0f} s")


if __name__ == "__main__":
    main()
