"""The core against the 20 reference records of tests/data/vectors.json (an independent symbolic
derivation, checked against Pinocchio): every matrix, the constrained accelerations and forces, the
energies, the actuator angles and the points.

Errors are relative to the largest entry of the reference quantity (norm-wise, so that entries that
happen to be near zero do not demand impossible digits): 1e-12 on matrices, energies, angles and
points, 1e-10 on X'' and F (they come out of a linear solve)."""
import json
from pathlib import Path

import numpy as np
import pytest

from biped7.core import Core

VECTORS = Path(__file__).resolve().parent / "data" / "vectors.json"   # part of the repository (tests/data/README.md)
RECORDS = json.loads(VECTORS.read_text())["records"]
IDS = [f"{i}-{r['knee']}-{r['left_kind']}-{r['right_kind']}" for i, r in enumerate(RECORDS)]

MAT_TOL = 1e-12
SOLVE_TOL = 1e-10


def relerr(got, ref):
    got, ref = np.asarray(got, float), np.asarray(ref, float)
    assert got.shape == ref.shape, (got.shape, ref.shape)
    scale = np.max(np.abs(ref)) if ref.size else 0.0
    diff = np.max(np.abs(got - ref)) if ref.size else 0.0
    return diff / scale if scale > 0 else diff


@pytest.fixture(scope="module")
def cores():
    cache = {}

    def get(rec):
        key = (rec["knee"], tuple(sorted(rec["params"].items())))
        if key not in cache:
            cache[key] = Core(rec["knee"], rec["params"])
        return cache[key]
    return get


def test_vectors_present():
    assert len(RECORDS) == 20
    kinds = {(r["left_kind"], r["right_kind"]) for r in RECORDS}
    assert {r["knee"] for r in RECORDS} == {"CK", "RK"}
    assert len(kinds) >= 10


@pytest.mark.parametrize("rec", RECORDS, ids=IDS)
def test_matrices(rec, cores):
    core = cores(rec)
    X, Xd = np.array(rec["X"]), np.array(rec["Xd"])
    D, H, Q = core.dynamics_terms(X, Xd)
    assert relerr(D, rec["D"]) <= MAT_TOL
    assert relerr(H, rec["H"]) <= MAT_TOL
    assert relerr(Q, rec["Q"]) <= MAT_TOL
    assert relerr(core.input_matrix(), rec["B"]) <= MAT_TOL
    # D is exactly symmetric (it is built entry by entry, both halves from one value)
    assert np.array_equal(D, D.T)


@pytest.mark.parametrize("rec", RECORDS, ids=IDS)
def test_contact_rows(rec, cores):
    core = cores(rec)
    X, Xd = np.array(rec["X"]), np.array(rec["Xd"])
    for foot in ("left", "right"):
        kind = rec[f"{foot}_kind"]
        A, adot, c = core.contact_rows(foot, kind, X, Xd)
        ref_A, ref_a = np.array(rec[f"A_{foot}"]), np.array(rec[f"Adot_Xd_{foot}"])
        if kind == "none":
            assert A.shape == (0, 9) and ref_A.size == 0 and ref_a.size == 0
            continue
        assert A.shape == ref_A.shape
        assert relerr(A, ref_A) <= MAT_TOL
        assert relerr(adot, ref_a) <= MAT_TOL
        # the constrained coordinates are the reference points
        pts = rec["points"]
        if kind == "flat":
            assert relerr(c, pts[f"ankle_{foot}"] + [X[0 if foot == "left" else 5]]) <= MAT_TOL
        else:
            assert relerr(c, pts[f"{kind}_{foot}"]) <= MAT_TOL


@pytest.mark.parametrize("rec", RECORDS, ids=IDS)
def test_forward_dynamics(rec, cores):
    core = cores(rec)
    X, Xd, G = np.array(rec["X"]), np.array(rec["Xd"]), np.array(rec["Gamma"])
    Xdd, F, info = core.forward_dynamics(X, Xd, G, rec["left_kind"], rec["right_kind"])
    assert relerr(Xdd, rec["Xdd"]) <= SOLVE_TOL
    ref_F = np.zeros(6)
    nrows = 0
    for k, foot in enumerate(("left", "right")):
        f = np.array(rec[f"F_{foot}"], float)
        ref_F[3 * k:3 * k + f.size] = f
        nrows += f.size
        assert f.size == {"none": 0, "flat": 3, "heel": 2, "toe": 2}[rec[f"{foot}_kind"]]
    assert info["nrows"] == nrows
    assert not info["redundant"]
    if nrows:
        assert relerr(F, ref_F) <= SOLVE_TOL
    # entries of absent rows (no contact; the moment of a heel/toe contact) are exactly zero
    for k, foot in enumerate(("left", "right")):
        n = len(rec[f"F_{foot}"])
        assert np.all(F[3 * k + n:3 * k + 3] == 0)


@pytest.mark.parametrize("rec", RECORDS, ids=IDS)
def test_energies_theta_points(rec, cores):
    core = cores(rec)
    X, Xd = np.array(rec["X"]), np.array(rec["Xd"])
    k = core.kinematics(X, Xd)
    assert abs(k["Ekin"] - rec["kinetic"]) <= MAT_TOL * abs(rec["kinetic"])
    assert abs(k["Epot"] - rec["potential"]) <= MAT_TOL * abs(rec["potential"])
    assert relerr(k["th"], rec["theta"]) <= MAT_TOL
    # dth = B^T Xd with the reference B (th is linear in X)
    assert relerr(k["dth"], np.array(rec["B"]).T @ Xd) <= MAT_TOL
    pts = rec["points"]
    for name, value in pts.items():
        if name == "com_total":
            got = k["com"]
        else:
            what, foot = name.rsplit("_", 1)
            got = k[what][0 if foot == "left" else 1]
        # points: relative to the size of the robot (1 m), since a coordinate may be near zero
        assert np.max(np.abs(np.asarray(got) - value)) <= MAT_TOL * max(1.0, np.max(np.abs(value))), name
