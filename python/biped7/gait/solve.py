"""Solving the gait problem and :func:`optimize`: the direct transcription with IPOPT (default,
:mod:`.transcription`), or the old Bezier family with SLSQP / the paper's simplex with penalties."""
from __future__ import annotations

import os as _os
import time as _time

import numpy as np

from .. import core as _core
from .coarse import COARSE_MAXITER, coarse_intervals
from .common import DEFAULT_LIMITS, GaitInfeasible, default_starts, one_blas_thread
from .dynamics import consistent_impact
from .problem import _Evaluator, _Problem, _bounds
from .result import Gait
from .transcription import solve_ipopt, warm_multipliers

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


def _gait(prob, alpha, T, d, s, out, cost, cot, margins, fine_raw, method, elapsed, history, **extra):
    """The Gait of a solution: its samples ``out`` at phases s, the start state, the consistent impact."""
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
                feasible=feasible, history=history, scaled_margins=fine_raw["scaled"], **extra)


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
    return _gait(prob, alpha, T, d, s, out, cost, cot, margins, fine_raw, method, elapsed, history)


_UNITS = {"normal_force": "N", "friction": "N", "cop": "m", "clearance": "m", "knee_hyperextension": "rad",
          "knee_flexion_max": "rad", "joint_speed": "rad/s", "torque": "N.m", "landing_velocity": "m/s",
          "impact_impulse": "N.s", "liftoff_velocity": "m/s", "landing_order": "N.s",
          "landing_scuff": "m/s", "periodicity": "(rad/s, m)"}


# the default cold starts (:func:`_coarse_first`): the coarse minima within CLOSE (relative) of the
# cheapest are carried to the fine mesh
CLOSE = 0.02
SLACK_MAX = 0.5      # the most extra slack the refinement gives a point row (scaled)

_METHODS = ("ipopt", "slsqp-bezier", "slsqp", "nelder-mead")
_POSITIVE_LIMITS = ("clearance", "joint_speed", "torque", "knee_flexion_max")


def _check_request(knee, speed, params, limits, method, starts, degree):
    """Every argument checked before any work: a ValueError naming the argument and its value."""
    if knee not in _core.KNEES:
        raise ValueError(f"knee = {knee!r}: must be 'CK' or 'RK'")
    try:
        v = float(speed)
    except (TypeError, ValueError):
        raise ValueError(f"speed = {speed!r}: must be a positive number of m/s") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"speed = {speed!r}: must be a positive number of m/s")
    if method not in _METHODS:
        raise ValueError(f"method = {method!r}: must be one of {', '.join(map(repr, _METHODS))}")
    if limits is not None:
        if not isinstance(limits, dict):
            raise ValueError(f"limits = {limits!r}: must be a dict name -> value (names: {', '.join(DEFAULT_LIMITS)})")
        unknown = sorted(set(limits) - set(DEFAULT_LIMITS))
        if unknown:
            raise ValueError(f"unknown limits {unknown}; known: {', '.join(DEFAULT_LIMITS)}")
        for k, val in limits.items():
            try:
                x = float(val)
            except (TypeError, ValueError):
                raise ValueError(f"limits[{k!r}] = {val!r}: must be a finite number") from None
            if not np.isfinite(x):
                raise ValueError(f"limits[{k!r}] = {val!r}: must be a finite number")
            if k in _POSITIVE_LIMITS and x <= 0:
                raise ValueError(f"limits[{k!r}] = {val!r}: must be > 0")
            if k not in _POSITIVE_LIMITS and k != "knee_flexion_min" and x < 0:
                raise ValueError(f"limits[{k!r}] = {val!r}: must be >= 0")
    if starts is not None:
        st = list(np.atleast_1d(np.asarray(starts, dtype=object)))
        if len(st) == 0:
            raise ValueError("starts = []: give at least one initial step length (m), or None for the default")
        for d in st:
            try:
                x = float(d)
            except (TypeError, ValueError):
                raise ValueError(f"starts: {d!r} is not a step length (m)") from None
            if not (np.isfinite(x) and 0 < x < 2.0):
                raise ValueError(f"starts: {d!r} is not a step length in (0, 2) m")
    if degree is not None and (int(degree) != degree or degree < (3 if method == "ipopt" else 4)):
        raise ValueError(f"degree = {degree!r}: must be an integer >= {3 if method == 'ipopt' else 4}")
    core = _core.Core(knee, params)
    p = core.params
    L = p["l1"] + p["l2"] + p["hp"]
    fr = v ** 2 / (p["g"] * L)
    if fr >= 1:
        vmax = (p["g"] * L) ** 0.5
        raise GaitInfeasible(
            f"speed = {speed!r} m/s: no walking gait: the Froude number v^2/(g L) = {fr:.3g} must be below 1 "
            f"(a stance leg of L = {L:.3g} m cannot hold the body on a circle faster than sqrt(g L) = "
            f"{vmax:.3g} m/s); ask for a lower speed", "speed", {"speed": vmax - v})
    return v


