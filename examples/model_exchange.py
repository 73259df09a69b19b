"""Model Exchange in an FMI importer: the FMU's impact-rich drops under fmpy's CVode against Co-Simulation.

Most FMI tools (OpenModelica, Dymola, Simulink) integrate an FMU's Model Exchange interface with their own
solver, which knows nothing of the contacts: the FMU gives derivatives (the constrained dynamics with
Baumgarte stabilisation) and event indicators (corner heights, normal and friction margins), the importer
locates the events and calls fmi2NewDiscreteStates, where the FMU applies the impacts and switches the
contact modes. This script does what such a tool does, with fmpy's CVode, on the two runs of issue 15
(zero torques, contact_auto, both feet free at the start, 1 s): "drop", the default pose with its lowest
corner 5 cm up (landing, the feet sliding apart, roll-overs, sticking again), and "tilted", RK, zH = 0.9,
q0 = 0.05, q5 = -0.03, dxH = 0.2 (toe landings, lift-offs, slips: 40 events). Each run is integrated at
several relative tolerances and compared with Co-Simulation (the FMU's own DOPRI5 with projection, 1 ms
steps): the event instants and the final state.

What it shows: both interfaces give the same events, and the difference falls in proportion to the
tolerance: it is CVode's global error (a BDF method), not a model difference. For 1e-6 on these runs use
rtol <= 1e-10 (drop) or 1e-11 (tilted); the FMU's DefaultExperiment tolerance, which fmpy takes when given
none, is 1e-10 (the run "default" below). fmpy's own default, 1e-5, would be 1e-2 off.

Out: out/model_exchange.png (final |ME - CS| against the tolerance; the error over time at two
tolerances), out/model_exchange_table.md and out/model_exchange.csv (run, rtol, events, largest event
time difference in s, final |ME - CS| over the 18 states in rad, m, rad/s, m/s, wall time in s).
Run: .venv/bin/python examples/model_exchange.py [--quick] [--out DIR] [--fmu PATH]
     (--quick: rtol 1e-7, 1e-8, 1e-10 and the default; the full run adds 1e-9, 1e-11, 1e-12; both are seconds)
"""
import argparse
import csv
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from fmpy import simulate_fmu  # noqa: E402

import biped7  # noqa: E402
from biped7.core import Core  # noqa: E402
from biped7.simulation import events_from_log  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
NAMES = list(biped7.X_NAMES) + list(biped7.XD_NAMES)


def starts():
    """The two runs' start values (knee RK, contact_auto, both feet free)."""
    X, _ = Core("RK").default_state()
    z, _ = Core("RK").corners(X)
    return {"drop": {"zH": X[8] + 0.05 - z.min()},
            "tilted": {"zH": 0.9, "q0": 0.05, "q5": -0.03, "dxH": 0.2}}


