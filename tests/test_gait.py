"""biped7.gait: an optimised gait re-checked independently of the optimiser's own constraint code.

Every check recomputes its quantity from the gait's X(t), Xd(t), Gamma(t) with the C core's public
binding (kinematics, contact rows, forward dynamics, impact, centre of pressure) or with scipy's
B-splines (the design's knots and coefficients); nothing is read back from the optimiser's
constraint vector. The gait is the new optimiser's (IPOPT on the direct transcription).
"""
import numpy as np
import pytest
from scipy.interpolate import BSpline

from biped7 import gait as G
from biped7.core import Core

KNEE, SPEED = "RK", 0.4


@pytest.fixture(scope="module")
def gait():
    # CI-size: a coarse mesh, one start (the full study is examples/gait_ck_vs_rk.py)
    return G.optimize(KNEE, SPEED, intervals=6, nodes=3, starts=[0.3])


@pytest.fixture(scope="module")
def core():
    return Core(KNEE)


@pytest.fixture(scope="module")
def fine(gait):
    return gait.sample(1001)


def _bezier(gait):
    """q1..q6 and their first two time derivatives as scipy B-splines on [0, T] (the design)."""
    b = BSpline(np.asarray(gait.knots) * gait.period, gait.alpha.T, gait.degree)
    return b, b.derivative(1), b.derivative(2)


def test_interface_fields(gait):
    assert gait.knee == KNEE and gait.speed == SPEED
    assert gait.step_length == pytest.approx(SPEED * gait.period, rel=1e-12)
    n = gait.time.size
    assert gait.X.shape == (n, 9) and gait.Xd.shape == (n, 9) and gait.Gamma.shape == (n, 6)
    assert gait.time[0] == 0 and gait.time[-1] == pytest.approx(gait.period)
    assert set(gait.start) == {f"{p}{n}" for p in ("", "d") for n in
                               ("q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH")}
    assert all(v >= 0 for v in gait.margins.values()), gait.margins


def test_motion_is_the_bezier_design_and_stays_on_the_stance_foot(gait, core, fine):
    t, X, Xd, Xdd, Gam, F = fine
    q, dq, ddq = (b(t) for b in _bezier(gait))
    assert np.max(np.abs(X[:, 1:7] - q)) < 1e-12
    assert np.max(np.abs(Xd[:, 1:7] - dq)) < 1e-10
    assert np.max(np.abs(Xdd[:, 1:7] - ddq)) < 1e-8
    # left foot flat with the ankle at x = 0, and not moving
    err = max(core.constraint_error(x, "flat", "none", (0.0, 0.0)) for x in X[::10])
    assert err < 1e-12
    for i in range(0, t.size, 50):
        A, drift, _ = core.contact_rows("left", "flat", X[i], Xd[i])
        assert np.max(np.abs(A @ Xd[i])) < 1e-12


def test_forward_dynamics_of_the_torques_reproduces_the_design(gait, core, fine):
    """The core's FD of the gait's torques gives the designed (Bezier) accelerations to 1e-9, and
    the core's own inverse dynamics gives the same torques."""
    t, X, Xd, Xdd, Gam, F = fine
    ddq = _bezier(gait)[2](t)
    worst_fd = worst_id = 0.0
    for i in range(0, t.size, 5):
        xdd, Ff, info = core.forward_dynamics(X[i], Xd[i], Gam[i], "flat", "none")
        worst_fd = max(worst_fd, np.max(np.abs(xdd[1:7] - ddq[i])), np.max(np.abs(xdd - Xdd[i])))
        g_id, _, res, info = core.inverse_dynamics(X[i], Xd[i], Xdd[i], "flat", "none")
        assert info["unique"]
        worst_id = max(worst_id, np.max(np.abs(g_id - Gam[i])))
        assert np.allclose(Ff[:3], F[i], atol=1e-8)
    assert worst_fd < 1e-9
    assert worst_id < 1e-9
    # and the hip really moves with those accelerations (finite differences of the velocities)
    dt = t[1] - t[0]
    num = (Xd[2:, 7:] - Xd[:-2, 7:]) / (2 * dt)
    assert np.max(np.abs(num - Xdd[1:-1, 7:])) < 1e-4


