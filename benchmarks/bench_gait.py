"""Gait optimisation speed (issue 9): one optimize(knee, speed) per knee, with its default settings
(SLSQP, finite-difference gradients through the C core, three starts), against the paper's method
(the simplex, Nelder-Mead, with penalty functions; same starts) measured in the same run.

Target: one optimisation (knee, speed) <= 60 s on a 2-core machine.

Run: .venv/bin/python benchmarks/bench_gait.py [--speed 0.4] [--knees CK,RK] [--no-simplex]
"""
import argparse
import os
import time

from biped7 import gait as G


def one(knee, speed, method, **kw):
    t = time.perf_counter()
    g = G.optimize(knee, speed, method=method, strict=False, **kw)
    el = time.perf_counter() - t
    n_eval = sum(h.get("n_eval", 0) for h in g.history)
    worst = min(g.scaled_margins, key=g.scaled_margins.get)
    return g, el, n_eval, worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, default=0.4)
    ap.add_argument("--knees", default="CK,RK")
    ap.add_argument("--no-simplex", action="store_true")
    a = ap.parse_args()
    print(f"cores: {os.cpu_count()}  speed {a.speed} m/s")
    print(f"{'knee':4} {'method':12} {'C (N2m2s/m)':>12} {'feasible':>8} {'worst margin':>28} "
          f"{'time (s)':>9} {'evals':>7}")
    for knee in a.knees.split(","):
        methods = ("slsqp",) if a.no_simplex else ("slsqp", "nelder-mead")
        rows = {}
        for m in methods:
            g, el, nev, worst = one(knee, a.speed, m)
            rows[m] = (g, el)
            print(f"{knee:4} {m:12} {g.cost:12.2f} {str(g.feasible):>8} "
                  f"{worst + ' ' + format(g.margins[worst], '.2g'):>28} {el:9.1f} {nev:7d}", flush=True)
        if len(rows) == 2:
            (gs, ts), (gn, tn) = rows["slsqp"], rows["nelder-mead"]
            print(f"     simplex / SLSQP: cost x{gn.cost / gs.cost:.2f}, time x{tn / ts:.2f}"
                  f"{'' if gn.feasible else ' (simplex result violates a constraint)'}")
        print(f"     SLSQP {'meets' if rows['slsqp'][1] <= 60 else 'MISSES'} the 60 s target "
              f"({rows['slsqp'][1]:.1f} s)")


if __name__ == "__main__":
    main()
