"""Design studies: many gait optimisations at once, on Dask (:func:`gait_sweep`).

A sweep is the product knees x speeds x params (params: a list of dicts of model parameters, e.g. the RK
radii r1/r2, segment masses), each point one :func:`biped7.gait.optimize`. The points run as tasks on a
``dask.distributed`` cluster: a local cluster of processes on this machine by default, any cluster (a
scheduler's address, dask-jobqueue, Kubernetes, ...) through ``client``. Each finished point can be kept
in a ``store`` folder as it completes, so a sweep that is killed or interrupted loses nothing finished:
run again with the same store, it computes only the points that are missing.

**The store.** One file per point, ``<key>.json``, where the key is a stable hash (SHA-256, 16 hex
digits) of (knee, speed, params, options): the same point with the same optimiser options always has the
same file, whichever sweep it was part of, so sweeps that overlap share their points. The record
(format :data:`RECORD_VERSION`, plain JSON) holds the inputs, the row's values, ``created`` (Unix time,
s), the host and process that computed it and ``code`` (:func:`code_fingerprint`: the version of the
gait code and core library that computed it); the gait itself is saved beside it as ``<key>.npz``
(:meth:`biped7.gait.Gait.save`; :func:`biped7.gait.load` reads it). Every file is written atomically
(a temporary file in the store, then ``os.replace``), the gait before its record, so a record present
means a finished point. A point that fails is a record too (``feasible`` false, ``reason`` why):
rerunning does not repeat a computation that failed for a reason of its own (an infeasible speed, an
error of the optimiser). Only failures of the cluster (a worker that died, a cancelled task) are not
stored, so a rerun retries them. The key does not include the code version: points computed by
another version are reused with a warning naming how many; after changing the optimiser, use a new
store.

Only the client process writes the store (results come back to it as they complete), so it works with
any cluster, whether or not the workers see the client's file system.

``import biped7`` does not import this module's heavy dependencies (dask, pandas): they are imported
when a sweep runs.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import numbers
import os
import socket
import time
from pathlib import Path

RECORD_VERSION = 1
# the columns every sweep table has, after knee, speed and the varied parameters
RESULT_COLUMNS = ("cost", "cot", "period", "step_length", "feasible", "reason", "limit", "seconds",
                  "cpu_seconds", "cached", "file")
# optimize() arguments the sweep sets itself
_RESERVED = ("knee", "speed", "params", "progress")


# ---------------------------------------------------------------- validation (before any work)
def _knees(knees):
    from .fmu import KNEES
    ks = [knees] if isinstance(knees, str) else _as_list(knees, "knees")
    if not ks:
        raise ValueError("knees = []: give at least one of 'CK', 'RK'")
    for k in ks:
        if k not in KNEES:
            raise ValueError(f"knees: unknown knee {k!r}; must be 'CK' or 'RK'")
    return ks


def _speeds(speeds):
    vs = [speeds] if isinstance(speeds, numbers.Real) else _as_list(speeds, "speeds")
    if not vs:
        raise ValueError("speeds = []: give at least one walking speed (m/s)")
    out = []
    for v in vs:
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and v > 0):
            raise ValueError(f"speeds: speed = {v!r}: must be a positive, finite number of m/s")
        out.append(float(v))
    return out


def _params_list(params):
    from .core import PARAM_NAMES
    if params is None:
        return [{}]
    if isinstance(params, dict) or not isinstance(params, (list, tuple)):
        raise ValueError(f"params = {params!r}: must be a list of dicts of parameter values "
                         "(e.g. [{'r1': 0.03}, {'r1': 0.05}]), or None")
    if not params:
        raise ValueError("params = []: give at least one dict (an empty dict: the default parameters)")
    out = []
    for i, p in enumerate(params):
        if not isinstance(p, dict):
            raise ValueError(f"params[{i}] = {p!r}: must be a dict of parameter values")
        q = {}
        for k, v in p.items():
            if k not in PARAM_NAMES:
                raise ValueError(f"params[{i}]: unknown parameter {k!r}; known: {', '.join(PARAM_NAMES)}")
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ValueError(f"params[{i}]: {k} = {v!r}: must be a finite number (SI units)")
            q[k] = float(v)
        out.append(q)
    return out


def _as_list(x, name):
    try:
        return list(x)
    except TypeError:
        raise ValueError(f"{name} = {x!r}: must be a list") from None


def _jsonable(v, name):
    """The option value as plain JSON types (numpy arrays and scalars converted), or ValueError."""
    try:
        import numpy as np
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
    except ImportError:      # pragma: no cover (numpy is a dependency)
        pass
    if isinstance(v, (list, tuple)):
        return [_jsonable(x, name) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x, name) for k, x in v.items()}
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    raise ValueError(f"option {name} = {v!r}: a sweep's options must be numbers, strings, lists or dicts "
                     "(they are part of each point's key in the store)")


def _options(options):
    import inspect
    from .gait import optimize
    sig = inspect.signature(optimize)
    for k in options:
        if k in _RESERVED:
            raise ValueError(f"option {k!r}: set by gait_sweep itself (knees, speeds, params, progress)")
        if k not in sig.parameters:
            known = [n for n in sig.parameters if n not in _RESERVED]
            raise ValueError(f"unknown option {k!r} of biped7.gait.optimize; known: {', '.join(known)}")
    return {k: _jsonable(v, k) for k, v in options.items()}


def _check_models(knees, params):
    """Every (knee, params) must make a valid model (e.g. r1 < l1): a ValueError naming the dict now,
    not one failed point per speed later."""
    from .core import Core
    for i, p in enumerate(params):
        for k in knees:
            try:
                Core(k, p)
            except ValueError as e:
                raise ValueError(f"params[{i}] = {p!r} for knee {k}: {e}") from None


# ---------------------------------------------------------------- keys and the store
def _canon(x):
    """Canonical form for hashing: floats to 12 significant digits (0.30000000000000004 is 0.3)."""
    if isinstance(x, float):
        return float(f"{x:.12g}")
    if isinstance(x, list):
        return [_canon(v) for v in x]
    if isinstance(x, dict):
        return {k: _canon(v) for k, v in sorted(x.items())}
    return x


def point_key(knee, speed, params, options):
    """The store key of one point: 16 hex digits of the SHA-256 of its canonical JSON (knee, speed,
    params, options). Stable across runs, processes and machines."""
    text = json.dumps(_canon({"knee": knee, "speed": float(speed), "params": params, "options": options}),
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _atomic_write(path, write):
    """``write(tmp_path)`` then rename onto ``path`` (same folder: atomic on POSIX and Windows)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_record(store, rec, gait):
    key = rec["key"]
    if gait is not None:
        _atomic_write(store / f"{key}.npz", lambda p: gait.save(p))
        rec["gait"] = f"{key}.npz"
    text = json.dumps(rec, indent=1, allow_nan=True)
    _atomic_write(store / f"{key}.json", lambda p: p.write_text(text))