# what a user changes to relax each constraint: the limit, the sign of the slack in it, its unit, a floor
_RELAX = {"torque": ("torque", -1, "N.m", None), "joint_speed": ("joint_speed", -1, "rad/s", None),
          "clearance": ("clearance", 1, "m", 1e-4), "cop": ("cop_margin", 1, "m", 0.0),
          "knee_hyperextension": ("knee_flexion_min", 1, "rad", None),
          "knee_flexion_max": ("knee_flexion_max", -1, "rad", None),
          "landing_velocity": ("landing_speed", 1, "m/s", 0.0), "landing_scuff": ("landing_vx", -1, "m/s", None),
          "landing_order": ("landing_impulse", 1, "N.s", 0.0), "liftoff_velocity": ("liftoff_speed", 1, "m/s", 0.0)}


def _advice(name, margin, limits, params, Mg):
    """The change of a limit (or parameter) that admits the slack ``margin`` (< 0) of a constraint."""
    L = limits
    if name in _RELAX:
        key, sign, unit, floor = _RELAX[name]
        new = L[key] + sign * margin
        if floor is not None and new < floor:
            return (f"limits={{'{key}': {floor:g}}} ({unit}; now {L[key]:g}) is not enough (short by "
                    f"{floor - new:.3g} {unit}): lower the speed")
        return f"limits={{'{key}': {new:.4g}}} ({unit}; now {L[key]:g})"
    if name == "normal_force":
        return (f"limits={{'min_normal_force': {max(L['min_normal_force'] + margin / Mg, 0.0):.4g}}} "
                f"(fraction of M g; now {L['min_normal_force']:g})")
    if name == "friction":
        return f"a larger friction coefficient params={{'mu': ...}} (now {params['mu']:g}; short by {-margin:.3g} N)"
    if name == "impact_impulse":
        return "a lower speed (the landing foot would need a pulling impulse: no limit relaxes that)"
    return "other starts= (the solver did not reach a periodic gait)"


def _infeasible(knee, speed, gait, prob):
    sm = gait.scaled_margins      # slacks in the optimiser's scales: comparable across kinds
    p = prob.params
    fr = speed ** 2 / (p["g"] * (p["l1"] + p["l2"] + p["hp"]))
    name = min(sm, key=sm.get)
    if gait.margins.get(name, 0) >= 0:
        name = min(gait.margins, key=gait.margins.get)
    bad = ", ".join(f"{k} {v:.3g} {_UNITS[k]}" for k, v in gait.margins.items() if v < 0)
    relax = "; ".join(f"{k}: {_advice(k, v, prob.limits, p, prob.Mg)}" for k, v in gait.margins.items() if v < 0)
    return GaitInfeasible(
        f"no {knee} gait at {speed} m/s meets the constraints: '{name}' is violated (smallest "
        f"slack {gait.margins[name]:.3g} {_UNITS[name]}); violated at the best point found: {bad}. "
        f"To relax: {relax} (or lower the speed: Froude number v^2/(g L) = {fr:.2f})",
        name, gait.margins)


def _fit(prob, ref, T):
    """z of the spline problem closest (least squares on the phases) to the design ref(s) -> (n, 6)."""
    from .transcription import spline_basis
    s = np.linspace(0, 1, 6 * prob.nc + 10)
    target = ref(s)
    B0 = spline_basis(prob.t, prob.degree, s, (0,))[0]
    M = np.einsum("nj,cjk->nck", B0, prob.E.reshape(6, prob.nc, -1)).reshape(-1, prob.E.shape[1])
    return np.concatenate([[T], np.linalg.lstsq(M, target.reshape(-1), rcond=None)[0]])


