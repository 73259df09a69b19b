"""Walking the optimised gaits on the FMU in closed loop, with the FMU's own contact events
(contact_auto): touchdowns, lift-offs and impacts are decided by the FMU, not scheduled (issue 9).

For CK and RK at two speeds: 20 steps of biped7.gait.walk (feedforward torques of the minimum-torque
gait plus computed-torque feedback, phase from the touchdown events). Pictures in out/: the limit
cycle (joint angle against rate, 20 steps overlaid), the step-to-step periodic error, the contact
modes and events over time, a GIF of walking; out/walk_table.md: steps walked, step-to-step error,
and the robustness runs (trunk push dq6 += 0.3 rad/s mid-step; trunk mass +-10 % in the FMU against
the controller's model).

Run: .venv/bin/python examples/walk.py [--quick]   (reuses out/gaits.pkl of gait_ck_vs_rk.py if there)
"""
import pickle
import sys
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import biped7  # noqa: E402
from biped7 import gait as G  # noqa: E402
from biped7 import plotting  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
QUICK = "--quick" in sys.argv
SPEEDS = (0.4,) if QUICK else (0.3, 0.5)
KNEES = ("CK", "RK")
STEPS = 20
JOINTS = ("ankle L", "knee L", "hip L", "hip R", "knee R", "ankle R")


def gaits_needed():
    cache = OUT / "gaits.pkl"
    have = pickle.load(open(cache, "rb")) if cache.exists() else {}
    out = {}
    for knee in KNEES:
        for v in SPEEDS:
            g = have.get((knee, v))
            if g is None or g.limits != G.DEFAULT_LIMITS:   # optimised with other limits: redo
                print(f"optimising {knee} at {v} m/s ...", flush=True)
                g = G.optimize(knee, v)
            out[knee, v] = g
    return out


def try_walk(g, **kw):
    """walk(); on a failure of the FMU, the rows until then and the reason."""
    t0 = time.perf_counter()
    try:
        r = G.walk(g, STEPS, progress=False, **kw)
        why = ""
    except biped7.SimulationError as e:
        r, why = e.result, e.reason
    return r, why, time.perf_counter() - t0


def fell(r, g):
    return r["zH"].min() < 0.8 * g.X[:, 8].min()


def summary(r, why, g):
    td = getattr(r, "touchdowns", [])
    se = G.step_errors(r, g) if len(td) else np.zeros((0, 3))
    if fell(r, g):
        outcome = f"fell after {len(td)} steps"
    elif why:
        outcome = f"FMU stopped after {len(td)} steps: {why.split(':')[1].strip()[:60]}"
    else:
        outcome = f"walked {len(td)} steps"
    ok = not why and not fell(r, g) and len(td) >= STEPS
    return dict(steps=len(td), ok=ok, outcome=outcome, err_last=se[-1, 1] if len(se) else np.nan,
                err_max=se[:, 1].max() if len(se) else np.nan, why=why, se=se)


def recovery_steps(se, t_event, base):
    """Steps after t_event until the step-to-step position error is back below max(2 x base, 1e-4 rad)
    for good."""
    after = se[se[:, 0] > t_event]
    bad = np.where(after[:, 1] > max(2 * base, 1e-4))[0]
    return 0 if bad.size == 0 else int(bad[-1] + 1)


def plot_limit_cycle(r, g, name):
    fig, axs = plt.subplots(2, 3, figsize=(12, 7))
    t = r["time"]
    d = g.result()        # the designed step on the left foot; on the right foot joint i is joint 7 - i
    for i, ax in enumerate(axs.ravel()):
        ax.plot(r[f"th{i + 1}"], r[f"dth{i + 1}"], lw=0.6, color="tab:blue", alpha=0.7, label="FMU, 20 steps")
        for j in (i + 1, 6 - i):
            ax.plot(d[f"th{j}"], d[f"dth{j}"], "k--", lw=0.8, label="design" if j == i + 1 else None)
        if i == 0:
            ax.legend(fontsize=7)
        ax.set_title(f"{JOINTS[i]} (th{i + 1})", fontsize=10)
        ax.set_xlabel("angle (rad)")
        ax.set_ylabel("rate (rad/s)")
        ax.grid(alpha=0.3)
        ax.plot(r[f"th{i + 1}"][0], r[f"dth{i + 1}"][0], "ko", ms=4)
    fig.suptitle(f"{name}: limit cycle over {STEPS} steps ({t[-1]:.1f} s), closed loop on the FMU")
    return plotting._save(fig, OUT / f"walk_limit_cycle_{name}.png")


