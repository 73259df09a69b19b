"""Minimum-torque walking, CK against RK knees, at the paper's low speeds (issues 9 and 16).

For each knee and speed 0.2 .. 0.6 m/s: the periodic single-support gait of least
C = (1/d) int Gamma^T Gamma dt (biped7.gait.libraries over 0.1-0.6 m/s: the direct transcription with
IPOPT, the problem's minimum, each speed continued from its neighbours and seeded with the other knee's
gait), and its own optimisation with the knee torques referred to the joint (cost='joint': c Gamma2,
c Gamma5, c = r1/(r1 + r2) for RK). Printed and written to OUT/gait_table.md:
both costs, the mechanical cost of transport, peak torques, step length and period; RK against CK
(OUT/gait_ratios.md); plots in OUT: cost against speed (also docs/gait_cost_vs_speed.png on a full
run), one step (angles, torques, ground reaction) for both knees, a stick-figure strip; on a full run
also the cost under mesh refinement (OUT/gait_convergence.md) and the old optimiser (Bezier degree 5,
SLSQP) against the new one on one case (OUT/gait_methods.md).

Run: .venv/bin/python examples/gait_ck_vs_rk.py [--quick] [--out DIR]
(--quick: one speed per knee on a coarse mesh, a few seconds.)
"""
import argparse
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from biped7 import gait as G  # noqa: E402
from biped7 import plotting  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KNEES = ("CK", "RK")
JOINTS = ("ankle L", "knee L", "hip L", "hip R", "knee R", "ankle R")
SPEEDS = (0.2, 0.3, 0.4, 0.5, 0.6)
MESH = {}                     # optimize options (set in main: coarse for --quick)
OUT = ROOT / "out"


def joint_cost(g):
    """C with the knee torques referred to the knee joint (c Gamma2, c Gamma5) of this gait."""
    return g.costs["joint"]