# the transcription's 21 point rows (SplineProblem._point_rows) of each of the 22 columns of the
# old problem's slacks (_Problem.terms: the friction cone's one column is two rows, a two-sided
# knee limit two columns on one row)
_TERM_OF_ROW_SRC = np.array([0, 1, 1, 2, 3, 4, 5, 6, 7, 8, 9] + list(range(10, 22)))
_ROW_OF_TERM = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 7, 8] + list(range(9, 21)))


def _violated_minima(s, pp):
    """The phases s where a point constraint (a column of pp, scaled slacks on the fine grid) is
    violated at a local minimum of its slack: the refinement adds these (one point per dip between
    the constraint points, not every violated phase, so the re-solve starts close to its solution)."""
    inner = np.zeros(pp.shape, bool)
    inner[1:-1] = (pp[1:-1] <= pp[:-2]) & (pp[1:-1] <= pp[2:])
    inner[0], inner[-1] = pp[0] <= pp[1], pp[-1] <= pp[-2]
    return np.unique(s[np.nonzero(inner & (pp < 0))[0]])


def _make_spline_gait(prob, z, elapsed, n_out, s_fine, history):
    T = float(z[0])
    alpha = prob.alpha_of(z)
    margins, _, fine_raw = _worst(prob, z, s_fine)
    s = np.linspace(0.0, 1.0, n_out)
    out = prob.evaluate(alpha, T, s)
    d = prob.speed * T
    x, w = np.polynomial.legendre.leggauss(8)
    N = prob.intervals
    sq = ((np.arange(N)[:, None] + (x[None] + 1) / 2) / N).ravel()
    wq = np.tile(w / 2 / N, N)
    rq = prob.evaluate(alpha, T, sq)
    Gq, dthq = rq["Gamma"], rq["Xd"] @ prob.fast.B
    from .transcription import COSTS, cost_weights
    costs = {k: T * float(wq @ (Gq * Gq @ cost_weights(k, prob.knee, prob.params))) / d for k in COSTS}
    cost = costs[prob.cost_kind]
    cot = T * float(wq @ np.abs(Gq * dthq).sum(axis=1)) / (prob.Mg * d)
    return _gait(prob, alpha, T, d, s, out, cost, cot, margins, fine_raw, "ipopt", elapsed, history,
                 knots=prob.t.copy(), objective=prob.cost_kind, costs=costs)


def _solve_refined(prob, z, safety, tol, maxiter, refine, s_fine):
    """IPOPT solves of one start with the refinement: the phases of the dips below a bound between the
    constraint points join them, the violated rows get 1.5 x their violation as extra slack, up to
    ``refine`` times, then once more with 10 x ``safety``. Each solve screens the point rows far inside
    their bounds out of IPOPT's NLP and admits them back if they end violated (:func:`solve_ipopt`): the
    solution meets every row at every point, and then on s_fine. Returns (z, info, natural margins on
    s_fine, rounds [(points, iterations, status, point rows screened out, rows admitted back)],
    evaluations)."""
    nit = 0
    rounds = []
    sf = np.full(21, float(safety))
    warm = None
    for rnd in range(refine + 2):
        # a re-solve starts from the last solution and its multipliers (carried to the new points)
        z, info = solve_ipopt(prob, z, safety=sf, tol=tol, max_iter=maxiter, warm=warm)
        nit += int(info.get("n_eval", 0))
        rounds.append((prob.s_pts.size, int(info["n_iter"]), int(info["status"]), int(info["screened"]),
                       int(info["admitted"])))
        _, _, pp, _, raw = prob.terms(z, s_fine)
        margins = raw["natural"]
        bad = _violated_minima(s_fine, pp)
        if bad.size == 0 or rnd == refine + 1 or int(info["status"]) not in (0, 1):
            break         # (a solve that failed is not refined: measured 4 x 300 iterations at CK 2.6 m/s)
        # a row violated between the points gets that violation (x1.5) as extra slack, and the
        # phases of its dips join the constraint points
        short = np.maximum(-pp.min(axis=0), 0.0)
        extra = np.zeros(21)
        np.maximum.at(extra, _ROW_OF_TERM, short[_TERM_OF_ROW_SRC])
        sf = np.maximum(sf, safety + 1.5 * extra)
        if rnd == refine:
            sf = np.maximum(sf, 10 * safety)    # still violated between the points: more slack
        # at most a quarter of a two-sided row's width (scaled -1..1): a violation between the points
        # larger than that (RK 2.0 m/s from a coarse start: joint speed 4.6 rad/s) would otherwise
        # cross the bounds (IPOPT: invalid problem); the added points do the rest
        sf = np.minimum(sf, SLACK_MAX)
        # the fine phases where a point constraint is violated join the constraint points
        s_old = prob.s_pts
        prob.set_points(np.concatenate([prob.s_pts, bad]))
        warm = warm_multipliers(info, s_old, prob.s_pts) if info["status"] in (0, 1) else None
    return z, info, margins, rounds, nit


