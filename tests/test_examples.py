"""Every example runs, in its quick mode, and writes what it says.

The convention (examples/README.md): every script examples/*.py accepts ``--quick`` (a run of seconds)
and ``--out DIR`` (where its pictures, tables and CSV files go). The examples are found here by that
glob, so a new example is covered without touching this file: it must run with those two arguments,
exit 0 and write at least one file; every file it writes must be non-empty and readable (PNG and GIF
pictures that open, markdown tables with as many cells per row as their header, CSV files of finite
numbers). The examples named below get checks of their numbers against independent references:
Newton's second law for the whole body (the ground forces against the acceleration of the centre of
mass, by finite differences of the CoM the FMU reports), free fall, impulses and energy at impacts,
the walking speed against the gait's, a Cauchy-Schwarz bound between the torque cost and its parts.
"""
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("_"))
M = 2 * 0.8 + 2 * 3.0 + 2 * 6.0 + 20.0      # kg: the total mass of the default parameters (README's table)
G = 9.81


def run_example(script, out):
    r = subprocess.run([sys.executable, str(script), "--quick", "--out", str(out)], cwd=out.parent,
                       capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, f"{script.name} --quick failed:\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    return r.stdout


def read_csv(path):
    """{column: values} of a CSV file: a header line, then rows of as many cells. A column of numbers
    is a float array whose cells are finite (NaN only in a row whose ``feasible`` column says False:
    a sweep's point without a gait); a column with any other text (a knee, a reason) stays a list of
    strings, none empty unless the column is a ``reason``."""
    import csv
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert body and all(len(r) == len(header) for r in body), path
    out = {}
    bad_rows = {i for i, r in enumerate(body) if "feasible" in header
                and r[header.index("feasible")].strip().lower() in ("false", "0")}
    for j, h in enumerate(header):
        cells = [r[j] for r in body]
        try:        # an empty cell: a value that does not apply to the row (r1 of a CK row)
            col = np.array([float(c) if c.strip() else np.nan for c in cells])
            if not any(c.strip() for c in cells):
                raise ValueError
            bad_rows_h = bad_rows | {i for i, c in enumerate(cells) if not c.strip()}
        except ValueError:
            assert h == "reason" or all(c.strip() for c in cells), (path, h)
            out[h] = cells
            continue
        ok = np.isfinite(col)
        assert all(ok[i] or i in bad_rows_h for i in range(len(col))), (path, h)
        out[h] = col
    return out


def md_table(path, required=True):
    """The first markdown table of a file: header cells and rows of cells. Every table of the file
    must have as many cells in each row as in its header."""
    tables, cur = [], []
    for ln in path.read_text().splitlines() + [""]:
        if ln.startswith("|"):
            cur.append([c.strip() for c in re.split(r"(?<!\\)\|", ln.strip())[1:-1]])
        elif cur:
            tables.append(cur)
            cur = []
    if not tables:
        assert not required, f"{path.name}: no table"
        return None, []
    for t in tables:
        assert len(t) >= 2 and set(t[1][0]) <= set("-: "), f"{path.name}: a table without its --- line"
        for row in t:
            assert len(row) == len(t[0]), (path.name, row)
    return tables[0][0], tables[0][2:]


def check_files(out):
    files = [p for p in out.rglob("*") if p.is_file()]
    assert files, "the example wrote nothing into --out"
    from PIL import Image
    for p in files:
        assert p.stat().st_size > 0, p.name
        if p.suffix in (".png", ".gif"):
            with Image.open(p) as im:
                assert im.size[0] >= 200 and im.size[1] >= 200, p.name
                if p.suffix == ".gif":
                    assert getattr(im, "n_frames", 1) > 5, p.name
        elif p.suffix == ".md":
            md_table(p, required=False)
        elif p.suffix == ".csv":
            read_csv(p)
    return {p.name for p in files}


def second_derivative(t, x):
    h = t[1] - t[0]
    assert np.allclose(np.diff(t), h, rtol=1e-9, atol=1e-12)
    return (x[2:] - 2 * x[1:-1] + x[:-2]) / h ** 2


def check_newton(c, fx, fz):
    """sum F = M a_CoM at every inner communication point: the FMU's ground forces against the
    acceleration of its CoM output (central differences on the 1 ms grid, error O(h^2))."""
    t = c["time"]
    az, ax = second_derivative(t, c["zCoM"]), second_derivative(t, c["xCoM"])
    # the torques jump at each communication point (zero-order hold): the force is the one after
    # the point, the finite difference straddles it; compare with a few newtons of slack (of 388 N)
    assert np.max(np.abs(fz[1:-1] - M * (G + az))) < 0.02 * M * G
    assert np.max(np.abs(fx[1:-1] - M * ax)) < 0.02 * M * G
    assert np.median(np.abs(fz[1:-1] - M * (G + az))) < 2e-3 * M * G


def flagship_push_recovery(out, stdout):
    c = read_csv(out / "flagship_push_recovery.csv")
    assert len(c["time"]) == 1001 and c["time"][-1] == pytest.approx(1.0)
    check_newton(c, c["FxL"], c["FzL"])
    assert np.all((c["xCoPL"] >= c["xHeelL"]) & (c["xCoPL"] <= c["xToeL"]))      # the foot stays flat
    assert abs(c["q6"][-1]) < abs(c["q6"]).max()                                # the push is being undone
    assert "CoP stayed on the sole: True" in stdout


def double_support_push(out, stdout):
    for knee in ("CK", "RK"):
        c = read_csv(out / f"double_support_push_{knee}.csv")
        assert len(c["time"]) == 501
        check_newton(c, c["FxL"] + c["FxR"], c["FzL"] + c["FzR"])
        assert c["FzL"].min() > 0 and c["FzR"].min() > 0


def toe_balance(out, stdout):
    c = read_csv(out / "toe_balance.csv")
    assert len(c["time"]) == 1001
    check_newton(c, c["FxL"], c["FzL"])
    assert np.max(np.abs(c["xCoPL"] - c["xToeL"])) < 1e-12          # a point contact: the CoP is the toe
    assert abs(c["xCoM"][0] - c["xToeL"][0]) < 1e-6                  # balanced: the CoM above the toe
    assert np.max(np.abs(c["xCoM"] - c["xToeL"])) < 0.01             # and it stays near it


def ck_vs_rk(out, stdout):
    head, rows = md_table(out / "ck_vs_rk.md")
    assert head == ["quantity", "CK", "RK", "unit"] and len(rows) == 15
    val = {r[0]: (float(r[1]), float(r[2])) for r in rows}
    T = 1.0
    for k in range(2):
        J, fb = val["J = int sum Gamma_i^2 dt"][k], val["feedback part of J"][k]
        geq = np.array([val[r[0]][k] for r in rows if r[0].startswith("Gamma_eq")])
        assert len(geq) == 6
        # J = int |G_eq + d|^2 = |G_eq|^2 T + 2 G_eq . int d + int |d|^2, |int d| <= sqrt(T fb)
        base = float(geq @ geq) * T
        assert J > 0 and 0 <= fb <= J
        assert abs(J - base - fb) <= 2 * math.sqrt(base * fb) + 0.01 * J
        peaks = np.array([val[r[0]][k] for r in rows if r[0].startswith("peak")])
        assert np.all(peaks > 0) and np.all(np.isfinite(peaks))


def drop_and_stand(out, stdout):
    m = re.search(r"first touchdown \(the FMU's last_event_time at event_count 1\): t = ([0-9.]+) s", stdout)
    assert m, stdout
    assert float(m.group(1)) == pytest.approx(math.sqrt(2 * 0.05 / G), abs=2e-6)   # free fall from 5 cm (printed to 1 us)
    ev = read_csv(out / "drop_and_stand_events.csv")
    assert len(ev["time"]) > 5 and np.all(np.diff(ev["time"]) >= 0)
    assert np.all(ev["impulse"] >= -1e-9)                                  # corners push, never pull
    assert np.all(ev["Ekin_after"] <= ev["Ekin_before"] * (1 + 1e-6) + 1e-9)  # no event adds energy


def walk(out, stdout):
    head, rows = md_table(out / "walk_table.md")
    assert head[0] == "case" and len(rows) == 2
    assert all("walked 6 steps" in r[1] for r in rows), rows
    for knee in ("CK", "RK"):
        c = read_csv(out / f"walk_{knee}_0.4.csv")
        assert c["zH"].min() > 0.7                                         # did not fall
        # touchdowns: a foot's mode leaves none (0); the hip's speed between the first and the last
        tds = sorted(float(c["time"][i + 1]) for f in ("mode_left", "mode_right")
                     for i in np.where((c[f][:-1] == 0) & (c[f][1:] != 0))[0])
        assert len(tds) >= 6, tds
        i0, i1 = np.searchsorted(c["time"], [tds[0], tds[-1]])
        v = (c["xH"][i1] - c["xH"][i0]) / (c["time"][i1] - c["time"][i0])
        assert v == pytest.approx(0.4, rel=0.02), (knee, v)                # the gait's speed
    for name in ("walk_step_errors.png", "walk_RK_0.4.gif", "walk_limit_cycle_RK_0.4.png"):
        assert (out / name).is_file()


def gait_ck_vs_rk(out, stdout):
    head, rows = md_table(out / "gait_table.md")
    assert {r[0] for r in rows} >= {"CK", "RK"}
    ci = head.index(next(h for h in head if h.startswith("C ")))
    assert all(float(r[ci]) > 0 for r in rows)


def model_exchange(out, stdout):
    """fmpy's CVode on the FMU's ME interface against CS: the same event count at every tolerance, the
    final gap falling with the tolerance, and at the FMU's DefaultExperiment tolerance the drop within
    1e-6 (events within 1e-6 s)."""
    c = read_csv(out / "model_exchange.csv")
    for case in ("drop", "tilted"):
        rows = [i for i, r in enumerate(c["run"]) if r == case]
        cs = next(i for i in rows if c["rtol"][i].startswith("CS"))
        me = [i for i in rows if not c["rtol"][i].startswith(("CS", "default"))]
        assert len(me) >= 3 and all(c["events"][i] == c["events"][cs] > 5 for i in rows)
        err = [c["final_err"][i] for i in sorted(me, key=lambda i: -float(c["rtol"][i]))]
        assert all(a > b for a, b in zip(err, err[1:])), (case, err)
    d = next(i for i, r in enumerate(c["run"]) if r == "drop" and c["rtol"][i].startswith("default"))
    assert c["final_err"][d] < 1e-6 and c["event_dt"][d] < 1e-6


CHECKS = {f.__name__: f for f in (flagship_push_recovery, double_support_push, toe_balance, ck_vs_rk,
                                  drop_and_stand, walk, gait_ck_vs_rk, model_exchange)}


def test_examples_found():
    """The glob finds the examples the README lists (a renamed folder would silently test nothing)."""
    assert {p.stem for p in EXAMPLES} >= set(CHECKS)


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_quick(script, tmp_path):
    out = tmp_path / "out"
    stdout = run_example(script, out)
    check_files(out)
    if script.stem in CHECKS:
        CHECKS[script.stem](out, stdout)
