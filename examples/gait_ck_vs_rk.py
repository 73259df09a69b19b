"""Minimum-torque walking, CK against RK knees, at the paper's low speeds (issue 9).

For each knee and speed 0.2 .. 0.6 m/s: the periodic single-support gait of least
C = (1/d) int Gamma^T Gamma dt (biped7.gait.optimize, SLSQP, several starts). Printed and written to
out/gait_table.md: C, the mechanical cost of transport, peak torques, step length and period; plots
in out/: cost against speed, one step (angles, torques, ground reaction) for both knees, a stick-figure
strip; and the paper's simplex with penalties against SLSQP on one case (out/gait_methods.md).

Run: .venv/bin/python examples/gait_ck_vs_rk.py [--quick]
"""
import sys
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from biped7 import gait as G  # noqa: E402
from biped7 import plotting  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
QUICK = "--quick" in sys.argv
SPEEDS = (0.2, 0.4, 0.6) if QUICK else (0.2, 0.3, 0.4, 0.5, 0.6)
KNEES = ("CK", "RK")
JOINTS = ("ankle L", "knee L", "hip L", "hip R", "knee R", "ankle R")


def joint_cost(g):
    """C with the knee motor torques referred to the knee joint (c Gamma2, c Gamma5; c = r1/(r1 + r2)
    for RK, 1 for CK): what C would be with a knee gear that removes the RK transmission's factor."""
    from scipy.integrate import simpson
    c = g.params["r1"] / (g.params["r1"] + g.params["r2"]) if g.knee == "RK" else 1.0
    Gj = g.Gamma.copy()
    Gj[:, [1, 4]] *= c
    return simpson((Gj ** 2).sum(axis=1), x=g.time) / g.step_length


