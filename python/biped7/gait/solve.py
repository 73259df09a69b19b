"""Solving the gait problem: SLSQP (or the paper's simplex with penalties), several starts,
refinement of the constraint grid, and :func:`optimize`."""
from __future__ import annotations

import time as _time

import numpy as np

from .. import core as _core
from .common import GaitInfeasible
from .dynamics import consistent_impact
from .problem import _Evaluator, _Problem, _bounds
from .result import Gait

def _polish_eq(ev, z, lo, hi, tol=1e-12, iters=8):
    """Gauss-Newton (least change) steps onto the equality constraints after SLSQP: the
    periodicity is then met to ~1e-12, not to the solver's tolerance."""
    for _ in range(iters):
        h = ev.eq(z)
        if np.max(np.abs(h)) < tol:
            break
        J = ev.eq_jac(z)
        z = np.clip(z - np.linalg.lstsq(J, h, rcond=None)[0], lo, hi)
    return z


def _slsqp(prob, z0, safety, cost_scale, maxiter):
    from scipy.optimize import minimize
    ev = _Evaluator(prob, safety, cost_scale)
    lo, hi = _bounds(prob)
    cons = [{"type": "eq", "fun": ev.eq, "jac": ev.eq_jac},
            {"type": "ineq", "fun": ev.ineq, "jac": ev.ineq_jac}]
    res = minimize(ev.fun, np.clip(z0, lo, hi), jac=ev.grad, method="SLSQP", constraints=cons,
                   bounds=list(zip(lo, hi)), options={"maxiter": maxiter, "ftol": 1e-9})
    z = _polish_eq(ev, res.x, lo, hi)
    return z, res, ev.n_eval


def _penalty_nm(prob, z0, cost_scale, maxfev, rho=1e4):
    """The paper's method: the simplex (Nelder-Mead) on cost + rho * (sum of squared violations)."""
    from scipy.optimize import minimize
    ev = _Evaluator(prob, 0.0, cost_scale)
    lo, hi = _bounds(prob)

    def pen(z):
        if np.any(z < lo) or np.any(z > hi):
            return 1e12
        try:
            v = ev.values(z)
        except _core.CoreError:
            return 1e12
        viol = np.minimum(v[1 + ev.neq:], 0.0)
        return v[0] + rho * (float(v[1:1 + ev.neq] @ v[1:1 + ev.neq]) * 1e2 + float(viol @ viol))

    res = minimize(pen, np.clip(z0, lo, hi), method="Nelder-Mead",
                   options={"maxfev": maxfev, "xatol": 1e-10, "fatol": 1e-12, "adaptive": True})
    return res.x, res, ev.n_eval


def _worst(prob, z, s_fine):
    """Natural margins on the fine grid, and the fine phases where a point constraint is tight."""
    _, eq, pp, end, raw = prob.terms(z, s_fine)
    return raw["natural"], pp.min(axis=1), raw


def _make_gait(prob, z, method, elapsed, n_out, s_fine, history):
    T = float(z[0])
    alpha = prob.alpha_of(z)
    cost, eq, pp, end, raw = prob.terms(z)
    margins, _, fine_raw = _worst(prob, z, s_fine)
    s = np.linspace(0.0, 1.0, n_out)
    _, _, _, _, out = prob.terms(z, s)
    d = prob.speed * T
    # cost of transport: int sum |Gamma_i dth_i| dt / (M g d), on the quadrature nodes
    nq = prob.sq.size
    rq = prob.evaluate(alpha, T)
    Gq, dthq = rq["Gamma"][-nq:], rq["Xd"][-nq:] @ prob.fast.B
    cot = T * float(prob.wq @ np.abs(Gq * dthq).sum(axis=1)) / (prob.Mg * d)
    X, Xd = out["X"], out["Xd"]
    start = {n: float(X[0, i]) for i, n in enumerate(_core.X_NAMES)}
    start.update({"d" + n: float(Xd[0, i]) for i, n in enumerate(_core.X_NAMES)})
    imp = consistent_impact(prob.core, X[-1], Xd[-1], "right")
    feasible = all(v >= 0 for v in margins.values()) and imp["contacts"] == ("none", "flat") \
        and imp["consistent"]
    return Gait(knee=prob.knee, speed=prob.speed, step_length=d, period=T, cost=cost,
                cost_of_transport=cot, peak_torques=np.max(np.abs(out["Gamma"]), axis=0),
                time=s * T, X=X, Xd=Xd, Xdd=out["Xdd"], Gamma=out["Gamma"], F=out["F"][:, :3],
                start=start, margins=margins, impact=imp, degree=prob.degree, alpha=alpha,
                method=method, solve_time=elapsed, params=dict(prob.params), limits=dict(prob.limits),
                feasible=feasible, history=history, scaled_margins=fine_raw["scaled"])


_UNITS = {"normal_force": "N", "friction": "N", "cop": "m", "clearance": "m", "knee_hyperextension": "rad",
          "knee_flexion_max": "rad", "joint_speed": "rad/s", "torque": "N.m", "landing_velocity": "m/s",
          "impact_impulse": "N.s", "liftoff_velocity": "m/s", "landing_order": "N.s",
          "landing_scuff": "m/s", "periodicity": "(rad/s, m)"}


