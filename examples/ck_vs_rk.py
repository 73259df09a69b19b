"""CK against RK knees: the same one-leg posture (same joint angles of the lifted leg, CoM above the
middle of the sole), the same LQR weights and the same trunk push, on the nonlinear FMU.

Printed: the torque cost J = integral of sum_i Gamma_i^2 dt (N^2.m^2.s) over the run, the part of it
spent on the feedback (Gamma - Gamma_eq), and the peak |Gamma_i| per joint (N.m).

Out: ck_vs_rk_torques.png, ck_vs_rk.md (the printed table).
Run: .venv/bin/python examples/ck_vs_rk.py [--quick] [--out DIR]   (--quick: 1 s of closed loop instead of 3)
"""
import argparse
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import biped7  # noqa: E402
from biped7 import poses  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
PUSH = {"dq6": 0.5}
T_END = 3.0
JOINTS = ("ankle L", "knee L", "hip L", "hip R", "knee R", "ankle R")


def run(knee, t_end):
    mode = dict(knee=knee, contact_left="flat", contact_right="none")
    start = poses.one_leg_stance(knee)
    ctrl = biped7.lqr(start, **mode)
    res = biped7.simulate(t_end, start={**start, **PUSH}, torques=ctrl, **mode)
    G = np.column_stack([res[f"Gamma{i}"] for i in range(1, 7)])
    t = res["time"]
    dt = np.diff(t)
    # torques are held over each step: the integral is a left Riemann sum, exact for the ZOH
    cost = float(np.sum((G[:-1] ** 2).sum(axis=1) * dt))
    fb = float(np.sum(((G[:-1] - ctrl.Gamma_eq) ** 2).sum(axis=1) * dt))
    return dict(res=res, G=G, cost=cost, feedback_cost=fb, peak=np.abs(G).max(axis=0),
                Gamma_eq=ctrl.Gamma_eq, err=max(abs(res[n][-1] - start[n]) for n in biped7.X_NAMES[:7]))


def table(r, t_end):
    """The comparison as a markdown table: one row per quantity, columns CK, RK, unit."""
    rows = [f"push dq6 = {PUSH['dq6']} rad/s on one flat foot, LQR (default weights), {t_end:g} s", "",
            "| quantity | CK | RK | unit |", "|---|---|---|---|",
            f"| J = int sum Gamma_i^2 dt | {r['CK']['cost']:.1f} | {r['RK']['cost']:.1f} | N^2.m^2.s |",
            f"| feedback part of J | {r['CK']['feedback_cost']:.2f} | {r['RK']['feedback_cost']:.2f} | N^2.m^2.s |"]
    for i, j in enumerate(JOINTS):
        rows.append(f"| peak \\|Gamma{i + 1}\\| ({j}) | {r['CK']['peak'][i]:.2f} | {r['RK']['peak'][i]:.2f} | N.m |")
    for i, j in enumerate(JOINTS):
        rows.append(f"| Gamma_eq{i + 1} ({j}) | {r['CK']['Gamma_eq'][i]:.2f} | {r['RK']['Gamma_eq'][i]:.2f} | N.m |")
    rows.append(f"| final angle error | {r['CK']['err']:.1e} | {r['RK']['err']:.1e} | rad |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1 s of closed loop instead of 3 (what the tests run)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the picture and the table (default: out/)")
    args = ap.parse_args(argv)
    out, t_end = args.out, (1.0 if args.quick else T_END)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    r = {k: run(k, t_end) for k in ("CK", "RK")}
    tab = table(r, t_end)
    print(tab)
    (out / "ck_vs_rk.md").write_text(tab + "\n")
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, knee in zip(axs, ("CK", "RK")):
        res = r[knee]["res"]
        for i in range(6):
            ax.plot(res["time"], r[knee]["G"][:, i], label=f"Gamma{i + 1} ({JOINTS[i]})")
        ax.set_ylabel(f"{knee} torque (N.m)")
    axs[0].legend(ncol=3, fontsize=8)
    axs[1].set_xlabel("time (s)")
    axs[0].set_title(f"same posture and push dq6 = {PUSH['dq6']} rad/s: CK vs RK")
    fig.tight_layout()
    path = out / "ck_vs_rk_torques.png"
    fig.savefig(path, dpi=100)
    print(f"\nwrote:\n  {path}\n  {out / 'ck_vs_rk.md'}")
    print(f"done in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
