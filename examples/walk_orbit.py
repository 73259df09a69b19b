"""Walking as a periodic orbit: the computed-torque controller against the periodic LQR of
biped7.orbit on the same gaits (CK and RK knees, 0.3 and 0.5 m/s), on the FMU with contact_auto.

Controllers: the periodic LQR indexed by the state's phase (orbit.lqr, the default: the transverse
design), the same LQR indexed by time (orbit.lqr(index="time")), the computed-torque controller.
Both LQRs with their default stance-foot guard (the feedback scaled down where it would slide the
flat stance foot or roll it off its sole: orbit.StanceGuard, lqr(friction_margin=0.9)).
For each gait and controller: the Floquet multipliers of the closed loop (the step-to-step map's
Jacobian from finite differences of whole steps walked on the FMU, biped7.orbit.step_map), the
decay of the step error after a 1e-3 rad trunk-angle perturbation, the largest mid-step trunk push
(dq6, rad/s, both directions, found by bisection) the robot walks through for 20 steps, and
walking 50 steps with the trunk mass +-20 % in the FMU (the controller's model unchanged).
Writes walk_orbit_table.md and walk_orbit.png (multipliers in the unit circle, push envelope) to
--out (default out/).

Run: .venv/bin/python examples/walk_orbit.py [--quick] [--out DIR] [--cases CK:0.3,RK:0.5]
     [--controllers LQR,computed torque] [--plot-only]
     --quick: the shipped CK gait at 0.4 m/s (examples/data/), the LQR only with short walks (seconds)
"""
import argparse
import time
from pathlib import Path

import numpy as np

from biped7 import gait as G
from biped7 import orbit
from biped7.errors import SimulationError


SHIPPED = Path(__file__).resolve().parent / "data"


def make_gait(knee, v, out):
    """The shipped gait (examples/data/) if there is one for this knee and speed, else one saved in
    ``out`` by an earlier run, else a CI-size optimisation (saved there)."""
    for path in (SHIPPED / f"gait_{knee}_{v}.npz", out / f"gait_{knee}_{v}.npz"):
        if path.exists():
            return G.load(path)
    path = out / f"gait_{knee}_{v}.npz"
    try:
        g = G.optimize(knee, v, degree=4, starts=[0.3], n_grid=21)
    except TypeError:                 # an optimiser without these options
        g = G.optimize(knee, v)
    g.save(path)
    return g


#: the controllers compared: the periodic LQR indexed by the state's phase (orbit.lqr's default), the
#: same design indexed by time (orbit.lqr(index="time")), the computed-torque controller
CONTROLLERS = ("LQR", "LQR time-indexed", "computed torque")


def controllers(g, quick, which=CONTROLLERS):
    out = {}
    if "LQR" in which:
        out["LQR"] = orbit.lqr(g)
    if not quick and "LQR time-indexed" in which:
        out["LQR time-indexed"] = orbit.lqr(g, index="time")
    if not quick and "computed torque" in which:
        out["computed torque"] = "computed-torque"
    return out


def walks_through(g, c, steps, **kw):
    """(walked all the steps and came back to the orbit, the step errors (rad))."""
    try:
        r = G.walk(g, steps, controller=None if c == "computed-torque" else c, progress=False, **kw)
    except (SimulationError, orbit.WalkStopped, RuntimeError):
        return False, np.array([])
    se = G.step_errors(r, g)[:, 1]
    return len(se) >= steps and se[-1] < 1e-2, se


def decay(g, c, steps):
    """|z_k - z*| (max norm, rad and rad/s) at the section of each step after a 1e-3 rad trunk-angle
    perturbation of the orbit's section state z* (the sampled closed loop's fixed point)."""
    law = orbit.ComputedTorqueLaw(g, 1e-3) if c == "computed-torque" else c.law
    dt = 1e-3 if c == "computed-torque" else c.dt
    X, Xd, zs = orbit.fixed_point(g, law, dt=dt, steps=6, tolerance=None)
    w = orbit.Walker(g, dt=dt)
    st = orbit._start_dict(X, Xd)
    st["q6"] += 1e-3
    w.start(st)
    try:
        td = w.walk(law, steps=steps, keep_log=False)
    except (SimulationError, orbit.WalkStopped):
        return np.array([])
    return np.array([np.abs(z - zs[-1]).max() for _, _, z in td])


