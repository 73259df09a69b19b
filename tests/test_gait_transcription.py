"""The new gait optimiser (issue 16): its exact derivatives against finite differences and against
the core's own inverse dynamics and impact, the minimum under mesh refinement, an independent
optimiser started from its solution, and libraries by continuation. CI-size meshes throughout."""
import numpy as np
import pytest

from biped7 import gait as G
from biped7.core import Core
from biped7.gait import transcription as TR
from biped7.gait.common import bernstein


def _state(rng):
    p = np.array([-0.25, -0.2, 0.3, 0.1, -0.05, -0.05]) + 0.05 * rng.standard_normal(6)
    return p, rng.standard_normal(6), rng.standard_normal(6)


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_gait_point_is_the_core_inverse_dynamics_and_its_jacobian_the_derivative(knee):
    """b7_gait_point: the stance foot held flat at (0, hp) (the core's contact rows), the torques
    those of Core.inverse_dynamics (its general SVD route), the corners those of Core.kinematics;
    every Jacobian column equal to central differences of the values."""
    core = Core(knee)
    rng = np.random.default_rng(3)
    for _ in range(3):
        p, dp, ddp = _state(rng)
        v, J = core.gait_point(p, dp, ddp)
        X, Xd, Xdd = v[:9], v[9:18], v[18:27]
        assert np.array_equal(X[1:7], p) and X[0] == 0
        A, drift, c = core.contact_rows("left", "flat", X, Xd)
        assert np.allclose(c, [0.0, core.params["hp"], 0.0], atol=1e-14)
        assert np.max(np.abs(A @ Xd)) < 1e-13 and np.max(np.abs(A @ Xdd + drift)) < 1e-12
        Gam, F, res, info = core.inverse_dynamics(X, Xd, Xdd, "flat", "none")
        assert info["unique"] and np.max(np.abs(res)) < 1e-9
        assert np.allclose(v[27:33], Gam, atol=1e-9) and np.allclose(v[33:36], F[:3], atol=1e-8)
        k = core.kinematics(X, Xd)
        assert np.allclose(v[36:40], np.concatenate([k["heel"][1], k["toe"][1]]), atol=1e-14)
        for j, corner in enumerate(("heel", "toe")):
            Ac, _, _ = core.contact_rows("right", corner, X, Xd)
            assert np.allclose(v[40 + 2 * j:42 + 2 * j], Ac @ Xd, atol=1e-13)
        u = np.concatenate([p, dp, ddp])
        num = np.empty_like(J)
        h = 1e-6
        for i in range(18):
            a, b = u.copy(), u.copy()
            a[i] += h
            b[i] -= h
            num[:, i] = (core.gait_point(a[:6], a[6:12], a[12:], False)[0]
                         - core.gait_point(b[:6], b[6:12], b[12:], False)[0]) / (2 * h)
        assert np.max(np.abs(J - num) / (1 + np.abs(num))) < 1e-6


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_gait_hessian_is_the_derivative_of_the_weighted_jacobian(knee):
    """b7_gait_hessian (exact second differences in p', differences of the exact Jacobian in p,
    zero p'' blocks) against central differences of nu^T J, J from b7_gait_point, for random weights;
    the batch call equals the point calls."""
    core = Core(knee)
    rng = np.random.default_rng(7)
    P, dP, ddP = (np.array([_state(rng)[i] for _ in range(3)]) for i in range(3))
    nu = rng.standard_normal((3, core.GAIT_NV))
    nu[:, 40:] = 0.0           # corner velocities: excluded (their rows need corner_rates)
    H = core.gait_hessian(P, dP, ddP, nu)
    V, J = core.gait_points(P, dP, ddP, corner_rates=False)
    for i in range(3):
        v1, J1 = core.gait_point(P[i], dP[i], ddP[i], corner_rates=False)
        assert np.array_equal(v1, V[i]) and np.array_equal(J1, J[i])
        u = np.concatenate([P[i], dP[i], ddP[i]])
        num = np.empty((18, 18))
        h = 1e-6
        for k in range(18):
            a, b = u.copy(), u.copy()
            a[k] += h
            b[k] -= h
            ga = nu[i] @ core.gait_point(a[:6], a[6:12], a[12:], corner_rates=False)[1]
            gb = nu[i] @ core.gait_point(b[:6], b[6:12], b[12:], corner_rates=False)[1]
            num[:, k] = (ga - gb) / (2 * h)
        assert np.allclose(H[i], H[i].T)
        assert np.max(np.abs(H[i] - num)) < 1e-5 * np.max(np.abs(num)), np.max(np.abs(H[i] - num))
        assert np.max(np.abs(num[12:, 6:])) < 1e-6 * np.max(np.abs(num))     # the claimed zero blocks
    with pytest.raises(ValueError, match="nu"):
        core.gait_hessian(P, dP, ddP, nu[:2])


