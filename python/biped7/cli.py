"""The ``biped7`` command line (also ``python -m biped7``): what a user runs without writing Python.

Subcommands::

    biped7 info                         versions, the FMU and core library in use, the FMU's summary
    biped7 gait KNEE SPEED              optimise one gait, save it (.npz), print its summary
    biped7 walk GAIT.npz                walk a saved gait on the FMU: CSV of the run, PNG pictures
    biped7 sweep --knees --speeds ...   a gait sweep (biped7.study.gait_sweep, on Dask) to a CSV table

Exit codes: 0 success; 2 a bad argument (one line from argparse or from the check of the values);
1 a computation that failed (no gait meets the constraints, the FMU stopped). Errors are one line on
stderr, never a traceback. dask and pandas are imported only by ``sweep``, matplotlib's backend is
set by ``walk`` (python-control, which ``import biped7`` imports, brings matplotlib in already).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

PROG = "biped7"


class _Fail(Exception):
    """A computation failed: message on one line, exit code 1."""


# ---------------------------------------------------------------- argument types
def _positive(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a positive, finite number")
    return v


def _count(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return v


def _knee(text):
    if text not in ("CK", "RK"):
        raise argparse.ArgumentTypeError(f"{text!r}: must be CK or RK")
    return text


def _value(text):
    """A JSON value (number, list, dict, true/false), else the text itself."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def _assignment(text):
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r}: must be NAME=VALUE")
    return name.strip(), value.strip()


def _numbers(name, text):
    """'0.2,0.3,0.4' or 'START:STOP:STEP' (STOP included when on the grid) -> list of float."""
    text = text.strip()
    try:
        if ":" in text:
            parts = [float(x) for x in text.split(":")]
            if len(parts) != 3 or not parts[2] > 0 or parts[1] < parts[0]:
                raise ValueError
            a, b, h = parts
            n = int(math.floor((b - a) / h + 1e-9)) + 1
            return [round(a + i * h, 12) for i in range(n)]
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{name} = {text!r}: must be comma-separated numbers (0.2,0.3) or "
                         "START:STOP:STEP (0.2:0.6:0.1)") from None


def _model_params(pairs, *, lists=False):
    """--param NAME=VALUE pairs -> dict (lists=True: each value a list of numbers)."""
    from .core import PARAM_NAMES
    out = {}
    for name, value in pairs or []:
        if name not in PARAM_NAMES:
            raise ValueError(f"--param {name}: unknown parameter; known: {', '.join(PARAM_NAMES)}")
        if lists:
            out[name] = _numbers(f"--param {name}", value)
        else:
            try:
                out[name] = float(value)
            except ValueError:
                raise ValueError(f"--param {name}={value!r}: must be a number (SI units)") from None
    return out


def _optimize_options(pairs, quick):
    import inspect
    from .gait import optimize
    known = inspect.signature(optimize).parameters
    opts = dict(QUICK_OPTIONS) if quick else {}
    for name, value in pairs or []:
        if name in ("knee", "speed", "params", "progress") or name not in known:
            usable = [n for n in known if n not in ("knee", "speed", "params", "progress")]
            raise ValueError(f"--option {name}: not an option of biped7.gait.optimize; known: {', '.join(usable)}")
        opts[name] = _value(value)
    return opts


#: the options --quick gives (a coarse problem: seconds, not minutes; for trying the command line)
QUICK_OPTIONS = {"degree": 4, "starts": [0.3], "n_grid": 21}

_OPT_HELP = ("an option of biped7.gait.optimize as NAME=VALUE, repeatable; VALUE is JSON (a number, a list "
             "[0.25,0.3], a dict {\"torque\": 100}) or text. E.g. -o degree=6 -o starts=[0.3] "
             "-o limits='{\"torque\": 100}' (torque limit in N.m). See help(biped7.gait.optimize) for "
             "every option and its unit")
_PARAM_HELP = ("a model parameter as NAME=VALUE in SI units (kg, kg.m^2, m), repeatable; e.g. "
               "--param r1=0.03 --param m3=22 (names: m0 I0 sx sz hp lp Lp m1 I1 l1 s1 m2 I2 l2 s2 "
               "m3 I3 s3 r1 r2 g mu)")


