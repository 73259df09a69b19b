"""Scaling of biped7.study.gait_sweep (issue 16 item 5): the same sweep on a local Dask cluster of 1
worker process and of 2, measured in the same run; speed-up = wall time (1 worker) / wall time (2).

The cluster is started before the clock starts (its start-up, ~2-5 s, is paid once per sweep and is
reported apart), and no store is used, so every point is computed in both runs. Each worker runs one
thread with BLAS on one thread (Dask's default for its worker processes); the points are independent
optimisations, so the ideal speed-up on 2 cores is 2. Also printed: the sum over the points of their
optimisation time on the workers against the wall time (how busy the workers were: the rest is the
sweep's own overhead), the cores the points really got (their CPU time over the wall time: on a machine
shared with other jobs, less than the workers), and the largest
difference in cost between the two runs (0: the same computation). The machine is shared and its load
drifts: the runs are repeated in the order 1, 2, 2, 1, ... (--repeat) and the best wall time of each
is kept, as the other benchmarks do.

Run: .venv/bin/python benchmarks/bench_study.py [--knees CK,RK] [--speeds 0.3,0.35,0.4,0.45]
     [--workers 1,2] [--repeat 2] [--cheap]
(--cheap: a few SLSQP iterations per point, ~1 s, to see the overhead per point; default: the CI-size
gait of tests/test_gait.py, degree 4, one start, 21 grid points, ~10 s per point.)
"""
import argparse
import os
import time

import numpy as np

from biped7 import study

GAIT = dict(degree=4, starts=[0.3], n_grid=21)
CHEAP = dict(GAIT, maxiter=8, refine=0, fine=101, n_out=51, strict=False)


def run(n, knees, speeds, options):
    from dask.distributed import Client, LocalCluster
    t0 = time.perf_counter()
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0") as cl, \
            Client(cl) as client:
        client.run(lambda: __import__("biped7.gait"))        # workers ready, imports done
        t1 = time.perf_counter()
        df = study.gait_sweep(knees, speeds, client=client, progress=False, **options)
        t2 = time.perf_counter()
    return df, t1 - t0, t2 - t1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--knees", default="CK,RK")
    ap.add_argument("--speeds", default="0.3,0.35,0.4,0.45")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--cheap", action="store_true")
    a = ap.parse_args()
    knees = a.knees.split(",")
    speeds = [float(v) for v in a.speeds.split(",")]
    options = CHEAP if a.cheap else GAIT
    print(f"cores: {os.cpu_count()}  load average: {' '.join(f'{x:.1f}' for x in os.getloadavg())}  "
          f"points: {len(knees) * len(speeds)}  options: {options}")
    print(f"{'workers':>7} {'start-up (s)':>12} {'wall (s)':>9} {'sum of points (s)':>18} {'busy':>6} "
          f"{'cores got':>9} {'feasible':>8}")
    res = {}
    ns = [int(w) for w in a.workers.split(",")]
    for r in range(a.repeat):
        for n in (ns if r % 2 == 0 else ns[::-1]):
            df, up, wall = run(n, knees, speeds, options)
            busy = df["seconds"].sum() / (n * wall)
            if n not in res or wall < res[n][1]:
                res[n] = (df, wall)
            cores = df["cpu_seconds"].sum() / wall
            print(f"{n:7d} {up:12.1f} {wall:9.1f} {df['seconds'].sum():18.1f} {busy:6.0%} {cores:9.2f} "
                  f"{int(df['feasible'].sum()):4d}/{len(df)}", flush=True)
    if 1 in res and 2 in res:
        d = np.nanmax(np.abs(res[1][0]["cost"].to_numpy() - res[2][0]["cost"].to_numpy()))
        print(f"best wall: 1 worker {res[1][1]:.1f} s, 2 workers {res[2][1]:.1f} s")
        print(f"speed-up 2 workers / 1: x{res[1][1] / res[2][1]:.2f}   largest cost difference between "
              f"the runs: {d:.3g} N^2.m^2.s/m")


if __name__ == "__main__":
    main()