def test_gait_point_refuses_nan():
    with pytest.raises(ValueError, match="q3"):
        Core("RK").gait_point([0, 0, np.nan, 0, 0, 0], np.zeros(6), np.zeros(6))


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_touchdown_rows_in_the_core_are_the_impacts_and_their_derivatives(knee):
    """b7_gait_touchdown: its rows are the core's own impacts (b7_impact: the right foot flat with
    the left released, the right heel alone, the right toe alone), corner velocities and ankle at the
    end point; its Jacobian is the central difference of its rows, its Hessian (b7_gait_touchdown_hessian)
    the central difference of w^T J."""
    from biped7.gait.common import relabel
    from biped7.gait.dynamics import _split
    core = Core(knee)
    p, dp, ddp = _state(np.random.default_rng(7))
    rows, J = core.gait_touchdown(p, dp, ddp)
    v, _ = core.gait_point(p, dp, ddp)
    X, Xd = v[:9], v[9:18]
    Xp, imp = core.impact(X, Xd, "none", "flat")
    heel, toe = _split(imp[3:6], core.params)
    lift = [core.contact_rows(0, c, X, Xp)[0][1] @ Xp for c in ("heel", "toe")]
    single = [core.impact(X, Xd, "none", c)[1][4] for c in ("heel", "toe")]
    _, _, c = core.contact_rows(1, "flat", X, Xd)
    ref = np.concatenate([[-v[41], -v[43], v[40], v[42], heel, toe], lift, single,
                          [c[0], c[1] - core.params["hp"]], relabel(Xp)[1:7]])
    assert np.allclose(rows, ref, rtol=1e-10, atol=1e-10)
    u0, h = np.concatenate([p, dp, ddp]), 1e-6
    num = np.empty((18, 18))
    for k in range(18):
        a, b = u0.copy(), u0.copy()
        a[k] += h
        b[k] -= h
        num[:, k] = (core.gait_touchdown(a[:6], a[6:12], a[12:], False)[0]
                     - core.gait_touchdown(b[:6], b[6:12], b[12:], False)[0]) / (2 * h)
    assert np.max(np.abs(J - num) / (1 + np.abs(num))) < 1e-6
    assert np.all(J[:, 12:] == 0)           # no touchdown row depends on p''
    w = np.random.default_rng(8).standard_normal(18)
    H = core.gait_touchdown_hessian(p, dp, ddp, w)
    numH = np.empty((18, 18))
    for k in range(18):
        a, b = u0.copy(), u0.copy()
        a[k] += h
        b[k] -= h
        numH[:, k] = (w @ core.gait_touchdown(a[:6], a[6:12], a[12:])[1]
                      - w @ core.gait_touchdown(b[:6], b[6:12], b[12:])[1]) / (2 * h)
    assert np.allclose(H, H.T)
    assert np.max(np.abs(H - numH)) < 1e-5 * np.max(np.abs(numH))
    with pytest.raises(ValueError, match="q2"):
        core.gait_touchdown([0, np.nan, 0, 0, 0, 0], np.zeros(6), np.zeros(6))


def test_starts_in_processes_give_the_gait_of_starts_in_turn():
    """workers=2 (forked processes) applies the stopping rule to the starts in their order: the same
    starts run, the same gait as workers=1 (CI-size mesh)."""
    kw = dict(intervals=6, strict=False)
    one = G.optimize("RK", 0.4, workers=1, **kw)
    two = G.optimize("RK", 0.4, workers=2, **kw)
    assert [h["start"] for h in one.history] == [h["start"] for h in two.history]
    assert [h.get("cost") for h in one.history] == pytest.approx([h.get("cost") for h in two.history], rel=1e-12)
    assert two.cost == pytest.approx(one.cost, rel=1e-12) and np.allclose(two.X, one.X, atol=1e-12)
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="workers"):
            G.optimize("RK", 0.4, workers=bad)


def _daemon_fork_ok(conn):
    from biped7.gait.solve import _fork_ok
    conn.send(_fork_ok())