def push_limit(g, c, steps, sign, iters):
    """Largest |dq6| push (rad/s) at mid-step 3 walked through for ``steps`` steps (bisection)."""
    lo, hi = 0.0, 4.0
    tp = 2.5 * g.period
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        ok, _ = walks_through(g, c, steps, push=(tp, {"dq6": sign * mid}))
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def study(g, name, c, quick):
    t0 = time.time()
    res = {}
    sm = orbit.step_map(g, c, method="fd", dt=None if c == "computed-torque" else c.dt)
    res["multipliers"] = sm.multipliers
    n_decay = 4 if quick else 8
    res["decay"] = decay(g, c, n_decay)
    steps_push = 3 if quick else 20
    iters = 2 if quick else 5
    res["push"] = (push_limit(g, c, steps_push, +1, iters), push_limit(g, c, steps_push, -1, iters))
    n_mass = 3 if quick else 50
    res["mass"] = []
    for f in (0.8, 1.2):
        ok, se = walks_through(g, c, n_mass, params={"m3": f * g.params["m3"]})
        res["mass"].append((bool(ok), float(se[-1]) if len(se) else float("nan")))
    res["seconds"] = time.time() - t0
    return res


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(14, 5.5), gridspec_kw={"wspace": 0.9})
    # the multipliers lie deep inside the unit circle: their moduli on a log scale (the circle |lambda|
    # = 1 and the goal 0.5 as lines)
    ax1.axhline(1.0, color="k", lw=0.8, label="|lambda| = 1 (unit circle)")
    ax1.axhline(0.5, color="k", ls=":", lw=0.8, label="|lambda| = 0.5")
    styles = {"LQR": ("o", "-"), "LQR time-indexed": ("s", ":"), "computed torque": ("x", "--")}
    for (gname, cname), r in sorted(results.items()):
        lam = np.sort(np.abs(r["multipliers"]))[::-1]
        m, ls = styles[cname]
        ax1.semilogy(np.arange(1, len(lam) + 1), np.maximum(lam, 1e-16), marker=m, ls=ls, lw=0.8, ms=5,
                     label=f"{gname} {cname}")
    ax1.set_xlabel("multiplier (largest modulus first)")
    ax1.set_ylabel("|lambda|")
    ax1.set_ylim(1e-16, 10)
    ax1.set_title("Floquet multipliers of the closed loop\n(FMU, finite differences of whole steps)", fontsize=10)
    ax1.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    gaits = sorted({g for g, _ in results})
    x = np.arange(len(gaits))
    names = [c for c in ("computed torque", "LQR time-indexed", "LQR") if any(k[1] == c for k in results)]
    wbar = 0.8 / max(1, len(names))
    colors = {"computed torque": "tab:orange", "LQR time-indexed": "tab:gray", "LQR": "tab:blue"}
    for k, cname in enumerate(names):
        fwd = [results.get((g, cname), {}).get("push", (np.nan, np.nan))[0] for g in gaits]
        back = [results.get((g, cname), {}).get("push", (np.nan, np.nan))[1] for g in gaits]
        xs = x + (k - (len(names) - 1) / 2) * wbar
        ax2.bar(xs, fwd, 0.95 * wbar, color=colors[cname], label=f"{cname}, dq6 > 0")
        ax2.bar(xs, [-b for b in back], 0.95 * wbar, color=colors[cname], alpha=0.5, label=f"{cname}, dq6 < 0")
    ax2.axhline(0, color="k", lw=0.8)
    ax2.set_xticks(x)
    ax2.set_xticklabels(gaits)
    ax2.set_ylabel("largest mid-step trunk push walked through (dq6, rad/s)")
    ax2.set_title("push envelope (20 steps after the push)", fontsize=10)
    ax2.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one gait, the LQR only, short walks")
    ap.add_argument("--out", default="out", help="output folder")
    ap.add_argument("--cases", default=None, help="e.g. CK:0.3,RK:0.5 (default: CK and RK at 0.3 and 0.5 m/s)")
    ap.add_argument("--plot-only", action="store_true", help="the table and picture from the saved results in --out")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS), help="which controllers (comma-separated)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.plot_only:
        return finish(load_results(out), out)
    cases = [("CK", 0.4)] if args.quick else [("CK", 0.3), ("CK", 0.5), ("RK", 0.3), ("RK", 0.5)]
    if args.cases:
        cases = [(c.split(":")[0], float(c.split(":")[1])) for c in args.cases.split(",")]
    results = {}
    for knee, v in cases:
        g = make_gait(knee, v, out)
        gname = f"{knee} {v} m/s"
        for cname, c in controllers(g, args.quick, args.controllers.split(",")).items():
            r = study(g, gname, c, args.quick)
            results[gname, cname] = r
            save_result(out, gname, cname, r)
            print(row(gname, cname, r), f"[{r['seconds']:.0f} s]", flush=True)
    finish(load_results(out) if args.cases else results, out)


def row(gname, cname, r):
    se = r["decay"]
    pick = ", ".join(f"{se[i]:.1e}" for i in (0, 1, 3, len(se) - 1) if i < len(se)) if len(se) else "fell"
    mass = " / ".join((f"walks, {m[1]:.1e}" if m[0] else "falls") for m in r["mass"])
    return (f"| {gname} | {cname} | {abs(r['multipliers'][0]):.3g} | {pick} | "
            f"{r['push'][0]:.2f} / {r['push'][1]:.2f} | {mass} |")


def save_result(out, gname, cname, r):
    import json
    d = {"gait": gname, "controller": cname, "multipliers": [[float(v.real), float(v.imag)] for v in r["multipliers"]],
         "decay": [float(v) for v in r["decay"]], "push": list(map(float, r["push"])),
         "mass": [list(m) for m in r["mass"]],
         "seconds": r["seconds"]}
    name = f"walk_orbit_{gname.replace(' ', '_').replace('/', '')}_{cname.replace(' ', '_')}.json"
    (out / name).write_text(json.dumps(d))


def load_results(out):
    import json
    res = {}
    for f in sorted(out.glob("walk_orbit_*.json")):
        d = json.loads(f.read_text())
        res[d["gait"], d["controller"]] = {"multipliers": np.array([complex(a, b) for a, b in d["multipliers"]]),
                                           "decay": np.array(d["decay"]), "push": tuple(d["push"]),
                                           "mass": [tuple(m) for m in d["mass"]], "seconds": d["seconds"]}
    return res


def finish(results, out):
    rows = ["| gait | controller | largest multiplier | distance to the orbit after 1e-3 rad on q6 (steps 1, 2, 4, last) | "
            "largest dq6 push walked through, + / - (rad/s) | trunk mass -20 % / +20 % (last step error, rad) |",
            "|---|---|---|---|---|---|"]
    for (gname, cname), r in sorted(results.items()):
        rows.append(row(gname, cname, r))
    table = "\n".join(rows)
    (out / "walk_orbit_table.md").write_text(table + "\n")
    print(table)
    print(plot(results, out / "walk_orbit.png"))





if __name__ == "__main__":
    main()