def test_constraints_hold_on_a_fine_grid(gait, core, fine):
    t, X, Xd, Xdd, Gam, F = fine
    p, L = core.params, gait.limits
    Mg = core.total_mass * p["g"]
    s = t / gait.period
    kin = [core.kinematics(X[i], Xd[i]) for i in range(t.size)]
    for i in range(t.size):
        _, Ff, _ = core.forward_dynamics(X[i], Xd[i], Gam[i], "flat", "none")
        Fx, Fz, My = Ff[:3]
        assert Fz >= L["min_normal_force"] * Mg
        assert abs(Fx) <= p["mu"] * Fz
        x, ok = core.center_of_pressure(X[i], "left", "flat", Ff[:3])
        assert ok and -p["lp"] + L["cop_margin"] <= x <= p["Lp"] - p["lp"] - L["cop_margin"]
        k = kin[i]
        if 0 < s[i] < 1:
            prof = L["clearance"] * (4 * s[i] * (1 - s[i])) ** 2
            assert k["heel"][1][1] >= prof and k["toe"][1][1] >= prof
        assert np.all(np.abs(k["dth"]) <= L["joint_speed"])
    assert np.max(np.abs(Gam)) <= L["torque"]
    flex = np.concatenate([X[:, 2] - X[:, 1], X[:, 3] - X[:, 4]])
    assert flex.min() >= L["knee_flexion_min"] and flex.max() <= L["knee_flexion_max"]
    # clearance of 1 cm at mid-step (the profile's peak)
    mid = kin[t.size // 2]
    assert min(mid["heel"][1][1], mid["toe"][1][1]) >= 0.01
    # touchdown: right sole flat on the ground at x = d, both corners moving down
    k = kin[-1]
    assert abs(k["heel"][1][1]) < 1e-12 and abs(k["toe"][1][1]) < 1e-12
    assert k["ankle"][1][0] == pytest.approx(gait.step_length, abs=1e-12)
    for corner in ("heel", "toe"):
        A, _, _ = core.contact_rows("right", corner, X[-1], Xd[-1])
        assert (A @ Xd[-1])[1] <= -L["landing_speed"]


def test_impact_is_consistent_and_the_gait_periodic(gait, core, fine):
    t, X, Xd, *_ = fine
    p = core.params
    Xp, imp = core.impact(X[-1], Xd[-1], "none", "flat")
    # landing foot: heel and toe impulses (moment balance about the ankle) both push
    Px, Pz, My = imp[3:6]
    toe = (My - p["hp"] * Px + p["lp"] * Pz) / p["Lp"]
    heel = Pz - toe
    assert heel >= 0 and toe >= 0
    assert np.all(imp[:3] == 0)
    for corner in ("heel", "toe"):
        A, _, _ = core.contact_rows("right", corner, X[-1], Xp)
        assert np.max(np.abs(A @ Xp)) < 1e-12          # landing corners stop
        A, _, _ = core.contact_rows("left", corner, X[-1], Xp)
        assert (A @ Xp)[1] > 0                        # released rear corners move up
    # holding the rear foot too would need a pulling impulse: that set is not the consistent one
    _, imp2 = core.impact(X[-1], Xd[-1], "flat", "flat")
    toe2 = (imp2[2] - p["hp"] * imp2[0] + p["lp"] * imp2[1]) / p["Lp"]
    assert min(toe2, imp2[1] - toe2) < 0
    chosen = G.consistent_impact(core, X[-1], Xd[-1], "right")
    assert chosen["contacts"] == ("none", "flat") and chosen["consistent"]
    # periodic: legs swapped and the hip moved back by d give the start again
    Xs = G.relabel(X[-1]).copy()
    Xs[7] -= gait.step_length
    assert np.max(np.abs(Xs - X[0])) < 1e-8
    assert np.max(np.abs(G.relabel(Xp) - Xd[0])) < 1e-8
    start = np.array([gait.start[n] for n in ("q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH")])
    assert np.max(np.abs(start - X[0])) < 1e-14


def test_cost_recomputed(gait, fine):
    """C = (1/d) int Gamma^T Gamma dt by Simpson on the fine samples, against the reported cost."""
    from scipy.integrate import simpson
    t, X, Xd, Xdd, Gam, F = fine
    C = simpson(np.sum(Gam ** 2, axis=1), x=t) / gait.step_length
    assert C == pytest.approx(gait.cost, rel=1e-6)


def test_a_speed_beyond_walking_fails_at_once(monkeypatch):
    """v^2/(g L) >= 1: no stance leg can vault the body that fast; refused before any solve (the
    transcription is never built)."""
    from biped7.gait import transcription
    monkeypatch.setattr(transcription.SplineProblem, "__init__", lambda *a, **k: pytest.fail("solved"))
    for v in (3.0, 1e6):
        with pytest.raises(G.GaitInfeasible) as e:
            G.optimize("RK", v)
        assert e.value.constraint == "speed" and "Froude" in str(e.value) and f"{v!r}" in str(e.value)


def test_an_impossible_limit_names_what_to_relax():
    """A torque limit no gait meets: the error names the limit and the value that would do."""
    with pytest.raises(G.GaitInfeasible) as e:
        G.optimize("CK", 0.4, intervals=4, nodes=3, starts=[0.3], limits={"torque": 1.0}, refine=0, maxiter=25)
    msg = str(e.value)
    assert e.value.constraint in e.value.margins and e.value.margins[e.value.constraint] < 0
    assert f"'{e.value.constraint}' is violated" in msg and "0.4 m/s" in msg
    # every violated constraint comes with the limit to change and its new value (limit -/+ slack)
    key = {"clearance": ("clearance", 1), "knee_hyperextension": ("knee_flexion_min", 1),
           "torque": ("torque", -1), "joint_speed": ("joint_speed", -1), "cop": ("cop_margin", 1),
           "knee_flexion_max": ("knee_flexion_max", -1)}
    L = dict(G.DEFAULT_LIMITS, torque=1.0)
    floor = {"clearance": 1e-4, "cop_margin": 0.0}
    for name, m in e.value.margins.items():
        if m < 0 and name in key:
            k, sign = key[name]
            advice = msg.split(f"{name}: limits={{'{k}': ")[1]
            needed = float(advice.split("}")[0])
            if L[k] + sign * m < floor.get(k, -np.inf):      # no value of that limit is enough
                assert needed == floor[k] and advice.split(";")[1].split(")")[1].startswith(" is not enough")
            else:
                assert needed == pytest.approx(L[k] + sign * m, rel=1e-3, abs=1e-6)


@pytest.mark.parametrize("kw, word", [({"degree": 2}, "degree"), ({"speed": -0.1}, "speed"),
                                      ({"speed": float("nan")}, "speed"), ({"knee": "XK"}, "knee"),
                                      ({"method": "bfgs"}, "method"), ({"limits": {"torqe": 1}}, "torqe"),
                                      ({"limits": {"torque": float("nan")}}, "torque"),
                                      ({"limits": {"torque": -1}}, "torque"),
                                      ({"starts": []}, "starts"), ({"starts": [float("inf")]}, "starts"),
                                      ({"speed": 1e6}, "speed"), ({"speed": "fast"}, "speed"),
                                      ({"method": "slsqp-bezier", "degree": 3}, "degree")])
def test_bad_requests(kw, word, monkeypatch):
    """Each bad argument is a ValueError naming it, raised before any solve."""
    from biped7.gait import problem, transcription
    monkeypatch.setattr(transcription.SplineProblem, "__init__", lambda *a, **k: pytest.fail("solved"))
    monkeypatch.setattr(problem._Problem, "__init__", lambda *a, **k: pytest.fail("solved"))
    args = dict(knee="CK", speed=0.4)
    args.update(kw)
    with pytest.raises(ValueError, match=word):
        G.optimize(args.pop("knee"), args.pop("speed"), **args)


def test_save_and_load_keep_every_field(gait, tmp_path):
    """A saved gait loads back equal, field by field (arrays bit for bit), and resamples the same motion."""
    import dataclasses
    path = gait.save(tmp_path / "g")
    assert path.endswith(".npz")
    back = G.load(path)
    for f in dataclasses.fields(G.Gait):
        a, b = getattr(gait, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), f.name
        elif f.name == "impact":
            assert a["contacts"] == b["contacts"] and a["consistent"] == b["consistent"]
            assert a["corner_impulse"] == b["corner_impulse"]
            assert np.array_equal(a["Xd_plus"], b["Xd_plus"]) and np.array_equal(a["impulse"], b["impulse"])
        else:
            assert a == b, f.name
    s = np.linspace(0, 1, 7)
    for u, v in zip(gait.sample(s=s), back.sample(s=s)):
        assert np.array_equal(u, v)


def test_load_refuses_what_is_not_a_gait(gait, tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="missing member"):
        G.load(tmp_path / "other.npz")
    (tmp_path / "text.npz").write_text("not an archive")
    with pytest.raises(ValueError, match="not a saved gait"):
        G.load(tmp_path / "text.npz")
    import json
    p = gait.save(tmp_path / "g")
    with np.load(p) as z:
        members = {k: z[k] for k in z.files}
    meta = json.loads(str(members["meta"]))
    meta["format_version"] = 99
    members["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "v99.npz", **members)
    with pytest.raises(ValueError, match="format_version = 99"):
        G.load(tmp_path / "v99.npz")


def test_gait_infeasible_pickles():
    """A GaitInfeasible crosses process boundaries (Dask workers pickle what a task raises)."""
    import pickle
    e = G.GaitInfeasible("no CK gait at 3 m/s: 'speed' is violated", "speed", {"speed": -1.5})
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is G.GaitInfeasible and str(back) == str(e)
    assert back.constraint == "speed" and back.margins == {"speed": -1.5}
