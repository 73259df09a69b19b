"""Flagship: the RK robot on its flat left foot, right leg lifted, recovers from a push on the trunk.

1. pose: right thigh 0.5 rad forward, knee bent 0.4 rad, the straight stance leg leaning so that the
   CoM is above the middle of the sole (solved on the FMU's outputs, biped7.poses.one_leg_stance);
2. equilibrium torques and an LQR in the 12 minimal coordinates of single flat support;
3. closed loop on the nonlinear FMU for 3 s after a trunk velocity kick dq6 = 0.5 rad/s;
4. pictures in out/: angles, torques, ground wrench, CoP against the sole, a snapshot and a GIF;
   the run as flagship_push_recovery.csv (time, q6, the left foot's wrench, CoP and sole, the CoM).

Run: .venv/bin/python examples/flagship_push_recovery.py [--quick] [--out DIR]   (or ./build.sh demo;
--quick: 1 s of closed loop instead of 3, what the tests run)
"""
import argparse
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import numpy as np  # noqa: E402

import biped7  # noqa: E402
from biped7 import plotting, poses  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
KNEE = "RK"
MODE = dict(knee=KNEE, contact_left="flat", contact_right="none")
PUSH = {"dq6": 0.5}      # trunk velocity kick, rad/s
T_END = 3.0


def save_csv(res, path, cols):
    """Columns of a result as a CSV file with a header line."""
    np.savetxt(path, np.column_stack([res[c] for c in cols]), delimiter=",", header=",".join(cols), comments="")
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1 s of closed loop instead of 3 (what the tests run)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the pictures and the CSV (default: out/)")
    args = ap.parse_args(argv)
    out, t_end = args.out, (1.0 if args.quick else T_END)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    start = poses.one_leg_stance(KNEE)
    ctrl = biped7.lqr(start, **MODE)
    print(f"operating point: {', '.join(f'{k} = {v:.4f}' for k, v in start.items())}")
    print(f"equilibrium torques (N.m): {np.round(ctrl.Gamma_eq, 3)}")
    print(f"LQR: {ctrl.K.shape[1]} minimal states, closed-loop poles from {ctrl.poles.real.max():.2f} "
          f"to {ctrl.poles.real.min():.1f} 1/s")
    res = biped7.simulate(t_end, start={**start, **PUSH}, torques=ctrl, **MODE)
    err = max(abs(res[n][-1] - start[n]) for n in biped7.X_NAMES[:7])
    inside = np.all((res["xCoPL"] >= res["xHeelL"]) & (res["xCoPL"] <= res["xToeL"]))
    print(f"after {t_end:g} s: largest angle deviation from the operating point {err:.2e} rad; "
          f"CoP stayed on the sole: {bool(inside)}; contact_ok_L throughout: {bool(np.all(res['contact_ok_L']))}")
    print(f"peak torques (N.m): {np.round([np.abs(res[f'Gamma{i}']).max() for i in range(1, 7)], 1)}")
    title = f"{KNEE}, left foot flat, push dq6 = {PUSH['dq6']} rad/s, LQR"
    files = [plotting.plot_run(res, out / "flagship_push_recovery.png", title=title, reference=start),
             plotting.snapshot(res, out / "flagship_snapshots.png", knee=KNEE,
                               times=[0, 0.1, 0.2, 0.4, 0.8, t_end], title=title),
             plotting.animate(res, out / "flagship_push_recovery.gif", knee=KNEE, title=title),
             save_csv(res, out / "flagship_push_recovery.csv",
                      ("time", "q6", "FxL", "FzL", "MyL", "xCoPL", "xHeelL", "xToeL", "xCoM", "zCoM"))]
    print("pictures:", *(str(f) for f in files), sep="\n  ")
    print(f"done in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
