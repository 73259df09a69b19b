"""The gait optimisation problem: unknowns (Bezier coefficients and T), cost, constraints."""
from __future__ import annotations

import numpy as np

from .. import core as _core
from .common import _P, DEFAULT_LIMITS, PERIODIC_TOL, bernstein, relabel
from .dynamics import _Fast, _split

def _gauss(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2


class _Problem:
    """Unknowns, constraints and cost of one (knee, speed) gait problem."""

    def __init__(self, knee, speed, params, degree, limits, n_grid=31, n_quad=24):
        if knee not in _core.KNEES:
            raise ValueError(f"knee = {knee!r}: must be 'CK' or 'RK'")
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError(f"speed = {speed!r}: must be a positive number of m/s")
        if int(degree) != degree or degree < 4:
            raise ValueError(f"degree = {degree!r}: must be an integer >= 4")
        self.knee, self.speed, self.degree = knee, float(speed), int(degree)
        self.core = _core.Core(knee, params)
        self.params = self.core.params
        self.fast = _Fast(self.core)
        self.limits = dict(DEFAULT_LIMITS, **(limits or {}))
        unknown = set(self.limits) - set(DEFAULT_LIMITS)
        if unknown:
            raise ValueError(f"unknown limits {sorted(unknown)}; known: {', '.join(DEFAULT_LIMITS)}")
        self.Mg = self.core.total_mass * self.params["g"]
        self.sq, self.wq = _gauss(n_quad)
        self.set_grid(np.linspace(0.0, 1.0, n_grid))
        M = self.degree
        # free coefficients: columns 1..M of every coordinate, except q5's last (= 0, lands flat)
        mask = np.zeros((6, M + 1), bool)
        mask[:, 1:] = True
        mask[4, M] = False
        self.mask = mask
        self.nz = 1 + mask.sum()

    def set_grid(self, s):
        self.sc = np.unique(np.concatenate([s, [0.0, 1.0]]))
        self.s_all = np.concatenate([self.sc, self.sq])
        self.basis = bernstein(self.degree, self.s_all)

    # unknowns z = [T, free coefficients]
    def alpha_of(self, z):
        a = np.zeros((6, self.degree + 1))
        a[self.mask] = z[1:]
        end = a[:, -1]
        a[:, 0] = [end[3], end[2], end[1], end[0], 0.0, end[5]]   # q(0) = relabelled q(T)
        return a

    def z_of(self, alpha, T):
        return np.concatenate([[T], np.asarray(alpha)[self.mask]])

    def evaluate(self, alpha, T, s=None):
        """Everything along the step: states, torques, wrenches, swing corners, impact."""
        if s is None:
            B0, B1, B2 = self.basis
        else:
            B0, B1, B2 = bernstein(self.degree, s)
        P, dP, ddP = B0 @ alpha.T, B1 @ alpha.T / T, B2 @ alpha.T / T ** 2
        f = self.fast
        X, Xd, Xdd = f.states(P, dP, ddP)
        G, F = f.inverse_dynamics(X, Xd, Xdd, f.last_rows)
        nc = self.sc.size if s is None else len(s)      # corners only on the constraint points
        pos, vel = f.corners(1, X[:nc], Xd[:nc])
        return {"X": X, "Xd": Xd, "Xdd": Xdd, "Gamma": G, "F": F, "corner_pos": pos,
                "corner_vel": vel, "T": T}

    def impact_terms(self, X, Xd):
        """Impact of the right foot landing flat with the rear foot released: (Xd_plus, heel and toe
        impulses (N.s), rear heel and toe z velocities after (m/s)), and the normal impulses of the
        single-corner impacts (right heel alone, right toe alone, rear released): the order test."""
        f = self.fast
        Xp, imp = self.core.impact(X, Xd, "none", "flat")
        heel, toe = _split(imp[3:6], self.params)
        v = []
        for corner in ("heel", "toe"):
            A, _, _ = f.rows(0, corner, X[None], Xp[None])
            v.append(float(A[0, 1] @ Xp))
        single = np.array([self.core.impact(X, Xd, "none", corner)[1][4] for corner in ("heel", "toe")])
        return Xp, np.array([heel, toe]), np.array(v), single

    # per-point constraint columns (scaled, >= 0 when met) and the step-end ones
    _POINT = ("normal_force", "friction", "cop", "cop", "clearance", "clearance",
              "knee_hyperextension", "knee_hyperextension", "knee_flexion_max", "knee_flexion_max") \
        + ("joint_speed",) * 6 + ("torque",) * 6
    _END = ("landing_velocity",) * 2 + ("impact_impulse",) * 2 + ("liftoff_velocity",) * 2 \
        + ("landing_order",) * 2 + ("landing_scuff",) * 4

    def terms(self, z, s=None):
        """cost (N^2.m^2.s/m; NaN off the quadrature), eq (8), per-point slacks (n, 22), end slacks
        (6) and the raw quantities, at the unknowns z, on the problem's grid or at the phases s."""
        T = z[0]
        alpha = self.alpha_of(z)
        if s is None:
            return self._assemble(self.evaluate(alpha, T), alpha, T, self.sc, quad=True)
        s = np.asarray(s, dtype=float)
        return self._assemble(self.evaluate(alpha, T, s), alpha, T, s, quad=False)

    def _assemble(self, r, alpha, T, sc, quad):
        L, p = self.limits, self.params
        nc = sc.size
        X, Xd, G, F = r["X"], r["Xd"], r["Gamma"], r["F"]
        d = self.speed * T
        cost = np.nan
        if quad:        # (1/d) int G.G dt = (T/d) int_0^1 G.G ds
            Gq = G[nc:]
            cost = (T / d) * float(self.wq @ np.einsum("ij,ij->i", Gq, Gq))
        Xc, Xdc, Gc, Fc = X[:nc], Xd[:nc], G[:nc], F[:nc]
        Mg = self.Mg
        Fx, Fz = Fc[:, 0], Fc[:, 1]
        heelF, toeF = _split(Fc[:, :3], p)
        Lp, m = p["Lp"], L["cop_margin"]
        cop_h = heelF * Lp - m * Fz          # = (x_cop - (x_heel + m)) Fz
        cop_t = toeF * Lp - m * Fz           # = ((x_toe - m) - x_cop) Fz
        dth = Xdc @ self.fast.B
        zc = r["corner_pos"][:nc, :, 1]
        vz_end = r["corner_vel"][nc - 1, :, 1]
        vx_end = r["corner_vel"][nc - 1, :, 0]
        prof = L["clearance"] * (4 * sc * (1 - sc)) ** 2
        clear = zc - prof[:, None]
        inner = (sc > 0) & (sc < 1)
        clear_s = np.where(inner[:, None], clear / L["clearance"], 1.0)
        flex = np.column_stack([Xc[:, 2] - Xc[:, 1], Xc[:, 3] - Xc[:, 4]])
        Xe, Xde = X[nc - 1], Xd[nc - 1]
        Xp, cimp, vrel, single = self.impact_terms(Xe, Xde)
        M = self.core.total_mass
        mu, vmax, tmax = p["mu"], L["joint_speed"], L["torque"]
        pp = np.column_stack([        # squared forms for the two-sided limits: one row per joint
            (Fz - L["min_normal_force"] * Mg) / Mg,
            ((mu * Fz) ** 2 - Fx ** 2) / Mg ** 2,
            cop_h / (Mg * Lp), cop_t / (Mg * Lp),
            clear_s,
            flex - L["knee_flexion_min"], L["knee_flexion_max"] - flex,
            (1.0 - (dth / vmax) ** 2) / 2, (1.0 - (Gc / tmax) ** 2) / 2])
        end = np.concatenate([(-vz_end - L["landing_speed"]) / 0.1, cimp / (M * 0.1),
                              (vrel - L["liftoff_speed"]) / 0.1, (single - L["landing_impulse"]) / (M * 0.1),
                              (L["landing_vx"] - vx_end) / 0.1, (L["landing_vx"] + vx_end) / 0.1])
        # equalities: the right ankle lands at (d, hp); the post-impact rates, relabelled, are the
        # start rates (the start position is periodic by construction of alpha)
        _, _, cR = self.fast.rows(1, "flat", Xe[None], Xde[None])
        eq = np.concatenate([[cR[0, 0] - d, cR[0, 1] - p["hp"]], relabel(Xp)[_P] - Xd[0, _P]])
        with np.errstate(invalid="ignore", divide="ignore"):
            cop = np.minimum(cop_h, cop_t) / Fz
        natural = {
            "normal_force": float(np.min(Fz) - L["min_normal_force"] * Mg),
            "friction": float(np.min(p["mu"] * Fz - np.abs(Fx))),
            "cop": float(np.min(np.where(Fz > 0, cop, -np.inf))),
            "clearance": float(np.min(clear[inner])) if inner.any() else np.inf,
            "knee_hyperextension": float(np.min(flex) - L["knee_flexion_min"]),
            "knee_flexion_max": float(L["knee_flexion_max"] - np.max(flex)),
            "joint_speed": float(L["joint_speed"] - np.max(np.abs(dth))),
            "torque": float(L["torque"] - np.max(np.abs(Gc))),
            "landing_velocity": float(np.min(-vz_end) - L["landing_speed"]),
            "impact_impulse": float(np.min(cimp)),
            "landing_order": float(np.min(single) - L["landing_impulse"]),
            "landing_scuff": float(L["landing_vx"] - np.max(np.abs(vx_end))),
            "liftoff_velocity": float(np.min(vrel) - L["liftoff_speed"]),
            "periodicity": float(PERIODIC_TOL - np.max(np.abs(eq))),
        }
        scaled = {}
        for name, col in zip(self._POINT + self._END, np.concatenate([pp.min(axis=0), end])):
            scaled[name] = min(scaled.get(name, np.inf), float(col))
        scaled["periodicity"] = float(1.0 - np.max(np.abs(eq)) / 1e-3)
        raw = dict(r, cost=cost, Xd_plus=Xp, scaled=scaled, corner_impulse=cimp, released_velocity=vrel, dth=dth,
                   d=d, natural=natural)
        return cost, eq, pp, end, raw

    # initial guesses ---------------------------------------------------------------------------
    def landing_pose(self, d, flex, trunk):
        """q1..q6 at touchdown: rear (stance) leg and front leg with knee flexion flex, the right
        ankle at (d, hp), swing foot flat, trunk angle trunk."""
        from scipy.optimize import least_squares
        Lleg = self.params["l1"] + self.params["l2"]
        b = np.arcsin(min(0.95, d / (2 * Lleg)))

        def pose(u):
            return np.array([u[0], u[0] + flex, u[1] + flex, u[1], 0.0, trunk])

        def res(u):
            P = pose(u)[None]
            X, Xd, _ = self.fast.states(P, np.zeros_like(P), np.zeros_like(P))
            _, _, c = self.fast.rows(1, "flat", X, Xd)
            return [c[0, 0] - d, c[0, 1] - self.params["hp"]]

        sol = least_squares(res, [-b - flex / 2, b - flex / 2], xtol=1e-14, ftol=1e-14)
        return pose(sol.x)

    def guess(self, d, bump=0.6, flex=0.1, trunk=-0.05):
        M = self.degree
        end = self.landing_pose(d, flex, trunk)
        start = end[[3, 2, 1, 0, 4, 5]]
        start[4] = 0.0
        k = np.arange(M + 1) / M
        alpha = start[:, None] + (end - start)[:, None] * k[None]
        sb = np.sin(np.pi * k)
        alpha[3] -= bump * sb              # swing shin back: knee flexes, the foot clears the ground
        alpha[2] += 0.2 * bump * sb
        alpha[0, :] += 0.1 * flex * sb     # a little more stance knee bend mid-step
        return self.z_of(alpha, d / self.speed)


class _Evaluator:
    """Cost, constraints and their finite-difference Jacobian at z, cached for SLSQP's separate
    calls (fun, jac, constraint fun and jac all ask for the same points)."""

    def __init__(self, prob, safety, cost_scale):
        self.prob, self.safety, self.cs = prob, safety, cost_scale
        self._z = self._v = self._jz = self._J = None
        self.n_eval = 0
        self.neq = 8

    def values(self, z):
        if self._z is None or not np.array_equal(z, self._z):
            cost, eq, pp, end, _ = self.prob.terms(z)
            self._v = np.concatenate([[cost / self.cs], eq, pp.ravel() - self.safety, end - self.safety])
            self._z = np.array(z, copy=True)
            self.n_eval += 1
        return self._v

    def jac(self, z):
        if self._jz is None or not np.array_equal(z, self._jz):
            v0 = self.values(z).copy()
            J = np.empty((v0.size, z.size))
            for j in range(z.size):
                h = 1e-7 * max(1.0, abs(z[j]))
                zj = z.copy()
                zj[j] += h
                J[:, j] = (self.values(zj) - v0) / h
            self._J, self._jz = J, np.array(z, copy=True)
            self.values(z)
        return self._J

    def fun(self, z):
        return self.values(z)[0]

    def grad(self, z):
        return self.jac(z)[0]

    def eq(self, z):
        return self.values(z)[1:1 + self.neq]

    def eq_jac(self, z):
        return self.jac(z)[1:1 + self.neq]

    def ineq(self, z):
        return self.values(z)[1 + self.neq:]

    def ineq_jac(self, z):
        return self.jac(z)[1 + self.neq:]


def _bounds(prob):
    lo = np.full(prob.nz, -1.6)
    hi = np.full(prob.nz, 1.6)
    lo[0], hi[0] = 0.15, 2.5
    return lo, hi
