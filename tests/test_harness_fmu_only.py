"""The harness needs only the FMU (issue 8): the contact Jacobian and D come from the FMU's exact
directional derivatives, equal to the C core's matrices; linearize, lqr and simulate run in a process
where the core library cannot be loaded."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import biped7
from biped7.core import Core

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_contact_jacobian_and_inertia_from_the_fmu_equal_the_core(knee):
    core = Core(knee, {"m3": 18.0, "l1": 0.42})
    params = {"m3": 18.0, "l1": 0.42}
    rng = np.random.default_rng(5)
    X0, _ = core.default_state()
    for _ in range(3):
        X = X0 + rng.uniform(-0.3, 0.3, 9)
        D = biped7.mass_matrix(X, knee=knee, params=params)
        Dc = core.dynamics_terms(X)[0]
        assert np.max(np.abs(D - Dc)) <= 1e-13 * np.max(np.abs(Dc))
        for left, right in (("flat", "flat"), ("heel", "toe"), ("toe", "none"), ("none", "heel")):
            A = biped7.contact_jacobian(X, knee=knee, contact_left=left, contact_right=right, params=params)
            Ac = np.vstack([core.contact_rows(f, k, X)[0] for f, k in (("left", left), ("right", right))])
            assert A.shape == Ac.shape and np.max(np.abs(A - Ac)) <= 1e-13, (left, right)


def test_linearize_lqr_simulate_without_the_core_library(tmp_path):
    script = """
import numpy as np, biped7
from biped7 import poses
import biped7.core as core
try:
    core.Core("RK")
except Exception as e:
    print("core unavailable:", type(e).__name__)
else:
    raise SystemExit("the core library loaded: the test would prove nothing")
mode = dict(knee="RK", contact_left="flat", contact_right="flat")
sys_ = biped7.linearize(None, biped7.equilibrium_torques(None, **mode)[0], **mode)
ctrl = biped7.lqr(None, **mode)
r = biped7.simulate(0.2, start={"dq6": 0.3}, torques=ctrl, **mode)
print("states", sys_.nstates, "K", ctrl.K.shape, "q6 end", abs(r["q6"][-1]))
"""
    env = {k: v for k, v in os.environ.items() if not k.startswith("BIPED7_")}
    env["BIPED7_CORE_LIB"] = str(tmp_path / "no_such_libbiped7.so")
    env["BIPED7_FMU"] = str(ROOT / "dist" / "Biped7.fmu")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, cwd=tmp_path,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "core unavailable" in r.stdout
    line = [l for l in r.stdout.splitlines() if l.startswith("states")][0]
    assert line.split()[1] == "6" and "(6, 6)" in line      # double flat support: 3 minimal coordinates x 2
    assert float(line.split()[-1]) < 0.3                     # the push is being caught