def _run_start(prob, d, make, safety, tol, maxiter, refine, s_fine):
    """One start (its constraint points set by the caller): (history entry, z or None, points)."""
    ts, cs = _time.perf_counter(), _time.process_time()
    try:
        z = make()
        z, info, margins, rounds, nit = _solve_refined(prob, z, safety, tol, maxiter, refine, s_fine)
    except (_core.CoreError, ValueError) as e:
        return {"start": d, "error": str(e)}, None, None
    cost = prob.cost_of(z)
    ok = all(v >= 0 for v in margins.values())
    msg = info["status_msg"]
    entry = {"start": d, "cost": cost, "feasible": ok, "margins": margins, "n_eval": nit, "rounds": rounds,
             "status": int(info["status"]), "message": msg.decode() if isinstance(msg, bytes) else str(msg),
             "time": _time.perf_counter() - ts, "cpu": _time.process_time() - cs,
             "points": _active_points(prob, info).tolist()}
    return entry, np.array(z, copy=True), prob.s_pts.copy()


def _active_points(prob, info, rel=1e-6):
    """The constraint points a continuation from this solve inherits: those where a point row is active
    at the solution (IPOPT's multiplier above ``rel`` of the largest), the rest being where the mesh puts
    its own. Without this choice a library's points piled up from speed to speed (CK, 0.1 to 2.55 m/s:
    49 to 129 points, the iterations dearer in proportion)."""
    lam = np.abs(np.asarray(info.get("mult_g", []), dtype=float))
    n = prob.s_pts.size
    if lam.size < 21 * n:
        return prob.s_pts.copy()
    lp = lam[:21 * n].reshape(n, 21).max(axis=1)
    top = float(lp.max()) if lp.size else 0.0
    return prob.s_pts[lp > rel * top] if top > 0 else prob.s_pts[:0]


def _starts_serial(run, n, enough, bar):
    """The starts one after the other until ``enough`` of their entries."""
    out = []
    for i in range(n):
        out.append(run(i))
        if bar is not None:
            bar.update()
        if enough([r[0] for r in out]):
            break
    return out


def _fork_ok():
    """Starts may run in forked processes: on Linux (fork is safe with the libraries loaded here), from
    the main thread (a task of a threaded Dask worker stays in its thread: a fork copies one thread
    only), and not inside a daemonic process (a Dask or multiprocessing worker may not have children)."""
    import multiprocessing as mp
    import sys
    import threading
    return sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods() \
        and not mp.current_process().daemon and threading.current_thread() is threading.main_thread()


def _n_workers(workers, n):
    """Processes for ``n`` independent starts: ``workers``, or by default up to 2 (cores allowing); 1
    (in this process) for one start (a continuation: the other starts only if it fails)."""
    if workers is None:
        if n < 2:
            return 1
        workers = min(2, _os.cpu_count() or 1)
    workers = min(int(workers), n)
    return workers if workers > 1 and _fork_ok() else 1


def _child(run, i, conn):
    import traceback
    try:
        out = ("ok", run(i))
    except BaseException as e:           # noqa: BLE001 (re-raised in the parent)
        out = ("exc", e, traceback.format_exc())
    try:
        conn.send(out)
    except Exception:                    # an exception that does not pickle
        conn.send(("exc", None, out[2] if out[0] == "exc" else "result did not pickle"))
    conn.close()