def optimize(knee, speed, *, params=None, degree=5, limits=None, method="slsqp", starts=None,
             n_grid=31, n_quad=24, n_out=201, fine=401, refine=2, maxiter=150, maxfev=20000,
             safety=1e-4, strict=True, progress=False, agree=1e-4):
    """A minimum-torque periodic gait of the knee design at the walking speed.

    Parameters
    ----------
    knee : 'CK' or 'RK'
    speed : float
        Mean walking speed d / T (m/s).
    params : dict, optional
        Model parameters (names of README.md's variable table); the rest keep their defaults.
    degree : int
        Degree M >= 4 of the Bezier polynomials of q1..q6 in s = t/T.
    limits : dict, optional
        Overrides of :data:`DEFAULT_LIMITS`.
    method : 'slsqp' or 'nelder-mead'
        SLSQP with finite-difference gradients and the constraints imposed (periodicity exactly), or
        the paper's simplex with penalty functions.
    starts : list of float, optional
        Initial step lengths (m) of the starts; default three around a speed-dependent guess.
    n_grid, n_quad : int
        Constraint grid points and Gauss-Legendre nodes of the cost.
    n_out : int
        Samples of the returned gait's time, X, Xd, Gamma.
    fine, refine : int
        After a solve, the constraints are checked at ``fine`` phases; the worst points where one is
        violated are added to the grid and the solve repeated, up to ``refine`` times.
    safety : float
        Scaled slack the solver keeps on every inequality (so the fine-grid check is met).
    agree : float
        The starts stop early once two feasible ones agree on the least cost to this relative
        tolerance (0: run every start).
    strict : bool
        Raise :class:`GaitInfeasible` when the best gait violates a constraint (default); else return
        it with ``feasible`` False.

    Returns
    -------
    Gait
    """
    t0 = _time.perf_counter()
    prob = _Problem(knee, speed, params, degree, limits, n_grid, n_quad)
    if method not in ("slsqp", "nelder-mead"):
        raise ValueError(f"method = {method!r}: must be 'slsqp' or 'nelder-mead'")
    if starts is None:
        d0 = float(np.clip(0.2 + 0.3 * speed, 0.15, 0.6))
        starts = [d0, 0.8 * d0, 1.25 * d0]
    s_fine = np.linspace(0.0, 1.0, fine)
    cost_scale = (0.1 * prob.Mg) ** 2
    history, best = [], None
    iterator = starts
    if progress:
        from tqdm import tqdm
        iterator = tqdm(starts, desc=f"gait {knee} {speed:g} m/s", leave=False)
    base_grid = prob.sc.copy()
    for d in iterator:
        prob.set_grid(base_grid)
        z = prob.guess(d)
        ts = _time.perf_counter()
        try:
            for rnd in range(refine + 1):
                if method == "slsqp":
                    z, res, nev = _slsqp(prob, z, safety, cost_scale, maxiter)
                else:
                    z, res, nev = _penalty_nm(prob, z, cost_scale, maxfev)
                margins, ptmin, _ = _worst(prob, z, s_fine)
                bad = s_fine[ptmin < 0]
                if method != "slsqp" or bad.size == 0 or rnd == refine:
                    break
                # add the fine phases where a point constraint is violated (at most 12, spread out)
                prob.set_grid(np.concatenate([prob.sc, bad[:: max(1, bad.size // 12)]]))
        except _core.CoreError as e:
            history.append({"start": d, "error": str(e)})
            continue
        cost = prob.terms(z)[0]
        ok = all(v >= 0 for v in margins.values())
        history.append({"start": d, "cost": cost, "feasible": ok, "margins": margins, "nit": res.nit,
                        "n_eval": nev, "message": str(res.message), "time": _time.perf_counter() - ts})
        key = (not ok, cost if ok else -min(v for v in margins.values()))
        if best is None or key < best[0]:
            best = (key, z.copy(), prob.sc.copy())
        costs = sorted(h["cost"] for h in history if h.get("feasible"))
        if len(costs) >= 2 and costs[1] - costs[0] <= agree * costs[0]:
            break         # two starts found the same best gait: the others would repeat it
    if best is None:
        raise GaitInfeasible(f"{knee} at {speed} m/s: every start failed in the core: "
                             f"{history[-1].get('error')}", "core", {})
    prob.set_grid(best[2])
    gait = _make_gait(prob, best[1], method, _time.perf_counter() - t0, n_out, s_fine, history)
    if strict and not gait.feasible:
        sm = gait.scaled_margins      # slacks in the optimiser's scales: comparable across kinds
        p = prob.params
        fr = speed ** 2 / (p["g"] * (p["l1"] + p["l2"] + p["hp"]))
        name = min(sm, key=sm.get)
        bad = ", ".join(f"{k} {v:.3g} {_UNITS[k]}" for k, v in gait.margins.items() if v < 0)
        raise GaitInfeasible(
            f"no {knee} gait at {speed} m/s meets the constraints: '{name}' is violated (smallest "
            f"slack {gait.margins[name]:.3g} {_UNITS[name]}); violated at the best point found: {bad} "
            f"(Froude number v^2/(g L) = {fr:.2f}; walking on a stiff leg needs it below 1)",
            name, gait.margins)
    return gait
