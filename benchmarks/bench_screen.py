"""Constraint screening in the gait transcription (issue 16: transcription.SCREEN), off and on in the same
run: the default pipeline G.optimize(knee, v, workers=1) (cold coarse starts, unscreened, then the fine
solve from the cheapest coarse minimum, screened) and a continuation G.optimize(knee, v + 0.05,
guess=the unscreened gait at v), for each case: CPU time, the fine solves' IPOPT iterations and time an
iteration, and the cost against the unscreened one (the same minimum to 1e-4, or cheaper and feasible).

CPU time is this process's (workers=1: no children); numpy single-threaded. The machine may be shared:
run with nice, compare the two rows of a case, not runs.

Run: .venv/bin/python benchmarks/bench_screen.py [--cases CK0.2,RK0.4] [--screen 0.5]
"""
import argparse
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from biped7 import gait as G                     # noqa: E402
from biped7.gait import transcription as TR      # noqa: E402

CASES = "CK0.2,RK0.2,CK0.4,RK0.4,CK0.6,RK0.6,CK1.0,RK1.5,CK2.0,RK2.3"


def fine_stats(g):
    """CPU time and IPOPT iterations of the gait's solves on its own mesh (not the coarse starts)."""
    fine = [h for h in g.history if h.get("stage") != "coarse"]
    return sum(h.get("cpu", 0.0) for h in fine), sum(r[1] for h in fine for r in h.get("rounds", []))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default=CASES)
    ap.add_argument("--screen", type=float, default=TR.SCREEN if TR.SCREEN is not None else 0.5)
    a = ap.parse_args()
    cases = [(c[:2], float(c[2:])) for c in a.cases.split(",")]
    modes = (("off", None), (f"{a.screen:g}", a.screen))
    G.optimize("CK", 0.4, workers=1)             # warm-up: imports, the FMU's library
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"load average {load:.1f}; screen threshold {a.screen:g} (SCREEN in the module: {TR.SCREEN})")
    print(f"{'case':8} {'screen':>6} {'CPU (s)':>8} {'fine (s)':>8} {'its':>4} {'ms/it':>6} {'C':>12} {'rel.':>8}"
          f" | {'cont (s)':>8} {'its':>4} {'C':>12} {'rel.':>8}")
    tot = {m: [0.0, 0.0, 0, 0.0] for m, _ in modes}
    saved = TR.SCREEN
    try:
        for knee, v in cases:
            ref = None
            for m, th in modes:
                TR.SCREEN = th
                c = time.process_time()
                g = G.optimize(knee, v, workers=1, strict=False)
                c = time.process_time() - c
                if ref is None:
                    ref = g
                c2 = time.process_time()
                g2 = G.optimize(knee, v + 0.05, guess=ref, workers=1, strict=False)
                c2 = time.process_time() - c2
                fc, nf = fine_stats(g)
                _, nf2 = fine_stats(g2)
                if m == "off":
                    c_ref, c2_ref = g.cost, g2.cost
                t = tot[m]
                t[0] += c
                t[1] += fc
                t[2] += nf
                t[3] += c2
                print(f"{knee} {v:4.2f} {m:>6} {c:8.2f} {fc:8.2f} {nf:4d} {1e3 * fc / max(nf, 1):6.1f} {g.cost:12.6g} "
                      f"{g.cost / c_ref - 1:+8.1e}{'' if g.feasible else ' INFEASIBLE'} | {c2:8.2f} {nf2:4d} "
                      f"{g2.cost:12.6g} {g2.cost / c2_ref - 1:+8.1e}{'' if g2.feasible else ' INFEASIBLE'}", flush=True)
    finally:
        TR.SCREEN = saved
    for m, _ in modes:
        t = tot[m]
        print(f"total {m:>6}: pipeline {t[0]:.2f} s CPU, its fine solves {t[1]:.2f} s, {t[2]} iterations, "
              f"{1e3 * t[1] / max(t[2], 1):.1f} ms an iteration; continuations {t[3]:.2f} s")


if __name__ == "__main__":
    main()