def read_record(store, key):
    """The record of the point ``key`` in ``store`` (a dict), or None when there is none (or it cannot
    be read: it is then computed again)."""
    path = Path(store) / f"{key}.json"
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("record_version") != RECORD_VERSION or rec.get("key") != key:
        return None
    return rec


_CODE = []


def code_fingerprint():
    """16 hex digits of the SHA-256 of the code a gait comes from: the sources of biped7.gait and the C
    core library. Kept in each record (``code``), so that points computed by another version can be
    told apart; it is not part of the key."""
    if not _CODE:
        from . import core
        h = hashlib.sha256()
        gait_dir = Path(__file__).resolve().parent / "gait"
        for f in sorted(gait_dir.glob("*.py")) + [core.library_path()]:
            h.update(f.name.encode())
            try:
                h.update(f.read_bytes())
            except OSError:
                pass
        _CODE.append(h.hexdigest()[:16])
    return _CODE[0]


# ---------------------------------------------------------------- one point (runs on a worker)
def _run_point(knee, speed, params, options):
    """Optimise one gait; never raises: a failure is returned with its reason. Returns (record, gait)."""
    from . import gait as G
    t0, c0 = time.perf_counter(), time.process_time()
    rec = {"cost": None, "cot": None, "period": None, "step_length": None, "feasible": False,
           "reason": "", "limit": ""}
    g = None
    try:
        g = G.optimize(knee, speed, params=params, **options)
    except G.GaitInfeasible as e:
        rec.update(reason=str(e), limit=str(e.constraint or ""))
    except Exception as e:          # a failure of this point, not of the sweep: recorded with its reason
        rec.update(reason=f"{type(e).__name__}: {e}")
    if g is not None:
        rec.update(cost=float(g.cost), cot=float(g.cost_of_transport), period=float(g.period),
                   step_length=float(g.step_length), feasible=bool(g.feasible))
        if not g.feasible:
            bad = sorted((v, k) for k, v in g.margins.items() if v < 0)
            rec.update(reason="constraint(s) violated: " + ", ".join(f"{k} {v:.3g}" for v, k in bad),
                       limit=bad[0][1] if bad else "")
    rec.update(seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0, created=time.time(),
               host=socket.gethostname(), pid=os.getpid())
    return rec, g


