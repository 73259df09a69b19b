"""Walking the optimised gaits on the FMU in closed loop, with the FMU's own contact events
(contact_auto): touchdowns, lift-offs and impacts are decided by the FMU, not scheduled (issue 9).

Full run: for CK and RK at 0.3 and 0.5 m/s, 20 steps of biped7.gait.walk with the periodic LQR along
the gait's orbit (biped7.orbit.lqr: feedforward torques of the minimum-torque gait plus gains from
the periodic Riccati recursion of the transverse linearisation through the impact, the schedule read
at the state's phase, the hip's position over the stance ankle: both laws are far inside the unit
circle, the LQR walks about 10x faster than the computed torque and, with its stance-foot guard
(the feedback scaled so the stance foot stays in the friction cone and its CoP on the sole), walks
through 2.3-5.2x its mid-step trunk pushes: README's orbit table), and the robustness
runs (trunk push dq6 += 0.3 rad/s mid-step; trunk mass +-10 % in the FMU against the controller's
model). The gaits come from out/gaits.pkl of gait_ck_vs_rk.py or from the .npz gaits of an earlier run
in the output folder, else they are optimised (1-3 minutes each, said before it starts).
Quick run (--quick, what ./build.sh demo and the tests run, about 30 s): the shipped CK and RK gaits
at 0.4 m/s (examples/data/gait_*_0.4.npz, written by examples/data/make_gaits.py), 6 steps each,
nominal only; no optimisation.

Out: walk_table.md (steps walked, step-to-step error, robustness), walk_limit_cycle_<knee>_<v>.png
(joint angle against rate, every step overlaid), walk_step_errors.png (the step-to-step periodic
error), walk_events_<knee>_<v>.png (contact modes and events), walk_<knee>_<v>.gif (every step walked),
walk_<knee>_<v>.csv (time, xH, zH, mode_left, mode_right of the nominal walks).

Run: .venv/bin/python examples/walk.py [--quick] [--out DIR]
"""
import argparse
import pickle
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402

import biped7  # noqa: E402
from biped7 import gait as G  # noqa: E402
from biped7 import orbit, plotting  # noqa: E402

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "out"
SHIPPED = HERE / "data"          # gait_CK_0.4.npz, gait_RK_0.4.npz
KNEES = ("CK", "RK")
JOINTS = ("ankle L", "knee L", "hip L", "hip R", "knee R", "ankle R")


def label(knee, v):
    return f"{knee} {v:g} m/s"


def shipped_gaits():
    """The gaits shipped with the examples (quick run)."""
    return {(k, 0.4): G.load(SHIPPED / f"gait_{k}_0.4.npz") for k in KNEES}


def gaits_needed(out, speeds):
    """The gaits of the full run: from out/gaits.pkl (gait_ck_vs_rk.py), or saved in ``out`` by an
    earlier run, else optimised (and saved there)."""
    cache = out / "gaits.pkl"
    have = pickle.load(open(cache, "rb")) if cache.exists() else {}
    found = {}
    for knee in KNEES:
        for v in speeds:
            g = have.get((knee, v))
            saved = out / f"gait_{knee}_{v:.1f}.npz"
            if g is None and saved.exists():
                g = G.load(saved)
            if g is None or g.limits != G.DEFAULT_LIMITS:   # optimised with other limits: redo
                print(f"optimising {label(knee, v)} (1-3 minutes) ...", flush=True)
                g = G.optimize(knee, v, progress=True)
                g.save(saved)
            found[knee, v] = g
    return found


def try_walk(g, steps, **kw):
    """walk() (a progress bar when it takes more than 2 s); on a failure of the FMU, the rows until
    then and the reason."""
    t0 = time.perf_counter()
    try:
        r = G.walk(g, steps, **kw)
        why = ""
    except biped7.SimulationError as e:
        r, why = e.result, e.reason
    return r, why, time.perf_counter() - t0


def fell(r, g):
    return r["zH"].min() < 0.8 * g.X[:, 8].min()


