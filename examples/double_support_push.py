"""Double support with the feet apart (both flat), knees bent: LQR in the 3 minimal coordinates of
the closed kinematic loop, the same trunk push as the flagship, for both knee designs.

The torques are not unique in double support (6 motors, 3 degrees of freedom): equilibrium_torques
returns those of least norm, and the LQR gain (6 x 6) spreads the feedback over all six joints.

Out: double_support_push_{CK,RK}.png (angles, torques, left wrench, CoP), double_support_snapshots_{CK,RK}.png,
double_support_push_{CK,RK}.csv (time, q6, both feet's Fx and Fz, the CoM).
Run: .venv/bin/python examples/double_support_push.py [--quick] [--out DIR]   (--quick: 0.5 s instead of 2)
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
PUSH = {"dq6": 0.5}
T_END = 2.0


def save_csv(res, path, cols):
    """Columns of a result as a CSV file with a header line."""
    np.savetxt(path, np.column_stack([res[c] for c in cols]), delimiter=",", header=",".join(cols), comments="")
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="0.5 s of closed loop instead of 2 (what the tests run)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the pictures and the CSVs (default: out/)")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    t_end = 0.5 if args.quick else T_END
    t0 = time.time()
    files = []
    for knee in ("CK", "RK"):
        mode = dict(knee=knee, contact_left="flat", contact_right="flat")
        start = poses.double_stance(knee)
        ctrl = biped7.lqr(start, **mode)
        res = biped7.simulate(t_end, start={**start, **PUSH}, torques=ctrl, **mode)
        err = max(abs(res[n][-1] - start[n]) for n in biped7.X_NAMES[:7])
        print(f"{knee}: {ctrl.K.shape[1]} minimal states; feet at x = {res['xHeelL'][0]:.3f}.."
              f"{res['xToeL'][0]:.3f} and {res['xHeelR'][0]:.3f}..{res['xToeR'][0]:.3f} m; "
              f"Gamma_eq = {np.round(ctrl.Gamma_eq, 2)} N.m; slowest pole {ctrl.poles.real.max():.2f} 1/s; "
              f"largest angle error after {t_end:g} s {err:.1e} rad; "
              f"min FzL, FzR = {res['FzL'].min():.0f}, {res['FzR'].min():.0f} N")
        title = f"{knee}, double support, push dq6 = {PUSH['dq6']} rad/s, LQR"
        files.append(plotting.plot_run(res, out / f"double_support_push_{knee}.png", title=title,
                                       reference=start))
        files.append(plotting.snapshot(res, out / f"double_support_snapshots_{knee}.png", knee=knee,
                                       times=[0, 0.1, 0.2, 0.4, t_end], title=title))
        files.append(save_csv(res, out / f"double_support_push_{knee}.csv",
                              ("time", "q6", "FxL", "FzL", "FxR", "FzR", "xCoM", "zCoM")))
    print("pictures:", *(str(f) for f in files), sep="\n  ")
    print(f"done in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