def test_starts_stay_in_a_daemonic_worker():
    """Inside a daemonic process (a Dask or multiprocessing worker, which may not have children), or
    off the main thread, the starts run in that process."""
    import multiprocessing as mp
    from biped7.gait.solve import _n_workers
    ctx = mp.get_context("fork")
    r, w = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_daemon_fork_ok, args=(w,), daemon=True)
    p.start()
    assert r.recv() is False
    p.join()
    assert _n_workers(None, 3) == min(2, __import__("os").cpu_count())
    assert _n_workers(None, 1) == 1 and _n_workers(4, 2) == 2
    import threading
    out = []
    t = threading.Thread(target=lambda: out.append(_n_workers(2, 3)))
    t.start()
    t.join()
    assert out == [1]                      # off the main thread (a threaded Dask worker): no fork


@pytest.mark.parametrize("screened", [False, True])
def test_nlp_gradient_jacobian_and_hessian_against_differences(screened):
    """The transcription's cost gradient, constraint Jacobian and Lagrangian Hessian (what IPOPT is
    given) against central differences of its values and of its exact gradient; screened: with a
    random half of the point rows left out (SplineProblem.set_active), the NLP's rows are those rows
    of the full one, in order, and IPOPT's sparsity pattern holds every nonzero of its Jacobian."""
    prob = TR.SplineProblem("RK", 0.4, None, 5, None, 2, 3)
    from biped7.gait.problem import _Problem
    old = _Problem("RK", 0.4, None, 5, None, n_grid=3, n_quad=4)
    zb = old.guess(0.32)
    z = prob.from_bezier(old.alpha_of(zb), zb[0])
    z = z + 0.01 * np.random.default_rng(0).standard_normal(z.size)
    if screened:
        _, g_full, _, J_full = prob.nlp(z)
        n = prob.s_pts.size
        mask = np.random.default_rng(2).random((n, 21)) < 0.5
        prob.set_active(mask)
        keep = np.concatenate([mask.ravel(), np.ones(18, bool)])
    cost, g, grad, J = prob.nlp(z)
    if screened:
        assert g.size == mask.sum() + 18
        assert np.array_equal(g, g_full[keep])
        assert np.max(np.abs(J - J_full[keep])) < 1e-12 * np.max(np.abs(J_full))     # (summation order)
        lo, hi = prob.nlp_bounds(1e-3)
        assert lo.size == hi.size == g.size
        ad = TR._IpoptAdapter(prob, 1.0)
        outside = np.ones(J.shape, bool)
        outside[ad.rows, ad.cols] = False
        assert not np.any(J[outside])
    h = 1e-6
    numg, numJ = np.empty_like(grad), np.empty_like(J)
    for k in range(z.size):
        a, b = z.copy(), z.copy()
        a[k] += h
        b[k] -= h
        ca, ga, _, _ = prob.nlp(a)
        cb, gb, _, _ = prob.nlp(b)
        numg[k], numJ[:, k] = (ca - cb) / (2 * h), (ga - gb) / (2 * h)
    assert np.max(np.abs(grad - numg)) < 1e-6 * np.max(np.abs(numg))
    assert np.max(np.abs(J - numJ) / (1 + np.abs(numJ))) < 1e-6
    lam = np.random.default_rng(1).standard_normal(g.size)
    H = prob.hessian(z, lam, 0.3)

    def gl(x):
        _, _, gr, Jx = prob.nlp(x)
        return 0.3 * gr + Jx.T @ lam
    numH = np.empty_like(H)
    for k in range(z.size):
        a, b = z.copy(), z.copy()
        a[k] += h
        b[k] -= h
        numH[:, k] = (gl(a) - gl(b)) / (2 * h)
    assert np.allclose(H, H.T)
    assert np.max(np.abs(H - numH)) < 1e-5 * np.max(np.abs(numH))


def test_a_screened_solve_is_the_full_solve(monkeypatch):
    """Constraint screening (transcription.SCREEN): a continuation solved with the far point rows left
    out of IPOPT's problem reaches the minimum of the solve given every row (1e-6), feasible on the fine
    grid, and IPOPT was given fewer rows in every solve."""
    opts = dict(intervals=6, nodes=3)
    g1 = G.optimize("RK", 0.4, **opts)
    monkeypatch.setattr(TR, "SCREEN", None)
    full = G.optimize("RK", 0.45, guess=g1, **opts)
    monkeypatch.setattr(TR, "SCREEN", 0.5)
    scr = G.optimize("RK", 0.45, guess=g1, **opts)
    rounds = [r for h in scr.history for r in h.get("rounds", [])]
    assert rounds and all(r[3] > 100 for r in rounds)          # rows screened out of every solve
    assert all(r[3] == 0 for h in full.history for r in h.get("rounds", []))
    assert scr.feasible and all(v >= 0 for v in scr.margins.values())
    assert abs(scr.cost - full.cost) < 1e-6 * full.cost