# ---------------------------------------------------------------- the sweep
def gait_sweep(knees, speeds, params=None, *, client=None, store=None, progress=True, n_workers=None,
               save_gaits=True, **optimize_options):
    """Minimum-torque gaits over knees x speeds x params, on Dask; a table with one row per point.

    Parameters
    ----------
    knees : 'CK', 'RK' or a list of them
    speeds : float or list of float
        Walking speeds (m/s), each > 0.
    params : list of dict, optional
        Model parameter sets (names and SI units of README.md's variable table: e.g. ``[{'r1': 0.02, 'r2': 0.06},
        {'r1': 0.04, 'r2': 0.04}]``); None: one set, the defaults (``[{}]``).
    client : dask.distributed.Client, optional
        Where the points run (any cluster). None: a ``LocalCluster`` of ``n_workers`` processes
        (one thread each) is started on this machine and closed at the end.
    store : path, optional
        Folder (created if missing) where each finished point is written as it completes; points
        already there are not computed again (see the module's docstring for the format).
    progress : bool
        A tqdm progress bar over the points as they complete.
    n_workers : int, optional
        Worker processes of the local cluster (default: the number of CPUs); only with client=None.
    save_gaits : bool
        Also save each point's gait in the store (``<key>.npz``, column ``file``).
    **optimize_options
        Passed to every :func:`biped7.gait.optimize` call (e.g. ``limits={'torque': 100}``); part of each
        point's key in the store.

    Returns
    -------
    pandas.DataFrame
        One row per point, in the order of ``itertools.product(knees, speeds, params)``: columns
        ``knee``, ``speed`` (m/s), one per varied parameter (its value in that point's model, SI), then
        ``cost`` (N^2.m^2.s/m; NaN without a gait), ``cot`` (mechanical cost of transport, 1),
        ``period`` (s), ``step_length`` (m), ``feasible`` (bool), ``reason`` (why a point has no
        feasible gait, or what failed; "" otherwise), ``limit`` (the constraint that stopped it, if
        one did), ``seconds`` and ``cpu_seconds`` (wall-clock and CPU time of its optimisation on the
        worker, s), ``cached`` (True: read from the store), ``file`` (the gait's .npz in the store,
        or None), and ``key`` (its store key).

    Raises
    ------
    ValueError
        A bad argument (unknown knee, speed <= 0, params not a list of dicts, an unknown parameter or
        one out of its range, an unknown option), before any point runs.
    """
    ks = _knees(knees)
    vs = _speeds(speeds)
    ps = _params_list(params)
    opts = _options(optimize_options)
    _check_models(ks, ps)
    if n_workers is not None:
        if client is not None:
            raise ValueError("n_workers: only for the local cluster (client=None); size your own cluster")
        if isinstance(n_workers, bool) or not isinstance(n_workers, numbers.Integral) or n_workers < 1:
            raise ValueError(f"n_workers = {n_workers!r}: must be an integer >= 1")
    if client is not None and not hasattr(client, "submit"):
        raise ValueError(f"client = {client!r}: must be a dask.distributed.Client")
    store = Path(store) if store is not None else None
    if store is not None:
        if store.exists() and not store.is_dir():
            raise ValueError(f"store = {str(store)!r}: exists and is not a folder")
        store.mkdir(parents=True, exist_ok=True)

    points = list(itertools.product(ks, vs, ps))
    keys = [point_key(k, v, p, opts) for k, v, p in points]
    records, todo = {}, {}
    for key, (k, v, p) in zip(keys, points):
        if key in records or key in todo:
            continue                  # the same point twice in the product: computed once
        rec = read_record(store, key) if store is not None else None
        if rec is not None:
            rec["cached"] = True
            records[key] = rec
        else:
            todo[key] = (k, v, p)
    stale = sum(r.get("code") != code_fingerprint() for r in records.values())
    if stale:
        import warnings
        warnings.warn(f"store {store}: {stale} point(s) were computed by another version of biped7.gait or "
                      "of the core (record field 'code'); they are reused as they are: use a new store to "
                      "recompute them", stacklevel=2)
    if todo:
        _compute(todo, records, opts, client, store, progress, n_workers, save_gaits, len(records))
    return _table(points, keys, records, store)