def summary(r, why, g, steps):
    td = getattr(r, "touchdowns", [])
    se = G.step_errors(r, g) if len(td) else np.zeros((0, 3))
    if fell(r, g):
        outcome = f"fell after {len(td)} steps"
    elif why:
        outcome = f"FMU stopped after {len(td)} steps: {why.split(':')[1].strip()[:60]}"
    else:
        outcome = f"walked {len(td)} steps"
    ok = not why and not fell(r, g) and len(td) >= steps
    return dict(steps=len(td), ok=ok, outcome=outcome, err_last=se[-1, 1] if len(se) else np.nan,
                err_max=se[:, 1].max() if len(se) else np.nan, why=why, se=se)


def recovery_steps(se, t_event, base):
    """Steps after t_event until the step-to-step position error is back below max(2 x base, 1e-4 rad)
    for good."""
    after = se[se[:, 0] > t_event]
    bad = np.where(after[:, 1] > max(2 * base, 1e-4))[0]
    return 0 if bad.size == 0 else int(bad[-1] + 1)


def plot_limit_cycle(r, g, name, out):
    fig, axs = plt.subplots(2, 3, figsize=(12, 7))
    t = r["time"]
    d = g.result()        # the designed step on the left foot; on the right foot joint i is joint 7 - i
    for i, ax in enumerate(axs.ravel()):
        ax.plot(r[f"th{i + 1}"], r[f"dth{i + 1}"], lw=0.6, color="tab:blue", alpha=0.7, label=f"FMU, {len(r.touchdowns)} steps")
        for j in (i + 1, 6 - i):
            ax.plot(d[f"th{j}"], d[f"dth{j}"], "k--", lw=0.8, label="design" if j == i + 1 else None)
        if i == 0:
            ax.legend(fontsize=7)
        ax.set_title(f"{JOINTS[i]} (th{i + 1})", fontsize=10)
        ax.set_xlabel("angle (rad)")
        ax.set_ylabel("rate (rad/s)")
        ax.grid(alpha=0.3)
        ax.plot(r[f"th{i + 1}"][0], r[f"dth{i + 1}"][0], "ko", ms=4)
    fig.suptitle(f"{label(g.knee, g.speed)}: limit cycle over {len(r.touchdowns)} steps ({t[-1]:.1f} s), "
                 "closed loop on the FMU")
    return plotting._save(fig, out / f"walk_limit_cycle_{name}.png")


def plot_step_errors(cases, path):
    fig, ax = plt.subplots(figsize=(9, 4))
    for name, s in cases.items():
        se = s["se"]
        if len(se):
            ax.semilogy(np.arange(1, len(se) + 1), se[:, 1], "o-", ms=3, label=name)
    ax.set_xlabel("step")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("max |q - q_design| after touchdown (rad)")
    ax.set_title("step-to-step periodic error")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return plotting._save(fig, path)


