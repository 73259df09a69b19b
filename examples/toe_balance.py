"""Underactuated balance on the left toe (contact_left 'toe', right foot free).

A point contact leaves 7 degrees of freedom to 6 motors. The only poses that can be held at rest
have the CoM exactly above the toe: the stance-leg lean is solved for that (on the FMU's outputs),
and the equilibrium residual (the accelerations left at the least-squares torques) is checked to
vanish there and not beside it. Then: controllability (PBH test and the rank of the controllability
matrix), LQR in the 14 minimal coordinates, and 5 s of closed loop on the nonlinear FMU after a
small push.

Out: toe_balance.png, toe_balance_snapshots.png, toe_balance.csv (time, q6, FxL, FzL, xToeL, xCoPL, xCoM, zCoM).
Run: .venv/bin/python examples/toe_balance.py [--quick] [--out DIR]   (--quick: 1 s of closed loop instead of 5)
"""
import argparse
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import control  # noqa: E402
import numpy as np  # noqa: E402

import biped7  # noqa: E402
from biped7 import plotting, poses  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
KNEE = "RK"
MODE = dict(knee=KNEE, contact_left="toe", contact_right="none")
PUSH = {"dq6": 0.05}   # rad/s: a stronger push (0.2) makes the LQR pull on the toe (FzL < 0)
T_END = 5.0


def save_csv(res, path, cols):
    """Columns of a result as a CSV file with a header line."""
    np.savetxt(path, np.column_stack([res[c] for c in cols]), delimiter=",", header=",".join(cols), comments="")
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1 s of closed loop instead of 5 (what the tests run)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the pictures and the CSV (default: out/)")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    t_end = 1.0 if args.quick else T_END
    t0 = time.time()
    start = poses.toe_stance(KNEE)
    gamma, residual = biped7.equilibrium_torques(start, **MODE)
    off = dict(start, q1=start["q1"] + 0.01, q2=start["q2"] + 0.01)
    _, residual_off = biped7.equilibrium_torques(off, **MODE)
    print(f"pose on the toe: q0 = {start['q0']:.3f}, stance lean q1 = q2 = {start['q2']:.5f} rad")
    print(f"equilibrium residual |X''|: {np.abs(residual).max():.1e} (CoM above the toe), "
          f"{np.abs(residual_off).max():.3f} with the lean 0.01 rad off")
    sys = biped7.linearize(start, gamma, **MODE)
    lam = np.linalg.eigvals(sys.A)
    print(f"linearisation: {sys.nstates} states, open-loop eigenvalues with Re > 0: "
          f"{np.round(np.sort(lam[lam.real > 1e-6].real), 3)}")
    # PBH: (A, B) is controllable iff [A - lambda I, B] has full rank at every eigenvalue
    for l in sorted(lam[lam.real > 1e-6], key=lambda v: v.real):
        smin = np.linalg.svd(np.hstack([sys.A - l * np.eye(sys.nstates), sys.B]), compute_uv=False)[-1]
        print(f"  PBH at lambda = {l.real:7.3f}: smallest singular value of [A - lambda I, B] = {smin:.3g}")
    bad = biped7.uncontrollable_modes(sys.A, sys.B)
    sv = np.linalg.svd(control.ctrb(sys.A, sys.B), compute_uv=False)
    print(f"unstabilisable modes (PBH): {len(bad)}; the controllability matrix [B AB .. A^13 B] is too "
          f"ill-conditioned to tell (singular values {sv[0]:.1e} .. {sv[-1]:.1e})")
    ctrl = biped7.lqr(start, **MODE)
    print(f"LQR closed-loop poles from {ctrl.poles.real.max():.2f} to {ctrl.poles.real.min():.1f} 1/s")
    res = biped7.simulate(t_end, start={**start, **PUSH}, torques=ctrl, **MODE)
    err = max(abs(res[n][-1] - start[n]) for n in biped7.X_NAMES[:7])
    print(f"closed loop {t_end:g} s after dq6 = {PUSH['dq6']} rad/s: largest angle error {err:.1e} rad, "
          f"min zHeelL = {res['zHeelL'].min():.3f} m (heel stays up), min FzL = {res['FzL'].min():.0f} N, "
          f"friction ok throughout: {bool(np.all(res['contact_ok_L']))}")
    title = f"{KNEE} on the left toe, push dq6 = {PUSH['dq6']} rad/s, LQR"
    files = [plotting.plot_run(res, out / "toe_balance.png", title=title, reference=start, relative_to="toe"),
             plotting.snapshot(res, out / "toe_balance_snapshots.png", knee=KNEE,
                               times=[ti for ti in (0, 0.2, 0.5, 1, 2, T_END) if ti <= t_end], title=title),
             save_csv(res, out / "toe_balance.csv", ("time", "q6", "FxL", "FzL", "xToeL", "xCoPL", "xCoM", "zCoM"))]
    print("pictures:", *(str(f) for f in files), sep="\n  ")
    print(f"done in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