def table(gaits):
    head = ("| knee | v (m/s) | C (N²m²s/m) | C, knee torque at the joint | CoT | d (m) | T (s) "
            "| peak \\|Γ\\| ankle/knee/hip stance | peak \\|Γ\\| hip/knee/ankle swing (N.m) | time (s) |")
    lines = [head, "|" + "---|" * 10]
    for (knee, v), g in sorted(gaits.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        pk = g.peak_torques
        lines.append(f"| {knee} | {v:.1f} | {g.cost:.1f} | {joint_cost(g):.1f} | {g.cost_of_transport:.4f} | "
                     f"{g.step_length:.3f} | {g.period:.3f} | {pk[0]:.1f} / {pk[1]:.1f} / {pk[2]:.1f} | "
                     f"{pk[3]:.1f} / {pk[4]:.1f} / {pk[5]:.1f} | {g.solve_time:.0f} |")
    return "\n".join(lines)


def plot_costs(gaits):
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    for knee, mk in zip(KNEES, ("o-", "s--")):
        v = [s for s in SPEEDS if (knee, s) in gaits]
        axs[0].plot(v, [gaits[knee, s].cost for s in v], mk, label=knee)
        if knee == "RK":
            axs[0].plot(v, [joint_cost(gaits[knee, s]) for s in v], "s:", color="tab:orange", alpha=0.7,
                        label="RK, knee torque at the joint (c Γ)")
        axs[1].plot(v, [gaits[knee, s].cost_of_transport for s in v], mk, label=knee)
    axs[0].set_ylabel("C = (1/d) ∫ Γ·Γ dt  (N² m² s / m)")
    axs[1].set_ylabel("mechanical cost of transport")
    for ax in axs:
        ax.set_xlabel("speed (m/s)")
        ax.grid(alpha=0.3)
        ax.legend()
    return plotting._save(fig, OUT / "gait_cost_vs_speed.png")


def plot_step(gaits, v):
    fig, axs = plt.subplots(3, 2, figsize=(11, 9), sharex="col")
    for c, knee in enumerate(KNEES):
        g = gaits.get((knee, v))
        if g is None:
            continue
        s = g.time / g.period
        for i in range(7):
            axs[0, c].plot(s, g.X[:, i], label=f"q{i}")
        for i in range(6):
            axs[1, c].plot(s, g.Gamma[:, i], label=JOINTS[i])
        axs[2, c].plot(s, g.F[:, 0], label="Fx (N)")
        axs[2, c].plot(s, g.F[:, 1], label="Fz (N)")
        axs[2, c].plot(s, 100 * g.F[:, 2], label="100 x My (N.m)")
        axs[0, c].set_title(f"{knee}, {v} m/s: d = {g.step_length:.3f} m, T = {g.period:.3f} s, "
                            f"C = {g.cost:.1f}", fontsize=10)
        axs[2, c].set_xlabel("phase t / T")
    axs[0, 0].set_ylabel("angle (rad)")
    axs[1, 0].set_ylabel("torque (N.m)")
    axs[2, 0].set_ylabel("stance ground reaction")
    for ax in axs.ravel():
        ax.grid(alpha=0.3)
    for r in range(3):
        axs[r, 1].legend(fontsize=7, ncol=2, loc="upper right")
    return plotting._save(fig, OUT / f"gait_step_{v:.1f}.png")


def plot_strip(gaits, v):
    fig, axs = plt.subplots(1, 2, figsize=(11, 7))
    for ax, knee in zip(axs, KNEES):
        g = gaits.get((knee, v))
        if g is None:
            continue
        res = g.result()
        core = plotting._core(knee, g.params)
        # two steps: the second is the first relabelled (legs swap colours) and moved by d
        for k, i in enumerate(np.linspace(0, len(res) - 1, 7).astype(int)):
            plotting.StickFigure(ax, core, res[i], alpha=0.3 + 0.7 * k / 6, show_com=False, lw=2)
        ax.plot(res["xCoM"], res["zCoM"], "k:", lw=1)
        ax.plot(res["xHeelR"], res["zHeelR"], color=plotting.RIGHT, lw=0.8)
        ax.plot(res["xToeR"], res["zToeR"], color=plotting.RIGHT, lw=0.8, ls="--")
        ax.axhline(0, color="0.5", lw=1)
        ax.set_aspect("equal")
        ax.set_xlim(-g.step_length - 0.2, g.step_length + 0.35)
        ax.set_ylim(-0.03, 1.3)
        ax.set_title(f"{knee} at {v} m/s: one step on the left foot (blue)\nswing heel (-) and toe (--) paths",
                     fontsize=10)
    return plotting._save(fig, OUT / f"gait_strip_{v:.1f}.png")


def methods(knee="RK", v=0.4):
    """SLSQP (gradients, constraints exact) against the simplex with penalties, same starts."""
    rows = ["| method | C (N²m²s/m) | feasible | worst margin | time (s) |", "|---|---|---|---|---|"]
    for method in ("slsqp", "nelder-mead"):
        t = time.perf_counter()
        g = G.optimize(knee, v, method=method, strict=False, maxfev=20000)
        el = time.perf_counter() - t
        worst = min(g.scaled_margins, key=g.scaled_margins.get)
        rows.append(f"| {method} | {g.cost:.1f} | {g.feasible} | {worst} {g.margins[worst]:.2g} | {el:.1f} |")
    return "\n".join(rows)


def main():
    OUT.mkdir(exist_ok=True)
    gaits = {}
    bar = tqdm([(k, v) for v in SPEEDS for k in KNEES], desc="gaits")
    for knee, v in bar:
        bar.set_postfix_str(f"{knee} {v} m/s")
        try:
            gaits[knee, v] = G.optimize(knee, v)
        except G.GaitInfeasible as e:
            print(f"{knee} {v} m/s: {e}")
    for g in gaits.values():
        print(g.summary(), f"[{g.solve_time:.1f} s]")
    tab = table(gaits)
    print(tab)
    (OUT / "gait_table.md").write_text(tab + "\n")
    print(plot_costs(gaits))
    print(plot_step(gaits, 0.4))
    print(plot_strip(gaits, 0.4))
    import pickle
    with open(OUT / "gaits.pkl", "wb") as f:
        pickle.dump({k: g for k, g in gaits.items()}, f)
    if not QUICK:
        m = methods()
        print(m)
        (OUT / "gait_methods.md").write_text(m + "\n")


if __name__ == "__main__":
    main()
