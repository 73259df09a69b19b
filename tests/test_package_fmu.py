"""The FMU as a shipped file: the mode it is written with, its units, and the kinematic outputs a
drawing needs (checked against the geometry of the sole and legs as the conventions define it, written out here
independently of the C core), so that the harness draws from the FMU alone."""
import os
import stat
import subprocess
import sys

import numpy as np
import pytest

import fmu_support as S

ROOT = S.ROOT


def test_fmu_written_with_the_users_umask(tmp_path):
    """build_fmu.py replaces the output atomically from a file it creates itself: under umask 022 the
    FMU is 0644 (readable by the other users of a shared install), under 077 it is 0600."""
    for umask, mode in ((0o022, 0o644), (0o077, 0o600)):
        out = tmp_path / f"u{umask:o}" / "Biped7.fmu"
        # -O0: the file's mode does not depend on the code's optimisation (a third of the build time)
        r = subprocess.run([sys.executable, str(ROOT / "fmu_src" / "build_fmu.py"), "--out", str(out),
                            "--build-dir", str(tmp_path / f"b{umask:o}"), "--cflags=-std=c99 -O0"],
                           preexec_fn=lambda u=umask: os.umask(u), capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert stat.S_IMODE(out.stat().st_mode) == mode, (oct(umask), oct(out.stat().st_mode))
        assert not [p for p in out.parent.iterdir() if p.name != out.name], "temporary file left behind"


def test_dimensionless_reals_have_unit_1():
    """Every Real has a unit; the dimensionless ones (mu, solver_tolerance) the unit 1 (no base unit);
    constraint_error, mixed m / rad, alone has none and says so in its description."""
    md = S.model_description()
    units = {u.name: u for u in md.unitDefinitions}
    assert "1" in units
    base = units["1"].baseUnit
    assert base is not None and all(getattr(base, k) == 0 for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["mu"].unit == "1" and by_name["solver_tolerance"].unit == "1"
    no_unit = [v.name for v in md.modelVariables if v.type == "Real" and not v.unit]
    assert no_unit == ["constraint_error"]
    d = by_name["constraint_error"].description
    assert "mixed" in d and " m " in d and "rad" in d


# ---- kinematic outputs ---------------------------------------------------------------------------
def _down(a):
    return np.array([np.sin(a), -np.cos(a)])


def _points(knee, X, p):
    """model_spec.md section 9: knee, ankle and body CoM points of both legs, and the trunk CoM."""
    q = X[:7]
    H = np.array([X[7], X[8]])
    out = {}
    for s, (foot, shin, thigh) in (("L", (0, 1, 2)), ("R", (5, 4, 3))):
        if knee == "CK":
            K = H + p["l2"] * _down(q[thigh])
            A = K + p["l1"] * _down(q[shin])
            shin_com = K + p["s1"] * _down(q[shin])
        else:
            rho = p["r1"] + p["r2"]
            gamma = (p["r1"] * q[shin] + p["r2"] * q[thigh]) / rho
            C2 = H + (p["l2"] - p["r2"]) * _down(q[thigh])
            C1 = C2 + rho * _down(gamma)
            K = C2 + p["r2"] * _down(gamma)
            A = C1 + (p["l1"] - p["r1"]) * _down(q[shin])
            shin_com = C1 + (p["s1"] - p["r1"]) * _down(q[shin])
        c, sn = np.cos(q[foot]), np.sin(q[foot])
        out["Knee" + s], out["Ankle" + s] = K, A
        out["CoMShin" + s] = shin_com
        out["CoMThigh" + s] = H + p["s2"] * _down(q[thigh])
        out["CoMFoot" + s] = A + np.array([p["sx"] * c + p["sz"] * sn, p["sx"] * sn - p["sz"] * c])
    out["CoMTrunk"] = H + p["s3"] * np.array([-np.sin(q[6]), np.cos(q[6])])
    return out


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_kinematic_outputs_match_the_geometry(knee):
    """At random poses in flight (no contact: no projection, the start is the state) and non-default
    parameters, every knee, ankle and body CoM output equals the specification's formula to 1e-14 m, and
    the mass-weighted body CoMs give the FMU's whole-body xCoM, zCoM."""
    rng = np.random.default_rng(8)
    params = dict(l1=0.43, l2=0.37, s1=0.21, s2=0.15, s3=0.33, sx=0.05, sz=0.03, r1=0.05, r2=0.03,
                  m0=0.9, m1=2.7, m2=6.5, m3=19.0)
    defaults = {v.name: float(v.start) for v in S.model_description().modelVariables
                if v.causality == "parameter" and v.type == "Real"}
    p = dict(defaults, **params)
    for _ in range(5):
        X = np.concatenate([rng.uniform(-0.8, 0.8, 7), rng.uniform(-0.3, 0.3, 1), rng.uniform(0.5, 1.2, 1)])
        pts = _points(knee, X, p)
        s = S.Slave()
        s.start(start=dict(zip(S.X_NAMES, map(float, X))), params=params, knee=S.KNEES[knee],
                contact_left=0, contact_right=0)
        y = {n: s.get(n) for n in [a + k for k in pts for a in "xz"] + ["xCoM", "zCoM", "xH", "zH"]}
        s.free()
        assert np.allclose([y["xH"], y["zH"]], X[7:], atol=0, rtol=0)
        for name, pt in pts.items():
            assert abs(y["x" + name] - pt[0]) < 1e-14 and abs(y["z" + name] - pt[1]) < 1e-14, (knee, name)
        M = 2 * (p["m0"] + p["m1"] + p["m2"]) + p["m3"]
        for a in "xz":
            com = sum(p[m] * (y[f"{a}CoM{b}L"] + y[f"{a}CoM{b}R"])
                      for m, b in (("m0", "Foot"), ("m1", "Shin"), ("m2", "Thigh"))) + p["m3"] * y[f"{a}CoMTrunk"]
            assert com / M == pytest.approx(y[a + "CoM"], abs=1e-14)


def test_kinematic_outputs_are_state_only_and_in_their_block():
    """The new points depend on the state alone (no direct feedthrough) and sit in the 400 block of
    value references, apart from the table's other groups."""
    md = S.model_description()
    names = {f"{a}{p}{s}" for p in ("Knee", "Ankle", "CoMFoot", "CoMShin", "CoMThigh") for s in "LR" for a in "xz"}
    names |= {"xCoMTrunk", "zCoMTrunk"}
    by_name = {v.name: v for v in md.modelVariables}
    assert names <= set(by_name)
    for n in names:
        v = by_name[n]
        assert (v.causality, v.variability, v.initial, v.unit) == ("output", "continuous", "calculated", "m"), n
        assert 400 <= v.valueReference < 500, n
    outputs = {u.variable.name: u for u in md.outputs}
    states = set(S.X_NAMES + S.XD_NAMES)   # the continuous states of Model Exchange
    assert all({d.name for d in outputs[n].dependencies} == states for n in names)   # no input among them


def test_drawing_needs_only_the_fmu(monkeypatch, tmp_path):
    """plotting draws a run with the core's ctypes library unavailable, and its points are the FMU's
    outputs of that row (a knee bent by a push: the CK left knee stays at the thigh's end)."""
    import biped7
    import biped7.core
    from biped7 import plotting

    def no_core(*a, **k):
        raise AssertionError("the drawing used the core's ctypes binding")

    monkeypatch.setattr(biped7.core, "_load", no_core)
    res = biped7.simulate(0.05, knee="CK", contact_right="none", start={"dq6": 0.3})
    pts = plotting.figure_points(res[-1])
    row = res[-1]
    l2 = float(next(v.start for v in S.model_description().modelVariables if v.name == "l2"))
    assert np.allclose(pts["left"][0], [row["xH"], row["zH"]])
    assert np.linalg.norm(pts["left"][1] - pts["left"][0]) == pytest.approx(l2, abs=1e-12)
    assert np.allclose(pts["foot_right"][1], [row["xHeelR"], row["zHeelR"]])
    png = plotting.snapshot(res, tmp_path / "s.png", times=[0.0, 0.05])
    gif = plotting.animate(res, tmp_path / "a.gif", fps=50)
    assert png.stat().st_size > 1000 and gif.stat().st_size > 1000