def plot_step_errors(cases, path):
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, s in cases.items():
        se = s["se"]
        if len(se):
            ax.semilogy(np.arange(1, len(se) + 1), se[:, 1], "o-", ms=3, label=name)
    ax.set_xlabel("step")
    ax.set_ylabel("max |q - q_design| after touchdown (rad)")
    ax.set_title("step-to-step periodic error")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return plotting._save(fig, path)


def plot_events(r, name):
    fig, axs = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    t = r["time"]
    axs[0].step(t, r["mode_left"], where="post", color=plotting.LEFT, label="mode_left")
    axs[0].step(t, r["mode_right"] + 0.05, where="post", color=plotting.RIGHT, label="mode_right")
    axs[0].set_yticks([0, 1, 2, 3], ["none", "flat", "heel", "toe"])
    axs[0].legend(fontsize=8, loc="upper right")
    ev = r.events
    for what, mk in (("touchdown", "v"), ("lift-off", "^"), ("roll-over", "s")):
        e = ev[ev["what"] == what]
        axs[1].plot(e["time"], e["impulse"], mk, ls="none", label=what)
    axs[1].set_ylabel("corner impulse (N.s)")
    axs[1].set_xlabel("time (s)")
    axs[1].legend(fontsize=8)
    axs[0].set_title(f"{name}: contact modes and the FMU's events")
    for ax in axs:
        ax.grid(alpha=0.3)
    return plotting._save(fig, OUT / f"walk_events_{name}.png")


def main():
    OUT.mkdir(exist_ok=True)
    gaits = gaits_needed()
    rows = ["| case | outcome | step error at the last touchdown (rad) | worst (rad) | recovery |",
            "|---|---|---|---|---|"]
    cases, results = {}, {}
    for (knee, v), g in gaits.items():
        name = f"{knee}_{v:.1f}"
        r, why, el = try_walk(g)
        s = summary(r, why, g)
        cases[name], results[name] = s, r
        rows.append(f"| {knee} {v} m/s, nominal | {s['outcome']} | {s['err_last']:.1e} | {s['err_max']:.1e} | |")
        print(rows[-1], f"[{el:.1f} s]", flush=True)
        base = s["err_last"] if np.isfinite(s["err_last"]) else 1e-3
        tp = 5.5 * g.period          # mid-step of step 6
        for label, kw, t_ev in (("trunk push dq6 += 0.3 rad/s at mid-step 6", {"push": (tp, {"dq6": 0.3})}, tp),
                                ("trunk mass +10 % in the FMU", {"params": {"m3": 1.1 * g.params["m3"]}}, 0.0),
                                ("trunk mass -10 % in the FMU", {"params": {"m3": 0.9 * g.params["m3"]}}, 0.0)):
            r2, why2, el = try_walk(g, **kw)
            s2 = summary(r2, why2, g)
            if "push" in label and len(s2["se"]):
                rec = f"{recovery_steps(s2['se'], t_ev, base)} steps to max(2x nominal, 1e-4 rad)"
            else:
                rec = "model error: the step error settles at the value shown"
            rows.append(f"| {knee} {v} m/s, {label} | {s2['outcome']} | {s2['err_last']:.1e} | "
                        f"{s2['err_max']:.1e} | {rec} |")
            print(rows[-1], f"[{el:.1f} s]", flush=True)
            cases[f"{name} {label.split(' ')[0]} {label.split(' ')[2]}"] = s2
    tab = "\n".join(rows)
    (OUT / "walk_table.md").write_text(tab + "\n")
    print(tab)
    print(plot_step_errors({k: v for k, v in cases.items() if " " not in k}, OUT / "walk_step_errors.png"))
    print(plot_step_errors({k: v for k, v in cases.items() if k.startswith("RK") or k.startswith("CK")},
                           OUT / "walk_step_errors_all.png"))
    for name, r in results.items():
        g = gaits[name.split("_")[0], float(name.split("_")[1])]
        if len(r) > 10:
            print(plot_limit_cycle(r, g, name))
            print(plot_events(r, name))
    name = next(iter(results))
    r, g = results[name], gaits[name.split("_")[0], float(name.split("_")[1])]
    three = r[r["time"] <= 3 * g.period + 1e-9]
    print(plotting.animate(three, OUT / f"walk_{name}.gif", knee=g.knee, params=g.params, fps=20,
                           title=f"{g.knee} walking at {g.speed} m/s on the FMU (contact_auto)"))


if __name__ == "__main__":
    main()