def _starts_parallel(run, n, enough, workers, bar, eager=False):
    """The starts in up to ``workers`` forked processes at once; the result is that of
    :func:`_starts_serial` (the stopping rule is applied to the starts in their order), the starts
    still running when it is met are terminated. The next starts begin when the running ones have all
    finished and the rule asks for more (``eager``: as soon as a process is free, when every start runs
    anyway): a start begun on speculation competes for the cores with the ones the rule is waiting for
    (measured at load 4.5 on 2 cores: CK 0.4 m/s 2.11 s wall against 1.85 s in one process)."""
    import multiprocessing as mp
    from multiprocessing.connection import wait
    ctx = mp.get_context("fork")
    results, running, nxt = {}, {}, 0
    try:
        while True:
            k = 0
            while k in results:
                if enough([results[j][0] for j in range(k + 1)]):
                    return [results[j] for j in range(k + 1)]
                k += 1
            if k == n:
                return [results[j] for j in range(n)]
            while len(running) < workers and nxt < n and (eager or nxt < workers or not running):
                r, w = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_child, args=(run, nxt, w), daemon=True)
                p.start()
                w.close()
                running[r] = (nxt, p)
                nxt += 1
            for r in wait(list(running)):
                i, p = running.pop(r)
                try:
                    msg = r.recv()
                except EOFError:
                    msg = ("exc", None, f"the process of start {i} ended without a result")
                r.close()
                p.join()
                if msg[0] == "exc":
                    if msg[1] is not None:
                        raise msg[1]
                    raise RuntimeError(f"start {i} failed in its process:\n{msg[2]}")
                results[i] = msg[1]
                if bar is not None:
                    bar.update()
    finally:
        for r, (i, p) in running.items():
            p.terminate()
            p.join()
            r.close()


def _optimize_ipopt(knee, speed, params, degree, limits, intervals, nodes, starts, guess, n_out, fine, refine,
                    maxiter, safety, tol, progress, t0, cost, workers=None, fallback=True):
    """optimize's 'ipopt' method; ``fallback`` False: a guess alone, no other start if it fails (a
    library's continuation beyond its last gait: measured 66 s for the default starts' failures at
    CK 2.6 m/s, against ~5 s for the guess alone, and the same GaitInfeasible)."""
    from .problem import _Problem
    from .transcription import SplineProblem
    prob = SplineProblem(knee, speed, params, degree, limits, intervals, nodes, cost)
    s_fine = np.linspace(0.0, 1.0, fine)
    old = _Problem(knee, speed, params, 5, limits, n_grid=3, n_quad=4)
    default = starts is None
    if default:
        starts = default_starts(speed)
    inits = []
    if guess is not None:
        inits.append(("guess", lambda: _fit(prob, lambda s: guess.reference(s)[0], float(guess.step_length) / speed)))
    for d in starts:
        inits.append((float(d), lambda d=d: prob.from_bezier(*_bezier_guess(old, float(d)))))
    # a continuation starts with the neighbour's constraint points (its refinement's too): its dips
    # between the points are where this gait's will be, so the first solve usually needs no re-solve
    # (not its rows' extra slack: inherited from speed to speed it would only grow, and measured 18 %
    # above the minimum at 0.3 m/s after a library from 0.1 m/s)
    inherited = list(getattr(guess, "points", []))       # a Coarse start: the points it carries
    if guess is not None:
        h = [e for e in getattr(guess, "history", []) if "points" in e]
        if h and len(np.atleast_1d(getattr(guess, "knots", []))) == len(prob.t):
            inherited = h[-1]["points"]

    def run(i):
        d, make = inits[i]
        prob.set_points(inherited if d == "guess" else [])
        return _run_start(prob, d, make, safety, tol, maxiter, refine, s_fine)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(inits), desc=f"gait {knee} {speed:g} m/s", leave=False)
    try:
        done = []
        if guess is not None:                 # a continuation: the other starts only if it fails
            done = _starts_serial(run, 1, lambda entries: True, bar)
            if done[0][0].get("feasible") or not fallback:
                return _best_gait(prob, done, knee, speed, t0, n_out, s_fine)
        if default and prob.intervals > coarse_intervals(speed):
            found, ok = _coarse_first(prob, starts, safety, tol, maxiter, refine, s_fine, workers, bar)
            done += found
            if ok:
                return _best_gait(prob, done, knee, speed, t0, n_out, s_fine)
            # no coarse start led to a feasible gait: the default starts on this mesh, as before
        k = 1 if guess is not None else 0         # the starts after the guess
        rest = _fine_starts(len(inits) - k, lambda i: run(i + k), default, workers, bar)
        return _best_gait(prob, done + rest, knee, speed, t0, n_out, s_fine)
    finally:
        if bar is not None:
            bar.close()