def run(fmu, kind, start, rtol=None):
    """One second of the run through fmpy (kind 'CoSimulation' or 'ModelExchange' with CVode at rtol; None:
    the modelDescription's DefaultExperiment tolerance). Returns (time s, states, event table, wall s)."""
    log = []

    def logger(env, name, status, category, message):
        log.append((status, category.decode(), message.decode().replace("%%", "%")))

    extra = {"solver": "CVode", "relative_tolerance": rtol} if kind == "ModelExchange" else {}
    t0 = time.perf_counter()
    r = simulate_fmu(str(fmu), fmi_type=kind, stop_time=1.0, output_interval=1e-3, output=NAMES,
                     start_values={"knee": 2, "contact_auto": True, "contact_left": 0, "contact_right": 0, **start},
                     logger=logger, debug_logging=True, **extra)
    wall = time.perf_counter() - t0
    return r["time"], np.array([r[n] for n in NAMES]).T, events_from_log(log), wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="four tolerances instead of seven")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the pictures and tables")
    ap.add_argument("--fmu", type=Path, default=None, help="the FMU (default: biped7's)")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    fmu = a.fmu or biped7.fmu.default_fmu_path()
    tols = [1e-7, 1e-8, 1e-10] if a.quick else [1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
    from fmpy import read_model_description
    default_tol = float(read_model_description(str(fmu)).defaultExperiment.tolerance)

    rows, hist = [], {}
    for case, start in starts().items():
        t_cs, y_cs, ev_cs, wall_cs = run(fmu, "CoSimulation", start)
        tev_cs = np.unique(np.round(ev_cs["time"], 7))
        rows.append(dict(run=case, rtol="CS, 1 ms steps", events=len(tev_cs), event_dt=0.0, final_err=0.0,
                         wall=wall_cs))
        for rtol in tols + [None]:
            t, y, ev, wall = run(fmu, "ModelExchange", start, rtol)
            tev = np.unique(np.round(ev["time"], 7))
            dt = float(np.abs(tev - tev_cs).max()) if len(tev) == len(tev_cs) else float("inf")
            # ME rows at the CS output times (fmpy's ME also records each event instant, before and after)
            at = np.searchsorted(t, t_cs + 1e-12, side="right") - 1
            err_t = np.abs(y[at] - y_cs).max(axis=1)
            rows.append(dict(run=case, rtol=f"{rtol:g}" if rtol else f"default ({default_tol:g})", events=len(tev),
                             event_dt=dt, final_err=float(err_t[-1]), wall=wall))
            hist[case, rtol] = (t_cs, err_t)
            print(f"{case:7s} ME rtol {rows[-1]['rtol']:>16s}: {len(tev):3d} events (CS {len(tev_cs)}), "
                  f"events |dt| {dt:.1e} s, final |ME - CS| {err_t[-1]:.1e}, {wall:.2f} s")

    with open(a.out / "model_exchange.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["| run | integrator, rtol | events | largest event time difference (s) | final max abs(ME - CS) | wall (s) |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['run']} | {'CVode ' if not r['rtol'].startswith('CS') else ''}{r['rtol']} | {r['events']} | "
              f"{r['event_dt']:.1e} | {r['final_err']:.1e} | {r['wall']:.2f} |" for r in rows]
    (a.out / "model_exchange_table.md").write_text("\n".join(lines) + "\n")

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for case, mk in (("drop", "o-"), ("tilted", "s-")):
        e = [next(r["final_err"] for r in rows if r["run"] == case and r["rtol"] == f"{t:g}") for t in tols]
        ax.loglog(tols, e, mk, label=f"{case}: CVode (fmpy)")
    ax.axhline(1e-6, color="k", lw=0.8, ls=":", label="1e-6")
    ax.axvline(default_tol, color="gray", lw=0.8, ls="--", label=f"DefaultExperiment tolerance {default_tol:g}")
    ax.set_xlabel("relative tolerance of CVode")
    ax.set_ylabel("final max |ME - CS| (rad, m, rad/s, m/s)")
    ax.set_title("Model Exchange against Co-Simulation after 1 s")
    ax.legend(fontsize=8, loc="upper left")
    for rtol in (1e-8, 1e-10):
        t, e = hist["drop", rtol]
        bx.semilogy(t, np.maximum(e, 1e-14), label=f"drop, rtol {rtol:g}")
    _, _, ev_cs, _ = run(fmu, "CoSimulation", starts()["drop"])
    for te in np.unique(np.round(ev_cs["time"], 4)):
        bx.axvline(te, color="gray", lw=0.5, alpha=0.6)
    bx.set_xlabel("time (s); grey: the events")
    bx.set_ylabel("max |ME - CS| over the states")
    bx.set_title("the drop: the gap over time")
    bx.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(a.out / "model_exchange.png", dpi=110)
    print(f"wrote {a.out / 'model_exchange.png'}, {a.out / 'model_exchange_table.md'}, {a.out / 'model_exchange.csv'}")


if __name__ == "__main__":
    main()
