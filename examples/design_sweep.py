"""The report's design question as a sweep: what does the rolling knee (RK) cost against the revolute
knee (CK), over the walking speed and over the RK's transmission c = r1 / (r1 + r2)?

The RK's knee motor turns the bar between the two rolling contacts; the joint angle follows with the
ratio c = r1/(r1 + r2) (r1, r2: the rolling radii of shin and thigh). The sweep keeps r1 + r2 at its
default 0.08 m and moves c from 0.2 to 0.8 (r1 = 0.016 .. 0.064 m; the model accepts 0 <= r1 < l1,
0 <= r2 < l2, r1 + r2 > 0), at speeds 0.2 .. 0.6 m/s; CK (which has no radii) at the same speeds. Every
point is a minimum-torque gait of biped7.gait.optimize, run by biped7.study.gait_sweep on a local Dask
cluster (2 worker processes), each finished point kept in a store so a rerun (or a killed run) only
computes what is missing. Then each RK point is optimised again from its neighbours' gaits in c (same
speed) and the cheapest kept, until nothing changes: a cold start can end in a dearer local minimum
(RK 0.3 m/s, c = 0.65: 21.77 cold, 16.28 from a neighbour's gait); this polish is not stored (a few
minutes on 2 workers).

Writes into --out (default out/): design_sweep.csv (one row per point: knee, speed, r1, r2, c, cost,
cost of transport, period, step length, feasible, reason, RK/CK, the cost against CK's at that
speed, and polished_from: the neighbour whose gait gave a cheaper minimum), design_sweep.png (cost against speed, one curve per c, CK for reference; RK/CK against c, one
curve per speed), and design_sweep.md (the RK/CK table).

Run: .venv/bin/python examples/design_sweep.py [--quick] [--out DIR] [--store DIR] [--workers N]
(--quick: two points, CK and RK at 0.4 m/s with c = 0.5, with a few solver iterations each: seconds, a
check that the pipeline runs; its numbers are not converged gaits.)
"""
import argparse
import inspect
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from biped7 import gait as G  # noqa: E402
from biped7 import plotting  # noqa: E402
from biped7.study import gait_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RHO = 0.08                                   # r1 + r2 (m), the default radii's sum
SPEEDS = [0.2, 0.3, 0.4, 0.5, 0.6]
CS = [0.2, 0.35, 0.5, 0.65, 0.8]


def radii(c):
    return {"r1": round(c * RHO, 12), "r2": round((1 - c) * RHO, 12)}


def quick_options():
    """A few SLSQP iterations of a coarse problem (the options the installed optimiser takes)."""
    known = inspect.signature(G.optimize).parameters
    o = dict(degree=4, starts=[0.3], n_grid=21, maxiter=8, refine=0, fine=101, n_out=51, strict=False)
    return {k: v for k, v in o.items() if k in known}


def reoptimise(speed, c, guess_file):
    """RK at (speed, c) started from another point's gait (a worker task): (cost, gait) or None."""
    try:
        g = G.optimize("RK", speed, params=radii(c), guess=G.load(guess_file))
    except Exception:       # noqa: BLE001  (an infeasible start from that guess: the point keeps its gait)
        return None
    return g.cost, g


def polish(rk, client, out, passes=3):
    """Each RK point optimised again from the gaits of its neighbours in c (same speed), the cheapest
    kept, until a pass changes nothing: a cold start can end in a dearer local minimum (RK 0.3 m/s,
    c = 0.65: 21.77 cold, 16.28 from the c = 0.5 or 0.8 gait). Rows changed: cost, cot, period,
    step_length, file (the polished gait, saved in OUT/design_sweep_polished/), polished_from."""
    from tqdm import tqdm
    rk = rk.copy()
    rk["polished_from"] = ""
    keep = out / "design_sweep_polished"
    keep.mkdir(parents=True, exist_ok=True)
    for _ in range(passes):
        ok = rk[rk["feasible"] & rk["file"].notna()]
        jobs = []
        for i, row in ok.iterrows():
            same = ok[np.isclose(ok["speed"], row.speed)].sort_values("c")
            k = list(same.index).index(i)
            for j in (k - 1, k + 1):
                if 0 <= j < len(same):
                    nb = same.iloc[j]
                    jobs.append((i, nb.c, client.submit(reoptimise, row.speed, row.c, nb.file, pure=False)))
        changed = 0
        for i, c_from, fut in tqdm(jobs, desc="polish: RK from its neighbours in c", unit="gait"):
            res = fut.result()
            if res is None or res[0] >= rk.at[i, "cost"] * (1 - 1e-4):
                continue
            cost, g = res
            f = keep / f"RK_{rk.at[i, 'speed']:.2f}_c{rk.at[i, 'c']:.2f}.npz"
            g.save(f)
            rk.loc[i, ["cost", "cot", "period", "step_length", "file"]] = [cost, g.cost_of_transport, g.period,
                                                                            g.step_length, str(f)]
            rk.at[i, "polished_from"] = f"c = {c_from:.2f}"
            changed += 1
        print(f"polish: {changed} of {len(ok)} RK points cheaper from a neighbour's gait")
        if not changed:
            break
    return rk