def _coarse_first(prob, starts, safety, tol, maxiter, refine, s_fine, workers, bar):
    """The default cold starts: each solved on the coarse mesh (:mod:`.coarse`, no refinement), the
    cheapest coarse minimum (and a distinct one within ``CLOSE`` of it) then solved on the problem's
    mesh from its design, refined; the other coarse minima too if none of those is feasible. Returns
    (the results for :func:`_best_gait`: coarse entries first, without a design; whether a carried
    start gave a feasible gait: if not, the caller runs the default starts on the fine mesh).

    Why: the coarse problem has the fine one's basins but few of its local minima, at a third of the
    cost an iteration (measured, 4 against 12 intervals, the three default starts at CK and RK 0.2,
    0.4, 0.6, CK 1.0 and RK 1.5 m/s: the coarse minima 0.13-0.34 s a start, and the fine solve from the
    cheapest one reached each case's multi-start minimum on the fine mesh, RK 0.4 m/s below the first
    fine start's 41.40: 39.97), where a cold start on the fine mesh took 0.6-3.6 s and the three of them
    disagreed in 4 of the 8 cases."""
    from .coarse import CoarseProblem
    cp = CoarseProblem(prob.knee, prob.speed, prob.params, prob.limits, prob.degree, prob.nodes, prob.cost_kind)

    def run_coarse(i):
        d = float(starts[i])
        try:
            z0 = cp.bezier_start(d)
        except (_core.CoreError, ValueError) as e:
            return {"start": d, "stage": "coarse", "error": str(e)}, None, None
        c = cp.solve(z0, d, safety=safety, maxiter=min(maxiter, COARSE_MAXITER))
        entry = {"start": d, "stage": "coarse", "intervals": cp.prob.intervals, "converged": c is not None,
                 "cost": None if c is None else c.cost, "n_iter": 0 if c is None else c.n_iter,
                 "n_eval": 0 if c is None else c.n_eval,
                 "cpu": None if c is None else c.cpu}
        return entry, c, None

    never = lambda entries: False            # noqa: E731 (every coarse start runs)
    n = len(starts)
    nw = _n_workers(workers, n)
    coarse = _starts_parallel(run_coarse, n, never, nw, bar, True) if nw > 1 \
        else _starts_serial(run_coarse, n, never, bar)
    # the distinct coarse minima, cheapest first (two starts within 1e-3 found the same one)
    minima = []
    for i in sorted((i for i, r in enumerate(coarse) if r[1] is not None), key=lambda i: coarse[i][1].cost):
        c = coarse[i][1].cost
        if not any(abs(c - coarse[j][1].cost) <= 1e-3 * c for j in minima):
            minima.append(i)
    history = [(e, None, None) for e, _, _ in coarse]
    if not minima:
        return history, False

    def run_fine(i):
        c = coarse[i][1]
        prob.set_points([])
        entry, zf, pts = _run_start(prob, c.start, lambda: _fit(prob, lambda s: c.reference(s)[0], c.period),
                                    safety, tol, maxiter, refine, s_fine)
        entry["from"] = f"coarse {cp.prob.intervals}"
        return entry, zf, pts

    first = [i for i in minima[:2] if coarse[i][1].cost <= coarse[minima[0]][1].cost * (1 + CLOSE)]
    for group in (first, [i for i in minima if i not in first]):
        if not group:
            continue
        if bar is not None:
            bar.total = (bar.total or 0) + len(group)
            bar.refresh()
        nf = _n_workers(workers, len(group))
        fine = _starts_parallel(lambda k: run_fine(group[k]), len(group), never, nf, bar, True) if nf > 1 \
            else _starts_serial(lambda k: run_fine(group[k]), len(group), never, bar)
        history += fine
        if any(e.get("feasible") for e, _, _ in fine):
            return history, True
    return history, False