# ---------------------------------------------------------------- subcommands
def cmd_info(a):
    from importlib import metadata
    import platform
    from . import __version__, core, fmu as _fmu
    info = {"biped7": __version__, "python": platform.python_version()}
    for dist in ("fmpy", "numpy", "scipy", "control", "matplotlib", "tqdm", "dask", "distributed", "pandas"):
        try:
            info[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            info[dist] = None
    try:
        info["fmu"] = str(_fmu.fmu_path())
    except FileNotFoundError as e:
        info["fmu"] = None
        info["fmu_error"] = str(e)
    lib = core.library_path()
    info["core_library"] = str(lib)
    info["core_library_exists"] = lib.is_file()
    if info["fmu"]:
        info["model_description"] = _model_summary(info["fmu"])
    if a.json:
        print(json.dumps(info, indent=1))
        return 0
    width = max(len(k) for k in info)
    for k, v in info.items():
        if k == "model_description":
            continue
        print(f"{k:<{width}}  {v if v is not None else '(not installed)'}")
    md = info.get("model_description")
    if md:
        print("FMU model description:")
        for k, v in md.items():
            print(f"  {k:<22}  {v}")
    return 0


def _model_summary(path):
    from collections import Counter
    from fmpy import read_model_description
    md = read_model_description(path)
    causality = Counter(v.causality for v in md.modelVariables)
    return {"fmiVersion": md.fmiVersion, "modelName": md.modelName, "guid": md.guid,
            "generationTool": md.generationTool, "description": md.description,
            "coSimulation": md.coSimulation.modelIdentifier if md.coSimulation else None,
            "modelExchange": md.modelExchange.modelIdentifier if md.modelExchange else None,
            "providesDirectionalDerivative": bool(md.coSimulation and md.coSimulation.providesDirectionalDerivative),
            "variables": len(md.modelVariables),
            "by_causality": dict(sorted(causality.items())),
            "continuous_states": len(md.derivatives),
            "event_indicators": md.numberOfEventIndicators}


def cmd_gait(a):
    from . import gait as G
    params = _model_params(a.param)
    opts = _optimize_options(a.option, a.quick)
    out = Path(a.out) if a.out else Path(f"gait_{a.knee}_{a.speed:g}.npz")
    _ready_parent(out, "--out")
    try:
        g = G.optimize(a.knee, a.speed, params=params, progress=not a.quiet, **opts)
    except G.GaitInfeasible as e:
        raise _Fail(f"no gait: {e}") from None
    path = g.save(out)
    print(g.summary())
    if not a.quiet:
        worst = min(g.margins, key=g.margins.get) if g.margins else None
        if worst:
            print(f"smallest margin: {worst} {g.margins[worst]:.3g}; optimised in {g.solve_time:.1f} s")
    print(f"saved {path}")
    return 0


def cmd_walk(a):
    from . import gait as G
    from .errors import SimulationError
    try:
        g = G.load(a.gait)
    except (OSError, ValueError) as e:
        raise ValueError(str(e)) from None
    outdir = Path(a.out)
    outdir.mkdir(parents=True, exist_ok=True)
    params = _model_params(a.param)
    failure = None
    try:
        r = G.walk(g, a.steps, fmu=a.fmu, step=a.step, params=params or None, progress=not a.quiet)
    except SimulationError as e:
        r, failure = e.result, e
    if r is None or len(r) == 0:
        raise _Fail(f"the FMU stopped at once: {failure}")
    stem = a.name or "walk"
    csv = write_csv(r, outdir / f"{stem}.csv")
    written = [csv]
    ev = getattr(r, "events", None)
    if ev is not None:
        written.append(write_csv(ev, outdir / f"{stem}_events.csv"))
    if not a.no_pictures:
        import matplotlib
        matplotlib.use("Agg")
        from . import plotting
        title = f"{g.knee} gait, {g.speed:g} m/s, {a.steps} steps on the FMU"
        written.append(plotting.plot_run(r, outdir / f"{stem}.png", title=title))
        written.append(plotting.snapshot(r, outdir / f"{stem}_snapshot.png", knee=g.knee, params=g.params,
                                         title=title))
        written.append(plotting.plot_contacts(r, outdir / f"{stem}_contacts.png", knee=g.knee,
                                              params=dict(g.params, **params), title=title))
    steps = len(getattr(r, "touchdowns", []))
    for p in written:
        print(f"wrote {p}")
    print(f"walked {steps} step(s) in {float(r['time'][-1]):.3f} s, {len(ev) if ev is not None else 0} events, "
          f"hip from x = {float(r['xH'][0]):.3f} to {float(r['xH'][-1]):.3f} m")
    if failure is not None:
        raise _Fail(f"the FMU stopped at t = {float(r['time'][-1]):.3f} s (rows until then written): "
                    f"{failure.reason or failure}")
    return 0


def cmd_sweep(a):
    knees = [k.strip() for k in a.knees.split(",") if k.strip()]
    speeds = _numbers("--speeds", a.speeds)
    grid = _model_params(a.param, lists=True)
    import itertools
    names = list(grid)
    params = [dict(zip(names, vals)) for vals in itertools.product(*(grid[n] for n in names))] or [{}]
    opts = _optimize_options(a.option, a.quick)
    out = Path(a.out)
    _ready_parent(out, "--out")
    if a.workers is not None and a.scheduler:
        raise ValueError("--workers is for the local cluster; with --scheduler the cluster has its own")
    from .study import gait_sweep
    client = None
    if a.scheduler:
        from dask.distributed import Client
        try:
            client = Client(a.scheduler, timeout=a.timeout)
        except (OSError, TimeoutError) as e:
            raise _Fail(f"--scheduler {a.scheduler}: cannot connect: {e}") from None
    try:
        df = gait_sweep(knees, speeds, params, client=client, store=a.store, progress=not a.quiet,
                        n_workers=a.workers, **opts)
    finally:
        if client is not None:
            client.close()
    df.to_csv(out, index=False, float_format="%.17g")
    show = ["knee", "speed"] + names + ["cost", "cot", "period", "step_length", "feasible", "limit", "cached"]
    if not a.quiet:
        with _pandas_display():
            print(df[show].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    n_ok = int(df["feasible"].sum())
    print(f"wrote {out}: {len(df)} points, {n_ok} feasible, {int(df['cached'].sum())} from the store")
    return 0


class _pandas_display:
    def __enter__(self):
        import pandas as pd
        self._ctx = pd.option_context("display.width", 200, "display.max_rows", 1000)
        self._ctx.__enter__()

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


def write_csv(table, path):
    """A numpy structured array as CSV: a header of its column names, floats to 17 significant digits
    (they read back exactly). Returns the path."""
    import csv
    import numpy as np
    path = Path(path)
    names = table.dtype.names
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        cols = [table[n] for n in names]
        kinds = [np.asarray(c).dtype.kind for c in cols]
        for i in range(len(table)):
            w.writerow([format(float(c[i]), ".17g") if k == "f" else
                        (int(c[i]) if k in "iub" else c[i]) for c, k in zip(cols, kinds)])
    return path


def _ready_parent(path, what):
    parent = Path(path).parent
    if not parent.is_dir():
        raise ValueError(f"{what} {path}: folder {parent} does not exist")


# ---------------------------------------------------------------- the parser
class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (what is wrong, and where the help is), exit code 2."""

    def error(self, message):
        _error(f"{self.prog}: {message} (see {self.prog} --help)", prefix=False)
        self.exit(2)


def build_parser():
    p = _Parser(
        prog=PROG, description="biped7: the 7-body planar biped (CK and RK knees) as an FMI 2.0 FMU. "
        "Optimise gaits, walk them on the FMU, sweep designs. Units: SI (m, s, rad, kg, N, N.m).",
        epilog="Exit codes: 0 success, 2 bad arguments, 1 a failed computation. "
               "`biped7 COMMAND --help` for each command's options.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    s = sub.add_parser("info", help="versions, the FMU and core library in use, the FMU's model description",
                       description="Print the versions of biped7 and its dependencies, the path of the FMU "
                       "the harness runs and of the C core library, and a summary of the FMU's "
                       "modelDescription.xml.")
    s.add_argument("--json", action="store_true", help="print it as one JSON object")
    s.set_defaults(func=cmd_info)

    s = sub.add_parser("gait", help="optimise one minimum-torque gait and save it (.npz)",
                       description="Optimise the minimum-torque periodic gait of a knee design at a walking "
                       "speed (biped7.gait.optimize), save it as .npz (biped7.gait.load reads it) and print "
                       "its summary: step length d (m), period T (s), cost C = (1/d) int Gamma^T Gamma dt "
                       "(N^2.m^2.s/m), cost of transport (1), peak torques (N.m).")
    s.add_argument("knee", type=_knee, help="knee design: CK (revolute) or RK (rolling)")
    s.add_argument("speed", type=_positive, help="mean walking speed d/T (m/s, > 0)")
    s.add_argument("--out", metavar="FILE.npz", help="where to save the gait (default gait_KNEE_SPEED.npz in the "
                   "current folder)")
    s.add_argument("--param", type=_assignment, action="append", metavar="NAME=VALUE", help=_PARAM_HELP)
    s.add_argument("-o", "--option", type=_assignment, action="append", metavar="NAME=VALUE", help=_OPT_HELP)
    s.add_argument("--quick", action="store_true",
                   help=f"a coarse, fast problem for trying things out: {QUICK_OPTIONS} (--option overrides)")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress bar, only the summary")
    s.set_defaults(func=cmd_gait)

    s = sub.add_parser("walk", help="walk a saved gait on the FMU; CSV of the run and PNG pictures",
                       description="Walk a saved gait (biped7 gait, or Gait.save) STEPS steps in closed loop on "
                       "the FMU with its automatic contact (biped7.gait.walk). Writes into --out: NAME.csv "
                       "(every FMU output per communication step: time in s, angles in rad, positions in m, "
                       "torques in N.m, forces in N), NAME_events.csv (touchdowns, lift-offs, roll-overs: "
                       "time s, impulse N.s, kinetic energy J), and unless --no-pictures NAME.png (angles, "
                       "torques, ground wrench, centre of pressure), NAME_snapshot.png (stick figures), "
                       "NAME_contacts.png (sole corners, their forces, the contact modes).")
    s.add_argument("gait", metavar="GAIT.npz", help="a saved gait")
    s.add_argument("--steps", type=_count, default=10, help="steps to walk (>= 1; default 10); the run lasts "
                   "steps x period + period/2 (s)")
    s.add_argument("--out", default=".", metavar="DIR", help="folder for the files (created if missing; default .)")
    s.add_argument("--name", metavar="NAME", help="stem of the file names (default walk)")
    s.add_argument("--step", type=_positive, default=1e-3, help="communication step of the FMU (s; default 0.001)")
    s.add_argument("--param", type=_assignment, action="append", metavar="NAME=VALUE",
                   help="a parameter of the walked FMU different from the gait's, e.g. --param m3=22 (a trunk "
                        "10 %% heavier than the controller's model); SI units, repeatable")
    s.add_argument("--fmu", metavar="PATH", help="the FMU to walk on (default: the one biped7 info shows)")
    s.add_argument("--no-pictures", action="store_true", help="only the CSV files")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_walk)

    s = sub.add_parser("sweep", help="a gait sweep knees x speeds x parameters on Dask, to a CSV table",
                       description="Optimise a gait at every point of knees x speeds x parameter values "
                       "(biped7.study.gait_sweep): the points run on Dask, a local cluster of --workers "
                       "processes or the cluster at --scheduler. The table (CSV) has one row per point: knee, "
                       "speed (m/s), the swept parameters (SI), cost (N^2.m^2.s/m), cot (1), period (s), "
                       "step_length (m), feasible, reason, limit, seconds (s), cached, file, key. With "
                       "--store, each finished point is kept as it completes and a rerun computes only "
                       "what is missing.")
    s.add_argument("--knees", default="CK,RK", help="comma-separated knees (default CK,RK)")
    s.add_argument("--speeds", required=True, help="walking speeds in m/s: 0.2,0.3,0.4 or START:STOP:STEP "
                   "(0.2:0.6:0.1, STOP included)")
    s.add_argument("--param", type=_assignment, action="append", metavar="NAME=VALUES",
                   help="a swept model parameter with its values in SI units, as a list or START:STOP:STEP, "
                        "repeatable (the product is swept): e.g. --param r1=0.02,0.04,0.06 (m)")
    s.add_argument("--out", default="sweep.csv", metavar="FILE.csv", help="the table (default sweep.csv)")
    s.add_argument("--store", metavar="DIR", help="folder keeping each finished point (JSON record and the gait's "
                   ".npz); a rerun computes only the missing points")
    s.add_argument("--workers", type=_count, help="worker processes of the local cluster (default: the CPUs)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. "
                   "tcp://10.0.0.5:8786 (dask scheduler's address), instead of a local one")
    s.add_argument("--timeout", type=_positive, default=10.0, help="seconds to wait for --scheduler (default 10)")
    s.add_argument("-o", "--option", type=_assignment, action="append", metavar="NAME=VALUE", help=_OPT_HELP)
    s.add_argument("--quick", action="store_true",
                   help=f"a coarse, fast problem per point: {QUICK_OPTIONS} (--option overrides)")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress bar nor table, only the last line")
    s.set_defaults(func=cmd_sweep)
    return p


def main(argv=None):
    """Entry point of the ``biped7`` console script; returns the exit code."""
    parser = build_parser()
    a = parser.parse_args(argv)
    try:
        return a.func(a) or 0
    except _Fail as e:
        _error(str(e))
        return 1
    except (ValueError, FileNotFoundError) as e:
        # a value the parser could not check (a parameter out of range, an unknown option, a file)
        _error(f"{PROG} {a.command}: {e}", prefix=False)
        return 2
    except KeyboardInterrupt:
        _error("interrupted")
        return 130
    except Exception as e:          # a failed computation: one line, no traceback
        _error(f"{a.command} failed: {type(e).__name__}: {e}")
        return 1


def _error(msg, prefix=True):
    """One line on stderr: 'biped7: error: ...' (prefix) or 'biped7 COMMAND: ...'."""
    line = " ".join(str(msg).split())
    print(f"{PROG}: error: {line}" if prefix else line, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
