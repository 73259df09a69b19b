"""Gait library speed and quality (issue 16 item 4): biped7.gait.libraries (both knees, two processes:
each knee explored on the coarse mesh of biped7.gait.coarse, seeded with the other knee's coarse
minima, then each speed solved once on the fine mesh) against the same libraries explored on the fine
mesh itself (the library before 2026-12-18 18:00: every continuation, sweep and seed an optimize on
12 intervals; ``--no-before`` skips it), measured in the same run on the same speeds; the cost of
every speed side by side, the fastest speed of each knee.

Wall time and CPU time (this process plus its worker processes) are printed with the load average: on
a shared machine the wall time includes waiting for a core; CPU time is what the work costs.

Target (issue 16): 0.1 m/s to the fastest feasible speed in steps of 0.05, both knees, within 60 s on
2 cores; every gait at most 1 % above an independent optimum.

Run: .venv/bin/python benchmarks/bench_library.py [--vmax 0.6] [--knees CK,RK] [--workers 2]
     [--no-before] [--intervals 12]   (--vmax omitted: 0.1 m/s upwards until the first speed without a gait)
"""
import argparse
import os
import resource
import time

# (no BLAS thread settings: optimize and the libraries run their BLAS on one thread themselves,
# biped7.gait.common.one_blas_thread, so this measures what a user gets)

import numpy as np

from biped7 import gait as G


def _cpu():
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def timed(fn, *a, **kw):
    t, c = time.perf_counter(), _cpu()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t, _cpu() - c


def _before(knees, speeds, workers, opts):
    """The libraries explored on the fine mesh (no coarse level), otherwise as today."""
    import sys
    mod = sys.modules["biped7.gait.library"]
    keep = mod._coarse_level
    mod._coarse_level = lambda options: False
    try:
        return G.libraries(knees, speeds, workers=workers, progress=False, **opts)
    finally:
        mod._coarse_level = keep


def _cost(g):
    return g.cost if isinstance(g, G.Gait) else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--vmax", type=float, default=None, help="fastest speed asked (m/s); default open-ended")
    ap.add_argument("--knees", default="CK,RK")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--intervals", type=int, default=12)
    ap.add_argument("--no-before", action="store_true")
    a = ap.parse_args()
    knees = a.knees.split(",")
    speeds = None if a.vmax is None else list(np.round(np.arange(0.1, a.vmax + 1e-9, 0.05), 10))
    opts = dict(intervals=a.intervals)
    print(f"cores: {os.cpu_count()}  load average {os.getloadavg()[0]:.1f}  speeds "
          f"{'0.1.. (open-ended)' if speeds is None else f'0.1..{a.vmax}'}  intervals {a.intervals}", flush=True)
    new, wall, cpu = timed(G.libraries, knees, speeds, workers=a.workers, progress=False, **opts)
    print(f"libraries, {a.workers} processes: wall {wall:.1f} s, CPU {cpu:.1f} s, load now "
          f"{os.getloadavg()[0]:.1f}; {'meets' if wall <= 60 else 'MISSES'} the 60 s target", flush=True)
    old = None
    if not a.no_before:
        s_old = speeds if speeds is not None else sorted({v for lib in new.values() for v in lib})
        old, wall_o, cpu_o = timed(_before, knees, s_old, a.workers, opts)
        print(f"before (explored on the fine mesh): wall {wall_o:.1f} s, CPU {cpu_o:.1f} s, load now "
              f"{os.getloadavg()[0]:.1f}; after / before: wall x{wall / wall_o:.2f}, CPU x{cpu / cpu_o:.2f}",
              flush=True)
    for k in knees:
        vmax, why = G.fastest(new[k])
        print(f"{k}: fastest {vmax} m/s; next: {why.constraint if why else '-'}")
        for v, g in new[k].items():
            line = f"   {v:.2f} m/s  C {_cost(g):10.3f}"
            if old is not None and v in old[k]:
                c0 = _cost(old[k][v])
                line += f"   before {c0:10.3f}   after/before {_cost(g) / c0:.4f}"
            print(line)


if __name__ == "__main__":
    main()