def _fine_starts(n, run, default, workers, bar):
    """``n`` starts ``run(i)`` on the problem's own mesh: the default starts until two feasible ones
    agree on the cost (1e-3), at most all three (one cold start alone lands in a dearer local minimum
    too often: RK 0.3 m/s 25.34 against 20.28; RK 0.4 41.40 against 39.97); explicit starts every one."""

    def enough(entries):
        """The stopping rule after these starts' entries (in start order)."""
        if default:
            costs = sorted(h["cost"] for h in entries if h.get("feasible"))
            # two starts found the same gait: the cheapest found is not one start's accident
            return any(b - a <= 1e-3 * a for a, b in zip(costs, costs[1:]))
        return False

    nw = _n_workers(workers, n)
    return _starts_parallel(run, n, enough, nw, bar, not default) if nw > 1 \
        else _starts_serial(run, n, enough, bar)


def _best_gait(prob, results, knee, speed, t0, n_out, s_fine):
    """The Gait of the cheapest feasible of the starts' results (the least violated if none is)."""
    history, best = [], None
    for entry, z, pts in results:
        history.append(entry)
        if z is None:
            continue
        ok = entry["feasible"]
        key = (not ok, entry["cost"] if ok else -min(v for v in entry["margins"].values()))
        if best is None or key < best[0]:
            best = (key, z, pts)
    if best is None:
        raise GaitInfeasible(f"{knee} at {speed} m/s: every start failed in the core: "
                             f"{history[-1].get('error')}", "core", {})
    prob.set_points(best[2])
    gait = _make_spline_gait(prob, best[1], _time.perf_counter() - t0, n_out, s_fine, history)
    return gait, prob


def _bezier_guess(old, d):
    zb = old.guess(d)
    return old.alpha_of(zb), zb[0]