def table(gaits, joint):
    head = ("| knee | v (m/s) | C (N²m²s/m) | C, knee torque at the joint | min of C at the joint | CoT | d (m) "
            "| T (s) | peak \\|Γ\\| ankle/knee/hip stance | peak \\|Γ\\| hip/knee/ankle swing (N.m) | time (s) |")
    lines = [head, "|" + "---|" * 11]
    for (knee, v), g in sorted(gaits.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        pk = g.peak_torques
        gj = joint.get((knee, v))
        lines.append(f"| {knee} | {v:.2f} | {g.cost:.2f} | {joint_cost(g):.2f} | "
                     f"{gj.cost if gj else float('nan'):.2f} | {g.cost_of_transport:.4f} | "
                     f"{g.step_length:.3f} | {g.period:.3f} | {pk[0]:.1f} / {pk[1]:.1f} / {pk[2]:.1f} | "
                     f"{pk[3]:.1f} / {pk[4]:.1f} / {pk[5]:.1f} | {g.solve_time:.1f} |")
    return "\n".join(lines)


def ratios(gaits, joint, speeds):
    rows = ["| v (m/s) | C_RK / C_CK (motor torques) | C_RK / C_CK (knee torque at the joint, each optimised) |",
            "|---|---|---|"]
    for v in speeds:
        if ("CK", v) in gaits and ("RK", v) in gaits:
            rj = (joint[("RK", v)].cost / joint[("CK", v)].cost) if ("RK", v) in joint and ("CK", v) in joint \
                else float("nan")
            rows.append(f"| {v:.2f} | {gaits['RK', v].cost / gaits['CK', v].cost:.3f} | {rj:.3f} |")
    return "\n".join(rows)


def plot_costs(gaits, joint, speeds, path):
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    for knee, mk, col in zip(KNEES, ("o-", "s-"), ("tab:blue", "tab:orange")):
        v = [s for s in speeds if (knee, s) in gaits]
        axs[0].plot(v, [gaits[knee, s].cost for s in v], mk, color=col, label=f"{knee}, motor torques")
        vj = [s for s in speeds if (knee, s) in joint]
        if knee == "RK":
            axs[0].plot(vj, [joint[knee, s].cost for s in vj], "s:", color=col, alpha=0.8,
                        label="RK, knee torque at the joint (c Γ), optimised")
        axs[1].plot(v, [gaits[knee, s].cost_of_transport for s in v], mk, color=col, label=knee)
    axs[0].set_ylabel("C = (1/d) ∫ Γ·Γ dt  (N² m² s / m)")
    axs[1].set_ylabel("mechanical cost of transport")
    axs[0].set_title("minimum-torque gaits (IPOPT, converged mesh)", fontsize=10)
    for ax in axs:
        ax.set_xlabel("speed (m/s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    return plotting._save(fig, path)


def plot_step(gaits, v):
    # one y scale per row (CK and RK side by side compare at a glance), legends outside the data
    fig, axs = plt.subplots(3, 2, figsize=(12.5, 9), sharex=True, sharey="row")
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
        axs[r, 1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return plotting._save(fig, OUT / f"gait_step_{v:.1f}.png")


def plot_strip(gaits, v):
    fig, axs = plt.subplots(1, 2, figsize=(11, 7))
    for ax, knee in zip(axs, KNEES):
        g = gaits.get((knee, v))
        if g is None:
            continue
        res = g.result()
        for k, i in enumerate(np.linspace(0, len(res) - 1, 7).astype(int)):
            plotting.StickFigure(ax, res[i], alpha=0.3 + 0.7 * k / 6, show_com=False, lw=2)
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
    """The old optimiser (Bezier degree 5, SLSQP with finite differences, three starts) against the new
    one (transcription, IPOPT), the same problem."""
    rows = ["| method | C (N²m²s/m) | feasible | smallest margin | time (s) |", "|---|---|---|---|---|"]
    for method in ("slsqp-bezier", "ipopt"):
        t = time.perf_counter()
        g = G.optimize(knee, v, method=method, strict=False)
        el = time.perf_counter() - t
        worst = min(g.margins, key=g.margins.get)
        rows.append(f"| {method} | {g.cost:.2f} | {g.feasible} | {worst} {g.margins[worst]:.2g} | {el:.1f} |")
    return "\n".join(rows)


def convergence(start, meshes=(6, 12, 24, 48)):
    """The minimum under mesh refinement: each mesh started from the previous one's gait and from
    ``start`` (the default mesh's optimum), the cheaper kept: one warm start alone can end in a dearer
    local minimum (RK 0.3 m/s: 24 intervals from the 12-interval gait re-solved from 6 intervals gave
    24.54, from the 12-interval optimum 20.21)."""
    knee, v = start.knee, start.speed
    rows = ["| intervals | unknowns | C (N²m²s/m) | change from the previous mesh | time (s) |", "|---|---|---|---|---|"]
    prev = None
    for n in meshes:
        tries = [G.optimize(knee, v, intervals=n, guess=guess) for guess in ([start] if prev is None else [prev, start])]
        g = min(tries, key=lambda t: t.cost)
        ch = "" if prev is None else f"{100 * (g.cost - prev.cost) / prev.cost:+.3f} %"
        rows.append(f"| {n} | {6 * (n + 5) - 6:d} | {g.cost:.3f} | {ch} | {sum(t.solve_time for t in tries):.1f} |")
        prev = g
    return "\n".join(rows)


def main(argv=None):
    global OUT
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="one speed per knee on a coarse mesh (seconds)")
    ap.add_argument("--out", type=Path, default=ROOT / "out", help="output directory (default: out/)")
    a = ap.parse_args(argv)
    OUT = a.out
    OUT.mkdir(parents=True, exist_ok=True)
    speeds = (0.4,) if a.quick else SPEEDS
    mesh = dict(intervals=6, nodes=3) if a.quick else {}
    gaits, joint = {}, {}
    # both knees' libraries (biped7.gait.libraries: 0.1-0.6 m/s in steps of 0.05, each knee explored on
    # the coarse mesh, each speed solved on the fine mesh, then seeded with the other knee's gaits: the
    # problem has local minima, the cold starts of one speed can end in different ones, a library leaves
    # no speed dearer than what its neighbours and the other knee's gait lead to); the table's speeds
    lib_speeds = speeds if a.quick else tuple(np.round(np.arange(0.1, max(speeds) + 1e-9, 0.05), 10))
    for knee, lib in G.libraries(KNEES, lib_speeds, **mesh).items():
        for v, g in lib.items():
            if v not in speeds:
                continue
            if isinstance(g, G.GaitInfeasible):
                print(f"{knee} {v} m/s: {g}")
            else:
                gaits[knee, v] = g
    # the knee torques referred to the joint (cost='joint'), its own optimisation: RK from the CK design
    # of the same speed and from RK's motor-torque gait, the cheaper kept (CK: c = 1, the same problem)
    bar = tqdm([v for v in speeds if ("CK", v) in gaits], desc="RK, cost='joint'")
    for v in bar:
        ck = gaits["CK", v]
        joint["CK", v] = ck
        tries = []
        for guess in [ck] + ([gaits["RK", v]] if ("RK", v) in gaits else []):
            try:
                tries.append(G.optimize("RK", v, cost="joint", guess=guess, **mesh))
            except G.GaitInfeasible as e:
                print(f"RK {v} m/s, cost='joint' from {guess.knee}: {e}")
        if tries:
            joint["RK", v] = min(tries, key=lambda t: t.cost)
    for g in gaits.values():
        print(g.summary(), f"[{g.solve_time:.1f} s]")
    tab = table(gaits, joint)
    rat = ratios(gaits, joint, speeds)
    print(tab)
    print(rat)
    (OUT / "gait_table.md").write_text(tab + "\n")
    (OUT / "gait_ratios.md").write_text(rat + "\n")
    print(plot_costs(gaits, joint, speeds, OUT / "gait_cost_vs_speed.png"))
    if not a.quick:
        print(plot_costs(gaits, joint, speeds, ROOT / "docs" / "gait_cost_vs_speed.png"))
    print(plot_step(gaits, 0.4))
    print(plot_strip(gaits, 0.4))
    for (knee, v), g in gaits.items():
        g.save(OUT / f"gait_{knee}_{v:.2f}.npz")
    if not a.quick:
        c = convergence(gaits["RK", 0.3])
        print(c)
        (OUT / "gait_convergence.md").write_text(c + "\n")
        m = methods()
        print(m)
        (OUT / "gait_methods.md").write_text(m + "\n")


if __name__ == "__main__":
    main()