def test_a_screened_row_that_binds_is_admitted_back():
    """Start: the gait of a torque limit at 0.6 of the free gait's peak torque P; solved with the limit
    at 0.8 P and the rows screened at 0.2: every torque row of the start (at most 0.6 P, a slack of at
    least 0.25) is left out, the screened problem's minimum exceeds 0.8 P, the violated torque rows are
    admitted back, and the solution meets the limit at every point (less the safety) with a torque at
    it, at the minimum of the solve given every row from the same start."""
    from biped7.gait.solve import _fit
    opts = dict(intervals=6, nodes=3)
    P = float(np.max(G.optimize("CK", 0.45, **opts).peak_torques))
    tight = G.optimize("CK", 0.45, limits={"torque": 0.6 * P}, **opts)
    lim = 0.8 * P
    prob = TR.SplineProblem("CK", 0.45, None, 5, {"torque": lim}, 6, 3)
    z0 = _fit(prob, lambda s: tight.reference(s)[0], tight.period)
    start_torque = np.abs(prob.evaluate(prob.alpha_of(z0), z0[0])["Gamma"])
    assert np.max(start_torque) < 0.601 * P
    # the torque rows' slacks at the start: 1 - |Gamma| / limit less the safety, all above 0.2
    assert np.max(np.abs(prob.point_slacks(z0, 1e-3)[:, 15:21] - (1 - start_torque / lim - 1e-3))) < 1e-9
    assert np.min(prob.point_slacks(z0, 1e-3)[:, 15:21]) > 0.2
    z, info = TR.solve_ipopt(prob, z0, screen=0.2, max_iter=300)
    assert info["status"] in (0, 1) and info["admitted"] > 0 and info["screened"] > 0
    torque = np.abs(prob.evaluate(prob.alpha_of(z), z[0])["Gamma"])
    assert np.max(torque) <= lim * (1 - 1e-3) * (1 + 1e-9)
    assert np.max(torque) > lim * (1 - 2e-3)                  # the limit binds
    assert np.min(prob.point_slacks(z, 1e-3)) > -1e-9          # and every other row holds at every point
    zf, _ = TR.solve_ipopt(prob, z0, screen=None, max_iter=300)
    assert abs(prob.cost_of(z) - prob.cost_of(zf)) < 1e-6 * prob.cost_of(zf)


def test_the_minimum_converges_under_mesh_refinement():
    """Doubling the mesh (8 -> 16 intervals; 16 contains 8: uniform knot insertion) changes the
    minimum by less than 0.5 %, and not upwards beyond the solver's tolerance; both feasible on the
    fine grid (401 phases)."""
    g6 = G.optimize("RK", 0.3, intervals=8, nodes=3)
    g12 = G.optimize("RK", 0.3, intervals=16, nodes=3, guess=g6)
    assert g6.feasible and g12.feasible
    assert all(v >= 0 for v in g12.margins.values())
    assert abs(g12.cost - g6.cost) < 0.005 * g6.cost
    assert g12.cost <= g6.cost * (1 + 1e-3)