@one_blas_thread
def optimize(knee, speed, *, params=None, method="ipopt", degree=None, intervals=12, nodes=3, limits=None,
             starts=None, guess=None, n_grid=31, n_quad=24, n_out=201, fine=401, refine=2, maxiter=None,
             maxfev=20000, safety=None, tol=1e-8, strict=True, progress=False, agree=1e-4, cost="motor",
             workers=None, _fallback=True):
    """A minimum-torque periodic gait of the knee design at the walking speed.

    Parameters
    ----------
    knee : 'CK' or 'RK'
    speed : float
        Mean walking speed d / T (m/s); v^2/(g L) must be below 1 (L = l1 + l2 + hp).
    params : dict, optional
        Model parameters (names of README.md's variable table); the rest keep their defaults.
    method : 'ipopt' (default), 'slsqp-bezier' (alias 'slsqp') or 'nelder-mead'
        'ipopt': the direct transcription of :mod:`biped7.gait.transcription` (B-spline coordinates on
        ``intervals`` intervals, constraints on Gauss nodes and knots, IPOPT with exact first
        derivatives from the C core and a Hessian from differences of them), the problem's minimum
        converged in the mesh. 'slsqp-bezier': the old optimiser (Bezier polynomials of ``degree``,
        SLSQP with finite-difference gradients, several starts); 'nelder-mead': the paper's simplex
        with penalties on the same Bezier family.
    degree : int, optional
        'ipopt': spline degree (>= 3, default 5); Bezier methods: polynomial degree (>= 4, default 5).
    intervals, nodes : int
        'ipopt': mesh intervals and Gauss-Legendre nodes per interval (cost and constraints).
    limits : dict, optional
        Overrides of :data:`DEFAULT_LIMITS` (finite numbers).
    starts : list of float, optional
        Initial step lengths (m), every one solved, the cheapest feasible gait kept; default: a
        speed-dependent d0, 0.8 d0, 1.25 d0, solved until two feasible gaits agree on the cost (1e-3)
        ('ipopt'; the problem has local minima), or all three ('slsqp-bezier').
    guess : Gait, optional
        'ipopt': start from this gait's design (continuation, e.g. from a neighbouring speed).
    n_grid, n_quad, maxfev, agree : Bezier methods only (constraint grid, quadrature nodes, the
        simplex's evaluations, the starts' agreement).
    n_out : int
        Samples of the returned gait's time, X, Xd, Gamma.
    fine, refine : int
        After a solve, the constraints are checked at ``fine`` phases; the worst points where one is
        violated are added to the constraint points and the solve repeated, up to ``refine`` times
        ('ipopt': the phases of each dip below a bound join the constraint points, the violated rows get
        1.5 x their violation as extra slack; then once more with 10 x ``safety``).
    maxiter : int, optional
        Iterations of one solve (default 300 for IPOPT, 150 for SLSQP).
    safety : float, optional
        Scaled slack the solver keeps on every point inequality (default 1e-3 IPOPT: 10 um of clearance,
        1 mrad of knee flexion, 0.15 N.m of torque; 1e-4 SLSQP).
    tol : float
        IPOPT's convergence tolerance.
    strict : bool
        Raise :class:`GaitInfeasible` when the best gait violates a constraint (default); else return
        it with ``feasible`` False.

    cost : 'motor' (default) or 'joint'
        The minimised cost: 'motor' C = (1/d) int Gamma.Gamma dt of the motor torques; 'joint' the same
        with the knee torques referred to the knee joint (c Gamma2, c Gamma5; c = r1/(r1 + r2) for RK,
        1 for CK), its own optimisation ('ipopt' only). The gait's ``cost`` is the minimised one,
        ``costs`` holds both.
    workers : int, optional
        'ipopt': processes the starts run in at once (forked, Linux; the result is the same as one
        after the other: the stopping rule is applied to the starts in their order, and starts still
        running when it is met are stopped). Default: 2 (cores allowing) for the cold starts, 1 for a
        ``guess``; always 1 inside a daemonic process (a Dask or multiprocessing worker) or off the main
        thread; 1: in this process.

    Returns
    -------
    Gait

    Raises
    ------
    ValueError
        A bad argument, named, before any work. :class:`GaitInfeasible` (a ValueError): no gait meets
        the limits; its message says which limit to relax and to what.
    """
    t0 = _time.perf_counter()
    speed = _check_request(knee, speed, params, limits, method, starts, degree)
    if cost not in ("motor", "joint") or (cost != "motor" and method != "ipopt"):
        raise ValueError(f"cost = {cost!r}: must be 'motor' or 'joint' ('joint' with method='ipopt')")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ValueError(f"workers = {workers!r}: must be an integer >= 1 (processes for the starts) or None")
    if method == "ipopt":
        gait, prob = _optimize_ipopt(knee, speed, params, 5 if degree is None else degree, limits, intervals,
                                     nodes, starts, guess, n_out, fine, refine, 300 if maxiter is None else maxiter,
                                     1e-3 if safety is None else safety, tol, progress, t0, cost, workers,
                                     _fallback or guess is None)
        if strict and not gait.feasible:
            raise _infeasible(knee, speed, gait, prob)
        return gait
    return _optimize_bezier(knee, speed, params=params, degree=5 if degree is None else degree, limits=limits,
                            method="slsqp" if method == "slsqp-bezier" else method, starts=starts, n_grid=n_grid,
                            n_quad=n_quad, n_out=n_out, fine=fine, refine=refine,
                            maxiter=150 if maxiter is None else maxiter, maxfev=maxfev,
                            safety=1e-4 if safety is None else safety, strict=strict, progress=progress,
                            agree=agree, t0=t0)


def _optimize_bezier(knee, speed, *, params, degree, limits, method, starts, n_grid, n_quad, n_out, fine, refine,
                     maxiter, maxfev, safety, strict, progress, agree, t0):
    """The old optimiser: the Bezier family of the degree, SLSQP (finite differences) or Nelder-Mead."""
    prob = _Problem(knee, speed, params, degree, limits, n_grid, n_quad)
    if starts is None:
        starts = default_starts(speed)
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
    gait = _make_gait(prob, best[1], "slsqp-bezier" if method == "slsqp" else method, _time.perf_counter() - t0,
                      n_out, s_fine, history)
    if strict and not gait.feasible:
        raise _infeasible(knee, speed, gait, prob)
    return gait
