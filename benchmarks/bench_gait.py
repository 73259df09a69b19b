"""Gait optimisation speed (issues 9 and 16): the new optimiser (direct transcription, IPOPT with exact
first and second derivatives from the C core) against the old one (Bezier degree 5, SLSQP with finite-difference
gradients, three starts), measured in the same run, for each knee and speed: one gait (knee, speed) from a
cold start ('ipopt-1': the first default start alone; 'ipopt': the default call, its starts in up to 2
processes until two agree; 'ipopt w=1': the same starts one after the other in this process), and the
gait library of each knee (0.1 m/s upwards in steps of 0.05 to the fastest feasible speed).

Wall and CPU time are printed. CPU time counts this process and its finished children (the default's
starts run in forked processes; numpy/IPOPT run single-threaded here): what the work costs. Wall time
is what a user waits; on a shared machine it includes waiting for a core (the load average is printed).

Targets (issue 16): one gait <= 1 s wall, a library <= 60 s, on 2 cores.

Run: .venv/bin/python benchmarks/bench_gait.py [--speeds 0.2,0.4,0.6] [--knees CK,RK] [--no-library]
     [--no-old] [--old-library] (the old optimiser's library too: ~20 x its one-gait time per knee)
"""
import argparse
import os
import time

# (no BLAS thread settings: optimize and the libraries run their BLAS on one thread themselves,
# biped7.gait.common.one_blas_thread, so this measures what a user gets)

from biped7 import gait as G


def cpu_now():
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def timed(fn, *a, **kw):
    t, c = time.perf_counter(), cpu_now()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t, cpu_now() - c


METHODS = {"ipopt-1": dict(method="ipopt", first=True), "ipopt": dict(method="ipopt"),
           "ipopt w=1": dict(method="ipopt", workers=1), "slsqp-bezier": dict(method="slsqp-bezier")}


def one_gait(knee, speed, m):
    kw = dict(METHODS[m])
    if kw.pop("first", False):
        kw["starts"] = [min(max(0.2 + 0.3 * speed, 0.15), 0.6)]      # optimize's first default start
    return timed(G.optimize, knee, speed, strict=False, **kw)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", default="0.2,0.4,0.6")
    ap.add_argument("--knees", default="CK,RK")
    ap.add_argument("--no-library", action="store_true")
    ap.add_argument("--no-old", action="store_true")
    ap.add_argument("--old-library", action="store_true")
    a = ap.parse_args()
    speeds = [float(v) for v in a.speeds.split(",")]
    methods = [m for m in METHODS if not (a.no_old and m == "slsqp-bezier")]
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"cores: {os.cpu_count()}  load average {load:.1f}  speeds {speeds} m/s")
    print(f"{'knee':4} {'v':>4} {'method':12} {'C (N2m2s/m)':>12} {'feasible':>8} {'wall (s)':>9} {'CPU (s)':>8} "
          f"{'starts':>6}  IPOPT iterations per solve")
    summary = []
    for knee in a.knees.split(","):
        co_sum = 0.0
        for v in speeds:
            res = {}
            for m in methods:
                g, wall, cpu = one_gait(knee, v, m)
                res[m] = (g, wall, cpu)
                its = [r[1] for h in g.history for r in h.get("rounds", [])]
                print(f"{knee:4} {v:4.2f} {m:12} {g.cost:12.4f} {str(g.feasible):>8} {wall:9.2f} {cpu:8.2f} "
                      f"{len(g.history):6d}  {its if its else ''}", flush=True)
            gn, wn, cn = res["ipopt"]
            line = f"{knee} {v:.2f} m/s: default {wn:.2f} s wall ({cn:.2f} s CPU), one start {res['ipopt-1'][1]:.2f} s"
            if "slsqp-bezier" in res:
                go, wo, co = res["slsqp-bezier"]
                co_sum += co
                line += (f"; old {wo:.1f} s wall, {co:.1f} s CPU: new/old cost x{gn.cost / go.cost:.3f}, "
                         f"wall x{wn / wo:.3f} ({wo / wn:.1f} x faster)")
            line += f"; {'meets' if wn <= 1 else 'MISSES'} the 1 s target"
            summary.append(line)
            print("     " + line, flush=True)
        if a.no_library:
            continue
        lib, wall, cpu = timed(G.library, knee, progress=False)
        vmax, why = G.fastest(lib)
        for v, g in lib.items():
            if not isinstance(g, Exception):
                print(f"       {v:.2f} m/s  C {g.cost:9.2f}  {g.history[-1].get('time', 0):5.2f} s  "
                      f"{[r[1] for h in g.history for r in h.get('rounds', [])]}", flush=True)
        n = len(lib)
        line = (f"library {knee}: {n} speeds 0.1..{max(lib):.2f} m/s, wall {wall:.1f} s, CPU {cpu:.1f} s "
                f"({cpu / n:.2f} s CPU a speed); {'meets' if wall <= 60 else 'MISSES'} the 60 s target; "
                f"fastest {vmax} m/s; next: {why.constraint if why else '-'}")
        summary.append(line)
        print("     " + line, flush=True)
        if why is not None:
            print(f"       {why}")
        if a.old_library:
            vs = [v for v in lib]
            _, wall_o, cpu_o = timed(lambda: {v: G.optimize(knee, v, method="slsqp-bezier", strict=False) for v in vs})
            print(f"     old optimiser, same speeds: wall {wall_o:.1f} s, CPU {cpu_o:.1f} s (x{cpu_o / cpu:.1f})")
        elif co_sum:
            print(f"     old optimiser, same {n} speeds (estimate: {n} x its mean one-gait CPU time): "
                  f"{n * co_sum / len(speeds):.0f} s")
    print("\nsummary")
    for line in summary:
        print("  " + line)


if __name__ == "__main__":
    main()