def sweep(speeds, cs, options, store, workers, out, quick=False):
    from dask.distributed import Client, LocalCluster
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0") as cl, \
            Client(cl) as client:
        ck = gait_sweep("CK", speeds, client=client, store=store, **options)
        rk = gait_sweep("RK", speeds, [radii(c) for c in cs], client=client, store=store, **options)
        rk["c"] = rk["r1"] / (rk["r1"] + rk["r2"])
        if not quick:
            rk = polish(rk, client, out)
    ck["r1"], ck["r2"], ck["c"] = np.nan, np.nan, 1.0       # CK: the joint is the motor's (c = 1)
    import pandas as pd
    df = pd.concat([ck, rk], ignore_index=True)
    # RK/CK where both have a gait (with --quick's unconverged points too: they are marked)
    ck_cost = dict(zip(ck["speed"], ck["cost"]))
    df["rk_over_ck"] = [row.cost / ck_cost[row.speed] if row.knee == "RK" else np.nan for row in df.itertuples()]
    ck_ok = dict(zip(ck["speed"], ck["feasible"]))
    df["both_feasible"] = [bool(row.feasible and ck_ok[row.speed]) if row.knee == "RK" else bool(row.feasible)
                           for row in df.itertuples()]
    return df


def plot(df, path, quick):
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
    ck = df[df.knee == "CK"]
    rk = df[df.knee == "RK"]
    cmap = plt.get_cmap("viridis")
    cs = sorted(rk["c"].unique())
    ax = axs[0]
    ax.plot(ck["speed"], ck["cost"].where(ck["feasible"]), "k-o", lw=2, label="CK")
    ax.plot(ck.loc[~ck["feasible"], "speed"], ck.loc[~ck["feasible"], "cost"], "kx", ms=8)
    for i, c in enumerate(cs):
        r = rk[np.isclose(rk["c"], c)]
        col = cmap(i / max(1, len(cs) - 1))
        ax.plot(r["speed"], r["cost"].where(r["feasible"]), "s--", color=col, label=f"RK, c = {c:.2f}")
        bad = r[~r["feasible"]]
        ax.plot(bad["speed"], bad["cost"], "x", color=col, ms=8)
    ax.set_xlabel("walking speed (m/s)")
    ax.set_ylabel("C = (1/d) ∫ Γᵀ Γ dt  (N² m² s / m)")
    ax.set_title("minimum-torque cost against speed (x: infeasible)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax = axs[1]
    for i, v in enumerate(sorted(rk["speed"].unique())):
        r = rk[np.isclose(rk["speed"], v)].sort_values("c")
        col = plt.get_cmap("plasma")(i / max(1, rk["speed"].nunique()))
        ax.plot(r["c"], r["rk_over_ck"].where(r["both_feasible"]), "o-", color=col, label=f"{v:.1f} m/s")
        bad = r[~r["both_feasible"]]
        ax.plot(bad["c"], bad["rk_over_ck"], "x", color=col, ms=8)
    ax.axhline(1.0, color="k", lw=1)
    ax.set_xlabel("RK transmission c = r1 / (r1 + r2)   (r1 + r2 = 0.08 m)")
    ax.set_ylabel("cost RK / cost CK at the same speed")
    ax.set_title("RK / CK over the transmission (x: infeasible)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="speed", loc="best")
    if quick:
        fig.suptitle("--quick: a few solver iterations per point (not converged)", color="tab:red")
    fig.tight_layout()
    return plotting._save(fig, path)


def markdown(df):
    rk = df[df.knee == "RK"]
    cs = sorted(rk["c"].unique())
    lines = ["| speed (m/s) | C of CK | " + " | ".join(f"RK/CK, c = {c:.2f}" for c in cs) + " |",
             "|---|---|" + "---|" * len(cs)]
    for v in sorted(df["speed"].unique()):
        ck = df[(df.knee == "CK") & np.isclose(df.speed, v)].iloc[0]
        cells = []
        for c in cs:
            r = rk[np.isclose(rk.speed, v) & np.isclose(rk.c, c)]
            x = r["rk_over_ck"].iloc[0] if len(r) else np.nan
            mark = "" if len(r) and r["both_feasible"].iloc[0] else " (infeasible)"
            cells.append("—" if np.isnan(x) else f"{x:.3f}{mark}")
        cck = f"{ck.cost:.1f}" + ("" if ck.feasible else f" (infeasible: {ck.limit})")
        lines.append(f"| {v:.1f} | {cck} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="two points, a few solver iterations each (seconds)")
    ap.add_argument("--out", default=str(ROOT / "out"), help="folder for the CSV, PNG and MD files (default out/)")
    ap.add_argument("--store", help="the sweep's store (default OUT/design_sweep_store, OUT/design_sweep_quick "
                    "with --quick): a rerun computes only the missing points")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the local Dask cluster")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    store = Path(a.store) if a.store else out / ("design_sweep_quick" if a.quick else "design_sweep_store")
    speeds, cs, options = ([0.4], [0.5], quick_options()) if a.quick else (SPEEDS, CS, {})
    df = sweep(speeds, cs, options, store, a.workers, out, a.quick)
    cols = ["knee", "speed", "r1", "r2", "c", "cost", "rk_over_ck", "both_feasible", "cot", "period", "step_length", "feasible",
            "limit", "reason", "seconds", "file"] + (["polished_from"] if "polished_from" in df else [])
    df[cols].to_csv(out / "design_sweep.csv", index=False, float_format="%.10g")
    png = plot(df, out / "design_sweep.png", a.quick)
    md = markdown(df)
    (out / "design_sweep.md").write_text(md + "\n")
    print(md)
    print(f"wrote {out / 'design_sweep.csv'}, {png}, {out / 'design_sweep.md'} (store: {store})")


if __name__ == "__main__":
    main()