def test_an_independent_optimiser_from_the_solution_finds_nothing_cheaper():
    """The old optimiser's problem (Bezier polynomials of degree 9: another family, its own constraint
    grid and refinement) solved by SLSQP started from the new optimum: any feasible gait it finds
    costs at least 99 % of the new optimum."""
    from biped7.gait.problem import _Problem
    from biped7.gait.solve import _slsqp, _worst
    new = G.optimize("CK", 0.4, intervals=8, nodes=3)
    M = 9
    prob = _Problem("CK", 0.4, None, M, None, n_grid=41, n_quad=40)
    s = np.linspace(0, 1, 200)
    B = bernstein(M, s)[0]
    # free coefficients z[1:] -> alpha (alpha_of is linear in them): least squares on the design
    cols = []
    for k in range(prob.nz - 1):
        e = np.zeros(prob.nz)
        e[1 + k] = 1.0
        cols.append((B @ prob.alpha_of(e).T).ravel())
    zc = np.linalg.lstsq(np.array(cols).T, new.reference(s)[0].ravel(), rcond=None)[0]
    z0 = np.concatenate([[new.period], zc])
    z, res, _ = _slsqp(prob, z0, 1e-4, (0.1 * prob.Mg) ** 2, 80)
    margins = _worst(prob, z, np.linspace(0, 1, 401))[0]
    cost = prob.terms(z)[0]
    if all(v >= 0 for v in margins.values()):
        assert cost >= 0.99 * new.cost, (cost, new.cost)
    # and the fitted start itself is not cheaper than the new optimum by more than that either
    m0 = _worst(prob, z0, np.linspace(0, 1, 401))[0]
    if all(v >= 0 for v in m0.values()):
        assert prob.terms(z0)[0] >= 0.99 * new.cost


def test_library_continues_from_the_neighbour():
    """The anchor's cold minimum (0.15 m/s) is continued both ways and each speed keeps the cheaper gait,
    so 0.2 m/s, not an anchor, reaches the cold start's minimum (within 1 %) where the upward-only
    continuation from 0.1 m/s follows a dearer branch (on this mesh 104.9 against the cold 9.19,
    measured with passes=0, anchors=[]); a speed without a gait is kept as its GaitInfeasible."""
    opts = dict(intervals=6, nodes=3)
    lib = G.library("CK", [0.2, 0.15, 0.1, 3.5], anchors=[0.15], progress=False, **opts)
    assert list(lib) == [0.1, 0.15, 0.2, 3.5]
    g = lib[0.2]
    assert isinstance(lib[3.5], G.GaitInfeasible) and lib[3.5].constraint == "speed"
    assert g.history[0]["start"] == "guess" and g.history[0]["feasible"] and len(g.history) == 1
    cold = G.optimize("CK", 0.2, **opts)
    assert g.feasible and g.cost <= cold.cost * (1 + 1e-2)
    # the continuation: one solve; the cold start: its coarse starts and the fine solve from their minimum
    assert g.history[0]["n_eval"] < sum(h["n_eval"] for h in cold.history)
    assert G.fastest(lib) == (0.2, lib[3.5])
    with pytest.raises(ValueError, match="speeds"):
        G.library("CK", [], progress=False)
    with pytest.raises(ValueError, match="speeds"):
        G.library("CK", [0.3, float("nan")], progress=False)
    with pytest.raises(ValueError, match="anchors"):
        G.library("CK", [0.3, 0.35], anchors=[0.4], progress=False)
    with pytest.raises(ValueError, match="passes"):
        G.library("CK", [0.3, 0.35], passes=-1, progress=False)


def test_a_version_1_bezier_gait_still_loads_and_is_its_bernstein_polynomial(tmp_path):
    """Format 1 (Bezier gaits, no knots member): loaded as the B-spline without interior knots, its
    reference the Bernstein polynomial of its coefficients."""
    import json
    rng = np.random.default_rng(2)
    M = 5
    alpha = rng.standard_normal((6, M + 1)) * 0.2
    n = 5
    meta = {"format_version": 1, "knee": "RK", "speed": 0.4, "step_length": 0.3, "period": 0.75, "cost": 1.0,
            "cost_of_transport": 0.1, "start": {}, "margins": {}, "impact": {}, "degree": M,
            "method": "slsqp", "solve_time": 1.0, "params": Core("RK").params, "limits": dict(G.DEFAULT_LIMITS)}
    arrays = dict(peak_torques=np.zeros(6), time=np.linspace(0, 0.75, n), X=np.zeros((n, 9)), Xd=np.zeros((n, 9)),
                  Xdd=np.zeros((n, 9)), Gamma=np.zeros((n, 6)), F=np.zeros((n, 3)), alpha=alpha)
    np.savez(tmp_path / "v1.npz", meta=np.array(json.dumps(meta)), **arrays)
    g = G.load(tmp_path / "v1.npz")
    s = np.linspace(0, 1, 9)
    B0, B1, B2 = bernstein(M, s)
    p, dp, ddp = g.reference(s)
    assert np.allclose(p, B0 @ alpha.T, atol=1e-13)
    assert np.allclose(dp, B1 @ alpha.T / 0.75, atol=1e-12)
    assert np.allclose(ddp, B2 @ alpha.T / 0.75 ** 2, atol=1e-11)
