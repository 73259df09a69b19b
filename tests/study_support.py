"""Optimiser options of CI size for the sweep and command-line tests (tests/test_study.py, test_cli.py).

The sweep tests compare a sweep against the direct optimize() calls (the same deterministic
computation), not the gaits against an optimum, so a few SLSQP iterations suffice: CHEAP (about 1 s a
point) stops the solver early and returns the point reached (strict=False), feasible or not. GAIT is
the CI-size gait of tests/test_gait.py, a converged gait that walks. Options the installed optimiser
does not take are left out, so these keep working when optimize() changes its options.
"""
import inspect
import sys
from pathlib import Path

from biped7 import gait as G

_KNOWN = inspect.signature(G.optimize).parameters


def options(**kw):
    return {k: v for k, v in kw.items() if k in _KNOWN}


GAIT = options(degree=4, starts=[0.3], n_grid=21)
CHEAP_STRICT = options(degree=4, starts=[0.3], n_grid=21, maxiter=8, refine=0, fine=101, n_out=51)
CHEAP = dict(CHEAP_STRICT, **options(strict=False))

PYTHON = sys.executable
PYTHONPATH = str(Path(__file__).resolve().parents[1] / "python")


#: BLAS on one thread, as Dask's workers run it (distributed.nanny.pre-spawn-environ): a multithreaded
#: BLAS sums in another order, and a few SLSQP iterations amplify that to ~1e-5 of the cost, so the
#: direct calls that a sweep is compared with run in a subprocess with the same setting
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def env():
    """The environment of a subprocess: this checkout's package and tests/ first on the path, BLAS
    on one thread."""
    import os
    e = dict(os.environ, **ONE_THREAD)
    path = [PYTHONPATH, str(Path(__file__).resolve().parent)]
    e["PYTHONPATH"] = os.pathsep.join(path + ([e["PYTHONPATH"]] if e.get("PYTHONPATH") else []))
    return e


_DIRECT = """
import json, sys
from biped7 import gait as G
points, options, folder = json.loads(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3]
for i, (k, v, p) in enumerate(points):
    try:
        G.optimize(k, v, params=p, **options).save(f"{folder}/{i}.npz")
    except G.GaitInfeasible as e:
        json.dump({"message": str(e), "constraint": e.constraint}, open(f"{folder}/{i}.json", "w"))
"""


def direct(points, options, folder):
    """The direct biped7.gait.optimize(knee, speed, params=p, **options) of each (knee, speed, p), in a
    subprocess with BLAS on one thread: a list of Gait, or of dicts (message, constraint) of the
    GaitInfeasible raised."""
    import json
    import subprocess
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    subprocess.run([PYTHON, "-c", _DIRECT, json.dumps(points), json.dumps(options), str(folder)],
                   env=env(), check=True, capture_output=True)
    out = []
    for i in range(len(points)):
        npz = folder / f"{i}.npz"
        out.append(G.load(npz) if npz.exists() else json.loads((folder / f"{i}.json").read_text()))
    return out