def plot_events(r, g, name, out):
    fig, axs = plt.subplots(2, 1, figsize=(11, 5), sharex=True)
    t = r["time"]
    axs[0].step(t, r["mode_left"], where="post", color=plotting.LEFT, label="mode_left")
    axs[0].step(t, r["mode_right"] + 0.05, where="post", color=plotting.RIGHT, label="mode_right")
    axs[0].set_yticks([0, 1, 2, 3], ["none", "flat", "heel", "toe"])
    axs[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ev = r.events
    for what, mk in (("touchdown", "v"), ("lift-off", "^"), ("roll-over", "s")):
        e = ev[ev["what"] == what]
        axs[1].plot(e["time"], e["impulse"], mk, ls="none", label=what)
    axs[1].set_ylabel("corner impulse (N.s)")
    axs[1].set_xlabel("time (s)")
    axs[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axs[0].set_title(f"{label(g.knee, g.speed)}: contact modes and the FMU's events")
    for ax in axs:
        ax.grid(alpha=0.3)
    return plotting._save(fig, out / f"walk_events_{name}.png")


def save_csv(r, path):
    cols = ("time", "xH", "zH", "mode_left", "mode_right")
    np.savetxt(path, np.column_stack([r[c] for c in cols]), delimiter=",", header=",".join(cols), comments="")
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="the shipped 0.4 m/s gaits, 6 steps each, no robustness runs (about 30 s; the demo and the tests)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the pictures and tables (default: out/)")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    steps = 6 if args.quick else 20
    gaits = shipped_gaits() if args.quick else gaits_needed(out, (0.3, 0.5))
    print(f"walking {len(gaits)} gaits {steps} steps each on the FMU (contact_auto)"
          + ("" if args.quick else ", then a push and a trunk mass of +-10 % each (20-60 s per walk)"), flush=True)
    rows = ["| case | outcome | step error at the last touchdown (rad) | worst (rad) | recovery |",
            "|---|---|---|---|---|"]
    cases, results = {}, {}
    files = []
    for (knee, v), g in gaits.items():
        name = f"{knee}_{v:.1f}"
        t0 = time.perf_counter()
        ctrl = orbit.lqr(g)
        print(f"{label(knee, v)}: {ctrl} [{time.perf_counter() - t0:.1f} s]", flush=True)
        r, why, el = try_walk(g, steps, controller=ctrl)
        s = summary(r, why, g, steps)
        cases[label(knee, v)], results[name] = s, r
        rows.append(f"| {label(knee, v)}, nominal | {s['outcome']} | {s['err_last']:.1e} | {s['err_max']:.1e} | |")
        print(rows[-1], f"[{el:.1f} s]", flush=True)
        files.append(save_csv(r, out / f"walk_{name}.csv"))
        if args.quick:
            continue
        base = s["err_last"] if np.isfinite(s["err_last"]) else 1e-3
        tp = 5.5 * g.period          # mid-step of step 6
        for what, short, kw, t_ev in (
                ("trunk push dq6 += 0.3 rad/s at mid-step 6", "push", {"push": (tp, {"dq6": 0.3})}, tp),
                ("trunk mass +10 % in the FMU", "trunk +10 %", {"params": {"m3": 1.1 * g.params["m3"]}}, 0.0),
                ("trunk mass -10 % in the FMU", "trunk -10 %", {"params": {"m3": 0.9 * g.params["m3"]}}, 0.0)):
            r2, why2, el = try_walk(g, steps, controller=ctrl, **kw)
            s2 = summary(r2, why2, g, steps)
            if "push" in what and len(s2["se"]):
                rec = f"{recovery_steps(s2['se'], t_ev, base)} steps to max(2x nominal, 1e-4 rad)"
            else:
                rec = "model error: the step error settles at the value shown"
            rows.append(f"| {label(knee, v)}, {what} | {s2['outcome']} | {s2['err_last']:.1e} | "
                        f"{s2['err_max']:.1e} | {rec} |")
            print(rows[-1], f"[{el:.1f} s]", flush=True)
            cases[f"{label(knee, v)}, {short}"] = s2
    tab = "\n".join(rows)
    (out / "walk_table.md").write_text(tab + "\n")
    files.append(out / "walk_table.md")
    print(tab)
    files.append(plot_step_errors({k: v for k, v in cases.items() if "," not in k}, out / "walk_step_errors.png"))
    if not args.quick:
        files.append(plot_step_errors(cases, out / "walk_step_errors_all.png"))
    for (knee, v), g in gaits.items():
        r = results[f"{knee}_{v:.1f}"]
        if len(r) > 10:
            files.append(plot_limit_cycle(r, g, f"{knee}_{v:.1f}", out))
            files.append(plot_events(r, g, f"{knee}_{v:.1f}", out))
    # the GIF of the RK walk (the first speed): every step walked
    (knee, v), g = next((kv for kv in gaits.items() if kv[0][0] == "RK"))
    r = results[f"{knee}_{v:.1f}"]
    files.append(plotting.animate(r, out / f"walk_{knee}_{v:.1f}.gif", fps=20,
                                  title=f"{label(knee, v)}, {len(r.touchdowns)} steps on the FMU (contact_auto)"))
    print("wrote:", *(str(f) for f in files), sep="\n  ")


if __name__ == "__main__":
    main()