def _compute(todo, records, opts, client, store, progress, n_workers, save_gaits, n_cached):
    from dask.distributed import Client, LocalCluster, as_completed
    own = client is None
    cluster = None
    if own:
        n = n_workers or os.cpu_count() or 1
        # dashboard_address ":0": the scheduler's HTTP server (dashboard, if bokeh is installed) on a free port
        cluster = LocalCluster(n_workers=min(n, len(todo)), threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(cluster)
    bar = None
    futures, pending = {}, set()
    try:
        for key, (k, v, p) in todo.items():
            f = client.submit(_run_point, k, v, p, opts, key=f"gait-{key}", pure=False)
            futures[f] = (key, k, v, p)
            pending.add(f)
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=len(todo) + n_cached, initial=n_cached, desc="gait sweep", unit="gait")
        for f in as_completed(futures):
            key, k, v, p = futures[f]
            pending.discard(f)
            base = {"record_version": RECORD_VERSION, "key": key, "knee": k, "speed": v, "params": p,
                    "options": opts, "gait": None, "code": code_fingerprint()}
            try:
                rec, g = f.result()
            except Exception as e:     # the cluster failed this task (worker died, cancelled): not stored
                rec = dict(base, cost=None, cot=None, period=None, step_length=None, feasible=False,
                           reason=f"not computed ({type(e).__name__}: {e}); not stored, a rerun retries",
                           limit="", seconds=None, cpu_seconds=None, created=time.time())
            else:
                rec = dict(base, **rec)
                if store is not None:     # a store that cannot be written stops the sweep (OSError)
                    _write_record(store, rec, g if save_gaits else None)
            rec["cached"] = False
            records[key] = rec
            f.release()
            if bar is not None:
                bar.update(1)
    except BaseException:
        # interrupted (Ctrl-C) or the store failed: leave no task running on the user's cluster
        if pending:
            client.cancel(list(pending))
        raise
    finally:
        if bar is not None:
            bar.close()
        if own:
            client.close()
            cluster.close()


def _table(points, keys, records, store):
    import pandas as pd
    from .core import default_params
    varied = sorted({n for _, _, p in points for n in p})
    defaults = default_params()
    rows = []
    for key, (k, v, p) in zip(keys, points):
        r = records[key]
        row = {"knee": k, "speed": v}
        row.update({n: p.get(n, defaults[n]) for n in varied})
        num = {c: (math.nan if r.get(c) is None else float(r[c]))
               for c in ("cost", "cot", "period", "step_length", "seconds", "cpu_seconds")}
        row.update(cost=num["cost"], cot=num["cot"], period=num["period"], step_length=num["step_length"],
                   feasible=bool(r.get("feasible")), reason=r.get("reason") or "", limit=r.get("limit") or "",
                   seconds=num["seconds"], cpu_seconds=num["cpu_seconds"], cached=bool(r.get("cached")),
                   file=str(store / r["gait"]) if store is not None and r.get("gait") else None, key=key)
        rows.append(row)
    df = pd.DataFrame(rows, columns=["knee", "speed"] + varied + list(RESULT_COLUMNS) + ["key"])
    return df
