"""The gait problem as a direct transcription solved by IPOPT with exact first derivatives (issue 16).

**Representation.** Each independent coordinate q1..q6 of the stance-flat mode is a clamped B-spline
of degree k (default 5: p'' is C^2, the torques twice continuously differentiable) on N uniform
intervals of the phase s = t/T: N + k coefficients per coordinate. Refining the mesh (doubling N)
enlarges the family, so the cost decreases monotonically to the problem's minimum; the degree-M Bezier
family of the old optimiser is the case N = 1. As there, q(0) is the relabelled q(1) (clamped
splines interpolate their end coefficients, so this is an identity between coefficients) and q5(1) = 0
(the swing foot lands flat).

**Transcription.** Unknowns z = (T, the free coefficients). The cost (1/d) int Gamma.Gamma dt =
(1/v) int_0^1 Gamma.Gamma ds is a Gauss-Legendre sum with ``nodes`` points per interval; every point
constraint of :data:`DEFAULT_LIMITS` is imposed (linear in the point's values, two-sided ones as IPOPT
bounds) on those nodes and on the knots; the touchdown constraints (landing velocity, scuff, impact
impulses, landing order, lift-off, periodicity, the right ankle at (d, hp)) at s = 1. After a solve the
constraints are re-checked on a fine grid (``fine`` phases); the phases where one is violated join the
constraint points and the solve is repeated from its solution.

**Derivatives.** Every point value (X, X', X'', Gamma, F, swing corners) and its exact Jacobian with
respect to (p, p', p'') comes from the C core (``Core.gait_points``, b7_gait_point); the chain rule
through the spline basis is linear algebra here. The impact map Xd+ = Xd- + D^-1 A^T Lambda,
A Xd+ = 0 is differentiated through its KKT system with the exact derivatives of D and A: the touchdown
rows and their Jacobian are one core call (``b7_gait_touchdown``). Every point is evaluated in one
core call (``b7_gait_points``), each with its trigonometry once (two-point stencils along each
coordinate's line are exact: the terms are quadratic along it).

**Hessian.** IPOPT gets the Hessian of the Lagrangian (its limited-memory quasi-Newton approximation
did not converge in 500 iterations where this one takes ~30-60). Per point (``b7_gait_hessian``, one
core call for all points): V is linear in p'' with a slope depending on p alone and exactly quadratic
in p', so the (p', p') block is an exact second difference of its quadratic part, the p'' blocks follow
from linearity, and only the six p columns are forward differences of the exact gradient nu^T J (through
the adjoint of the point's square system, without J); the cost's Gauss-Newton term is added exactly.
The touchdown rows' Hessian (``b7_gait_touchdown_hessian``): forward differences of their exact
Jacobian along the end point's p.
"""
from __future__ import annotations

import numpy as np

from .problem import _Problem

_SWAP6 = np.array([3, 2, 1, 0, 4, 5])      # q1..q6 at s = 0 from q1..q6 at s = 1: q4, q3, q2, q1, (q0 = 0), q6
# indices into the values of Core.gait_points
_X, _XD, _XDD, _G, _F, _CP, _CV = 0, 9, 18, 27, 33, 36, 40


COSTS = ("motor", "joint")


def cost_weights(cost, knee, params):
    """Weights of Gamma1..6 squared in the cost: 'motor' all 1 (C = (1/d) int Gamma.Gamma dt);
    'joint' the knee torques referred to the knee joint, c Gamma2 and c Gamma5 (c = r1/(r1 + r2) for RK,
    the transmission of the rolling knee; 1 for CK)."""
    w = np.ones(6)
    if cost == "joint" and knee == "RK":
        c = params["r1"] / (params["r1"] + params["r2"])
        w[[1, 4]] = c * c
    return w


def periodic_coefficients(nc):
    """(mask (6, nc) of the free coefficients, E (6 nc, free)): the full coefficients of q1..q6 (row-major
    by coordinate) from the free ones, E @ free. q(0) is the relabelled q(1) (the first coefficient of
    each coordinate is the last of its swapped partner, _SWAP6), q5 starts and ends at 0 (lands flat)."""
    mask = np.zeros((6, nc), bool)
    mask[:, 1:] = True
    mask[4, nc - 1] = False
    free = -np.ones((6, nc), int)
    free[mask] = np.arange(mask.sum())
    free[:, 0] = free[_SWAP6, nc - 1]
    free[4, 0] = -1
    E = np.zeros((6 * nc, int(mask.sum())))
    for c in range(6):
        for j in range(nc):
            if free[c, j] >= 0:
                E[c * nc + j, free[c, j]] = 1.0
    return mask, E


def knots(degree, intervals):
    """Clamped uniform knot vector on [0, 1] of a spline of the degree on that many intervals."""
    k, N = int(degree), int(intervals)
    return np.concatenate([np.zeros(k + 1), np.arange(1, N) / N, np.ones(k + 1)])


def spline_basis(t, degree, s, ders=(0, 1, 2)):
    """Values and derivatives d/ds of every basis function of the spline (knots t) at phases s:
    a list of (len(s), n_coef) arrays. Past [0, 1] the end polynomials are extrapolated."""
    from scipy.interpolate import BSpline
    n = len(t) - degree - 1
    b = BSpline(t, np.eye(n), degree, extrapolate=True)
    s = np.asarray(s, dtype=float)
    return [b(s) if d == 0 else b.derivative(d)(s) for d in ders]


class SplineProblem(_Problem):
    """The gait problem with B-spline coordinates: the old problem's constraint definitions (its
    ``terms`` gives the natural margins at any phases), the new transcription's unknowns."""

    def __init__(self, knee, speed, params, degree, limits, intervals, nodes, cost="motor"):
        if int(intervals) != intervals or intervals < 1:
            raise ValueError(f"intervals = {intervals!r}: must be an integer >= 1")
        if int(nodes) != nodes or nodes < 2:
            raise ValueError(f"nodes = {nodes!r}: must be an integer >= 2")
        if int(degree) != degree or degree < 3:
            raise ValueError(f"degree = {degree!r}: must be an integer >= 3 (spline degree)")
        if cost not in COSTS:
            raise ValueError(f"cost = {cost!r}: must be one of {', '.join(map(repr, COSTS))}")
        self.cost_kind = cost
        self.intervals, self.nodes = int(intervals), int(nodes)
        self.t = knots(degree, intervals)
        self.nc = len(self.t) - int(degree) - 1
        # the old problem's set-up (limits checked there); its Bezier grid is not used
        super().__init__(knee, speed, params, 4, limits, n_grid=3, n_quad=4)
        self.degree = int(degree)
        self.cw = cost_weights(cost, knee, self.params)
        nc = self.nc
        self.mask, self.E = periodic_coefficients(nc)
        self.nz = 1 + int(self.mask.sum())
        # cost nodes: Gauss-Legendre on every interval
        x, w = np.polynomial.legendre.leggauss(self.nodes)
        N = self.intervals
        self.s_cost = ((np.arange(N)[:, None] + (x[None] + 1) / 2) / N).ravel()
        self.w_cost = np.tile(w / 2 / N, N)
        self.set_points([])

    # ---- points ----------------------------------------------------------------------------
    def set_points(self, s_extra):
        """Constraint points: the cost nodes, the knots and ``s_extra`` (phases in [0, 1])."""
        knots = np.arange(self.intervals + 1) / self.intervals
        s = np.unique(np.concatenate([self.s_cost, knots, np.asarray(s_extra, float)]))
        self.s_pts = s
        w = np.zeros(s.size)
        idx = np.searchsorted(s, self.s_cost)
        w[idx] = self.w_cost
        self.w_pts = w
        self.B = spline_basis(self.t, self.degree, s)
        self.iend = s.size - 1
        E3 = self.E.reshape(6, self.nc, -1)
        self.BE = [np.einsum("ij,cjk->ick", b, E3) for b in self.B]     # (n, 6, n_free) each
        self.set_active(None)

    def set_active(self, active=None):
        """The point rows given to the NLP (:meth:`nlp`, :meth:`nlp_bounds`, :meth:`hessian`): a
        (points, 21) mask, None every row. The screened rows stay defined (:meth:`point_slacks`): only
        the NLP leaves them out (:func:`solve_ipopt` checks them after its solve)."""
        n = self.s_pts.size
        a = np.ones((n, 21), bool) if active is None else np.array(active, dtype=bool).reshape(n, 21)
        self.active = a
        self._ip, self._ir = np.nonzero(a)       # the point and the row of each NLP point row, in order
        self._last = None

    # ---- unknowns --------------------------------------------------------------------------
    def alpha_of(self, z):
        return (self.E @ np.asarray(z[1:])).reshape(6, self.nc)

    def z_of(self, alpha, T):
        return np.concatenate([[T], np.asarray(alpha)[self.mask]])

    def from_bezier(self, alpha_bz, T):
        """z of the spline equal to a Bezier design (exact: a polynomial of degree <= k is a spline),
        the periodic structure kept (least squares on the free coefficients)."""
        from .common import bernstein
        s = np.linspace(0, 1, 4 * self.nc + 8)
        target = bernstein(alpha_bz.shape[1] - 1, s)[0] @ np.asarray(alpha_bz).T      # (n, 6)
        B0 = spline_basis(self.t, self.degree, s, (0,))[0]
        # target = B0 @ alpha^T, alpha = E z  ->  least squares for z
        M = np.einsum("nj,cjk->nck", B0, self.E.reshape(6, self.nc, -1)).reshape(-1, self.E.shape[1])
        zc = np.linalg.lstsq(M, target.reshape(-1), rcond=None)[0]
        return np.concatenate([[T], zc])

    def evaluate(self, alpha, T, s=None):
        """Everything along the step at the constraint points (s None) or at the phases s, in the
        layout of the old problem (so its ``terms`` computes the natural margins)."""
        if s is None:
            B0, B1, B2 = self.B
        else:
            B0, B1, B2 = spline_basis(self.t, self.degree, s)
        a = np.asarray(alpha).T
        V, _ = self.core.gait_points(B0 @ a, B1 @ a / T, B2 @ a / T ** 2, jacobian=False)
        n = V.shape[0]
        return {"X": V[:, _X:_X + 9], "Xd": V[:, _XD:_XD + 9], "Xdd": V[:, _XDD:_XDD + 9],
                "Gamma": V[:, _G:_G + 6], "F": V[:, _F:_F + 3],
                "corner_pos": V[:, _CP:_CP + 4].reshape(n, 2, 2), "corner_vel": V[:, _CV:_CV + 4].reshape(n, 2, 2),
                "T": T}

    def terms(self, z, s=None):
        """The old problem's terms at phases s (the natural margins at any resolution)."""
        if s is None:
            s = self.s_pts
        T = z[0]
        alpha = self.alpha_of(z)
        s = np.asarray(s, dtype=float)
        return self._assemble(self.evaluate(alpha, T, s), alpha, T, s, quad=False)

    def cost_of(self, z, nodes=8):
        """(1/d) int Gamma.Gamma dt with ``nodes`` Gauss points per interval (the reported cost)."""
        x, w = np.polynomial.legendre.leggauss(nodes)
        N = self.intervals
        s = ((np.arange(N)[:, None] + (x[None] + 1) / 2) / N).ravel()
        G = self.evaluate(self.alpha_of(z), z[0], s)["Gamma"]
        return float(np.tile(w / 2 / N, N) @ (G * G @ self.cw)) / self.speed

    # ---- the NLP -------------------------------------------------------------------------------
    def _point_rows(self):
        """S (21, 44) and the scales: point constraints S v in [lo, hi] (scaled)."""
        p, L = self.params, self.limits
        Mg, Lp, hp, lp = self.Mg, p["Lp"], p["hp"], p["lp"]
        S = np.zeros((21, 44))
        iFx, iFz, iMy = _F, _F + 1, _F + 2
        S[0, iFz] = 1 / Mg
        S[1, iFz], S[1, iFx] = p["mu"] / Mg, -1 / Mg
        S[2, iFz], S[2, iFx] = p["mu"] / Mg, 1 / Mg
        # toe share (My - hp Fx + lp Fz)/Lp, heel = Fz - toe; cop rows: share*Lp - margin*Fz >= 0
        toe = np.zeros(44)
        toe[iMy], toe[iFx], toe[iFz] = 1 / Lp, -hp / Lp, lp / Lp
        heel = -toe
        heel[iFz] += 1
        m = L["cop_margin"]
        for r, share in ((3, heel), (4, toe)):
            S[r] = share * Lp / (Mg * Lp)
            S[r, iFz] -= m / (Mg * Lp)
        S[5, _CP + 1] = 1 / L["clearance"]
        S[6, _CP + 3] = 1 / L["clearance"]
        S[7, _X + 2], S[7, _X + 1] = 1, -1
        S[8, _X + 3], S[8, _X + 4] = 1, -1
        S[9:15, _XD:_XD + 9] = self.fast.B.T / L["joint_speed"]
        S[15:21, _G:_G + 6] = np.eye(6) / L["torque"]
        return S

    def nlp_bounds(self, safety, end_safety=1e-6):
        """Lower and upper bounds of the constraint vector (the active point rows, then the end rows)
        of :meth:`nlp`."""
        lo, hi, lo_e, hi_e = self._bounds(safety, end_safety)
        a = self.active
        return np.concatenate([lo[a], lo_e, np.zeros(8)]), np.concatenate([hi[a], hi_e, np.zeros(8)])

    def _bounds(self, safety, end_safety=1e-6):
        """Bounds of every point row (points, 21) and of the touchdown inequalities (10), tightened by
        ``safety`` on the (scaled) point rows, so that the constraints hold between the points too,
        and by ``end_safety`` on the touchdown rows (imposed where they apply). ``safety``: one number,
        or one per point row (21: a row that dipped below its bound between the points gets more)."""
        L = self.limits
        s = self.s_pts
        n = s.size
        lo = np.empty((n, 21))
        hi = np.empty((n, 21))
        lo[:, 0], hi[:, 0] = L["min_normal_force"], np.inf
        lo[:, 1:5], hi[:, 1:5] = 0.0, np.inf
        prof = (4 * s * (1 - s)) ** 2
        inner = (s > 0) & (s < 1)
        lo[:, 5:7] = np.where(inner, prof, -np.inf)[:, None]
        hi[:, 5:7] = np.inf
        lo[:, 7:9], hi[:, 7:9] = L["knee_flexion_min"], L["knee_flexion_max"]
        lo[:, 9:21], hi[:, 9:21] = -1.0, 1.0
        lo_e = np.array([L["landing_speed"]] * 2 + [-L["landing_vx"]] * 2 + [0.0] * 2 + [L["liftoff_speed"]] * 2
                        + [L["landing_impulse"]] * 2) / self._end_scale
        hi_e = np.array([np.inf] * 2 + [L["landing_vx"]] * 2 + [np.inf] * 6) / self._end_scale
        sf = np.broadcast_to(np.asarray(safety, dtype=float), (21,))
        lo, hi = lo + sf, hi - sf
        lo_e, hi_e = lo_e + end_safety, hi_e - end_safety
        lo[:, 7:9] = np.where(np.isfinite(lo[:, 7:9]), lo[:, 7:9], -np.inf)
        return lo, hi, lo_e, hi_e

    def point_slacks(self, z, safety):
        """The scaled slack of every point row (points, 21) at z inside its bounds tightened by
        ``safety`` (negative: violated; the distance to the nearer bound of a two-sided row)."""
        T = float(z[0])
        a = self.alpha_of(z).T
        B0, B1, B2 = self.B
        V, _ = self.core.gait_points(B0 @ a, B1 @ a / T, B2 @ a / T ** 2, jacobian=False)
        g = V @ self._point_rows().T
        lo, hi, _, _ = self._bounds(safety)
        with np.errstate(invalid="ignore"):
            return np.minimum(g - lo, hi - g)

    @property
    def _end_scale(self):
        M = self.core.total_mass
        return np.array([0.1] * 4 + [M * 0.1] * 2 + [0.1] * 2 + [M * 0.1] * 2)

    def _u(self, z):
        """Point inputs u = (p, p', p'') (n, 18) and their Jacobians U = du/dz (n, 18, nz)."""
        T = float(z[0])
        a = self.alpha_of(z).T
        B0, B1, B2 = self.B
        P, dP, ddP = B0 @ a, B1 @ a / T, B2 @ a / T ** 2
        n = P.shape[0]
        U = np.zeros((n, 18, z.size))
        U[:, 0:6, 1:] = self.BE[0]
        U[:, 6:12, 1:] = self.BE[1] / T
        U[:, 12:18, 1:] = self.BE[2] / T ** 2
        U[:, 6:12, 0] = -dP / T
        U[:, 12:18, 0] = -2 * ddP / T
        return T, P, dP, ddP, U

    def nlp(self, z):
        """(cost, constraint vector, cost gradient, constraint Jacobian (dense)) at z."""
        z = np.asarray(z, dtype=float)
        T, P, dP, ddP, U = self._u(z)
        V, J = self.core.gait_points(P, dP, ddP, jacobian=True, corner_rates="last")
        ie = self.iend
        nz = z.size
        # cost (1/v) sum w G.G
        G = V[:, _G:_G + 6]
        cost = float(self.w_pts @ (G * G @ self.cw)) / self.speed
        gG = 2 * (self.w_pts[:, None] * G * self.cw) / self.speed      # d cost / d Gamma_i
        g_cost_u = np.einsum("ic,icq->iq", gG, J[:, _G:_G + 6])         # (n, 18)
        grad = np.einsum("iq,iqz->z", g_cost_u, U)
        # the active point rows (:meth:`set_active`)
        S = self._point_rows()
        ip, ir = self._ip, self._ir
        gp = (V @ S.T)[ip, ir]
        SJ = np.matmul(S, J)                                            # (n, 21, 18)
        if ip.size == SJ.shape[0] * 21:                                 # every row: no gather (1.8 against 2.9 ms)
            Jp = np.matmul(SJ, U).reshape(-1, nz)
        else:
            Jp = np.einsum("kq,kqz->kz", SJ[ip, ir], U[ip])
        # end rows (b7_gait_touchdown: the same rows as _end_rows, in one core call)
        ge, Jg_u = self._touchdown(P[ie], dP[ie], ddP[ie])
        Jg = Jg_u @ U[ie]
        Jg[10, 0] -= self.speed                                         # ankle x - v T
        Jg[12:18] -= U[0, 6:12]                                         # - q1..q6 rates at s = 0
        ge[10] -= self.speed * T
        ge[12:18] -= dP[0]
        self._last = (z.copy(), T, P, dP, ddP, U, V, J, S, Jg_u)
        return cost, np.concatenate([gp, ge]), grad, np.vstack([Jp, Jg])

    @property
    def _td_scale_inv(self):
        """1 / the scale of each of b7_gait_touchdown's 18 rows in the NLP (the equalities unscaled)."""
        return 1.0 / np.concatenate([self._end_scale, np.ones(8)])

    def _touchdown(self, p, dp, ddp):
        """The touchdown rows at the end point (b7_gait_touchdown: landing velocity and scuff, the
        impact's heel and toe impulses, lift-off, landing order, then the equalities: the right ankle
        at (d, hp) and the relabelled post-impact rates on q1..q6), scaled as in the NLP, without the
        equalities' linear parts in T and in the start rates (added by the caller), and their
        Jacobian (18, 18) w.r.t. the end point's (p, p', p'')."""
        rows, J = self.core.gait_touchdown(p, dp, ddp)
        w = self._td_scale_inv
        return rows * w, J * w[:, None]

    def hessian(self, z, lam, sigma, h=1e-7):
        """The Hessian of the Lagrangian sigma cost + lam . g at z (dense, nz x nz); lam in the layout of
        :meth:`nlp` (the active point rows, then the touchdown rows).

        Exact in its structure: sum over points of U^T H_i U plus the second derivatives of u in T,
        H_i the Hessian of the point's Lagrangian in its (p, p', p''): the cost's Gauss-Newton term
        exactly, and sum nu_k d2 V_k from forward differences of the core's exact Jacobian along the
        12 directions of (p, p') (V is linear in p''). The touchdown rows' Hessian likewise from
        differences of their exact Jacobian in the end point's (p, p')."""
        z = np.asarray(z, dtype=float)
        if self._last is None or not np.array_equal(self._last[0], z):
            self.nlp(z)
        _, T, P, dP, ddP, U, V, J, S, Jg = self._last
        n, nz = P.shape[0], z.size
        ie = self.iend
        k = self._ip.size
        lam_p = np.zeros((n, 21))                                      # the screened rows' are 0
        lam_p[self._ip, self._ir] = lam[:k]
        lam_e = np.asarray(lam[k:])
        nu = lam_p @ S                                                 # (n, 44)
        G = V[:, _G:_G + 6]
        wG = sigma * 2 * (self.w_pts[:, None] * G * self.cw) / self.speed
        nu[:, _G:_G + 6] += wG
        g_u = np.matmul(nu[:, None, :], J)[:, 0, :]                    # gradient of each point's Lagrangian
        H = self.core.gait_hessian(P, dP, ddP, nu, h)
        JG = J[:, _G:_G + 6]
        H += sigma * 2 * (self.w_pts / self.speed)[:, None, None] * np.matmul(np.transpose(JG, (0, 2, 1)), self.cw[None, :, None] * JG)
        # touchdown rows: every one is linear in the pre-impact rates at a fixed configuration
        # (corner velocities A X', the impact X'+ = X' + D^-1 A^T lam with lam linear in X', the
        # lift-off rows A X'+), and X' is linear in p' at fixed p: the (p', p') block is zero, and the
        # p columns (forward differences of the exact Jacobian, b7_gait_touchdown_hessian) give the rest
        g_e = lam_e @ Jg
        He = self.core.gait_touchdown_hessian(P[ie], dP[ie], ddP[ie], lam_e * self._td_scale_inv, h)
        H[ie] += He
        g_u[ie] += g_e
        g_u[0, 6:12] -= lam_e[12:18]          # the periodicity rows' - p'(0): linear in u, curved in T
        Hz = U.reshape(-1, nz).T @ np.matmul(H, U).reshape(-1, nz)
        # u's own curvature in T: p' = B1 a / T, p'' = B2 a / T^2
        gdp, gddp = g_u[:, 6:12], g_u[:, 12:18]
        Hz[0, 0] += float(np.sum(gdp * dP) * 2 / T ** 2 + np.sum(gddp * ddP) * 6 / T ** 2)
        cross = -(np.einsum("iq,iqz->z", gdp, U[:, 6:12, :]) + 2 * np.einsum("iq,iqz->z", gddp, U[:, 12:18, :])) / T
        cross[0] = 0.0
        Hz[0, :] += cross
        Hz[:, 0] += cross
        return Hz

class _IpoptAdapter:
    """cyipopt's problem interface over :meth:`SplineProblem.nlp`, one evaluation per point z."""

    def __init__(self, prob, cost_scale):
        self.prob, self.cs = prob, cost_scale
        self._z = None
        self.n_eval = self.n_hess = 0
        n = prob.s_pts.size
        # sparsity: a point's rows depend on T and on the coefficients whose basis is nonzero there
        nz = prob.nz
        nc = prob.nc
        E3 = prob.E.reshape(6, nc, -1)
        nzb = (np.abs(prob.B[0]) + np.abs(prob.B[1]) + np.abs(prob.B[2])) > 0      # (n, nc)
        dep = np.einsum("cjk,ij->ik", E3, nzb.astype(float)) > 0                   # (n, nz - 1)
        dep = np.column_stack([np.ones(n, bool), dep])                               # T: every point
        # (the active point rows only: prob.set_active)
        ip = prob._ip
        k = ip.size
        cnt = dep.sum(axis=1)[ip]
        rows = np.repeat(np.arange(k), cnt)
        cols = np.nonzero(dep[ip])[1]
        # the touchdown rows dense (their true pattern, the end point's and the start rates'
        # coefficients and T, made MUMPS slower: 14 -> 21 ms an iteration, CK 0.4 + RK 0.6 m/s)
        self.rows = np.concatenate([rows, np.repeat(k + np.arange(18), nz)])
        self.cols = np.concatenate([cols, np.tile(np.arange(nz), 18)])
        # the Hessian dense (its lower triangle): its true pattern (T with everything, the points'
        # cliques of coefficients: 3030 of 4656 entries) made MUMPS slower too, 15 -> 26 ms
        self.hrows, self.hcols = np.tril_indices(nz)

    def _eval(self, z):
        if self._z is None or not np.array_equal(z, self._z):
            self._v = self.prob.nlp(np.asarray(z, dtype=float))
            self._z = np.array(z, copy=True)
            self.n_eval += 1
        return self._v

    def objective(self, z):
        return self._eval(z)[0] / self.cs

    def gradient(self, z):
        return self._eval(z)[2] / self.cs

    def constraints(self, z):
        return self._eval(z)[1]

    def jacobian(self, z):
        return self._eval(z)[3][self.rows, self.cols]

    def jacobianstructure(self):
        return self.rows, self.cols

    def hessianstructure(self):
        return self.hrows, self.hcols

    def hessian(self, z, lagrange, obj_factor):
        self.n_hess += 1
        H = self.prob.hessian(z, lagrange, obj_factor / self.cs)
        return H[self.hrows, self.hcols]


def warm_multipliers(info, s_old, s_new):
    """IPOPT's multipliers of a solve on the constraint points s_old carried to s_new (a superset: the
    refinement adds points; the new points' rows start at 0): the ``warm`` of :func:`solve_ipopt`. Both in
    the full layout (every row of every point, screened or not: the screening is solve_ipopt's own)."""
    lam = np.asarray(info["mult_g"])
    n_old = s_old.size
    g = np.zeros((s_new.size, 21))
    g[np.searchsorted(s_new, s_old)] = lam[:21 * n_old].reshape(n_old, 21)
    return np.concatenate([g.ravel(), lam[21 * n_old:]]), info["mult_x_L"], info["mult_x_U"]


# MUMPS without its scaling and the permutation of its matching (ICNTL 8 and 6): the rows are scaled
# here already, and both cost about a sixth of IPOPT's time per iteration (measured: CK 0.4 + RK 0.6
# m/s, 62 iterations, 1.41 -> 1.17 s CPU; the same minima at 0.2-0.6 and 1.0 m/s). Measured and
# not taken: IPOPT's gradient-based scaling capped lower (5 instead of 100: 277 -> 190 iterations at
# 0.2-0.6 m/s, but at 1.0 and 1.5 m/s every start then lands in a dearer minimum, RK 1.5 m/s 5592
# against 2775), warm-start pushes of 1e-3..1e-8 (no better over the six: 117-214 re-solve iterations
# against 142 at 1e-4), other barrier oracles and globalizations.
WARM_PUSH = 1e-4
IPOPT_OPTIONS = {"mumps_scaling": 0, "mumps_permuting_scaling": 0}


# Constraint screening: IPOPT is given only the point rows whose scaled slack at its start point is below
# SCREEN; the others, far inside their bounds (torques and joint speeds at low speed, the normal force,
# friction ...), are checked after the solve. A screened row that holds at the solution has no multiplier
# there: the screened minimum is then the full problem's. A screened row found violated is admitted at
# every point, with every screened row nearer than ADMIT to its bound, and the solve repeated from its
# start (not from the violating solution: warm re-solves from there wandered into dearer minima, CK 0.6
# m/s 114.73 against 109.15); the ADMIT_ROUNDS-th admission gives every row (measured: at most one
# admission, of 13-22 rows, in the cases below).
# Why: IPOPT's work (MUMPS on the KKT system), cyipopt's copy of the Jacobian and our Jacobian all grow
# with the rows given (12 intervals: 1029 point rows, ~37,500 Jacobian nonzeros; given 245-545 of the
# 1029 when screened: 0.2-0.6 m/s 245-260, 1.0-2.3 m/s 365-545).
# Which rows: SCREENED_ROWS, the force rows (normal force, friction, heel centre of pressure), the
# joint speeds and the torques. Not the swing foot's clearance and the knee angles: the screened
# problem lowers the swing foot and stretches the knee through them (measured, coarse minimum -> fine
# mesh, CK 1.0 and 2.0 m/s: clearance at 13 and 4 points, the knee at 25), nor the toe's centre of
# pressure (near its bound nearly everywhere).
# Which starts: only a start that is a gait already (the touchdown equalities met to SCREEN_EQ: the
# solution of a neighbouring problem, as the coarse minimum carried to the fine mesh, a continuation's
# neighbour or a refinement's re-solve; measured 1e-13..1e-10) is screened, its slacks predicting the
# solution's. A cold start (the Bezier guesses: equalities violated by 0.8-13) is not: rows 4.7 from
# their bounds there were at them at the solution.
# The barrier: such a start's solve keeps IPOPT's adaptive barrier below SCREEN_BARRIER's mu_max (1e-5
# instead of 1e5). Uncapped, the far rows' barrier terms shape IPOPT's path, and leaving them out sent
# it elsewhere (measured: 531 -> 741 iterations over the cases below, a refinement's warm re-solve at
# CK 0.4 m/s 11 -> 59, the adaptive barrier restarting at 4e-5 instead of 8e-7 with fewer rows; CK 1.0
# m/s 722.7 against 619.8). Capped, the screened solve reaches the full one's minima (to 1e-6 in the
# cases below) in about its iterations (522 against 454 with the cap alone); the cap alone changes
# the full solve little (the pipeline below 15.8 -> 14.7 s).
# Measured (benchmarks/bench_screen.py, CPU, the default pipeline G.optimize(knee, v, workers=1) at
# CK/RK 0.2, 0.4, 0.6, CK 1.0, RK 1.5, CK 2.0, RK 2.3 m/s, and the continuation of each to v + 0.05 from
# the unscreened gait): the fine solves 16.3 -> 10.1 ms an iteration, 531 -> 522 iterations, 8.7 ->
# 5.3 s; the pipeline (with its unscreened coarse starts) 15.8 -> 12.4 s; the continuations 8.2 -> 4.0 s.
# The same minima (1e-6) but for two cheaper ones, feasible: CK 1.0 m/s 619.74 against 619.84, CK
# 0.2 -> 0.25 m/s 9.149 against 17.947. Thresholds: SCREEN 0.7 (fewer rows screened) was no better;
# mu_max 1e-6 slower at RK 2.3 m/s (162 against 121 iterations); the monotone barrier from mu 1e-5
# a dearer minimum at RK 0.2 m/s (+1.1 %).
SCREEN = 0.5
SCREENED_ROWS = np.r_[0:4, 9:21]
SCREEN_EQ = 1e-3
SCREEN_BARRIER = {"mu_max": 1e-5}
ADMIT = 0.25
ADMIT_ROUNDS = 2


def solve_ipopt(prob, z0, *, safety=1e-3, tol=1e-8, max_iter=500, print_level=0, hessian='exact', warm=None,
                options=None, screen="default"):
    """IPOPT's solve of the transcription from z0: (z, info dict; info['n_iter'] its iterations, over
    the screening's repeats). warm: the multipliers of a previous solve near z0 (:func:`warm_multipliers`;
    every point row's), IPOPT's warm start with its iterates pushed 1e-4 inside their bounds (a
    refinement's re-solve: measured 13-28 iterations instead of 17-72; tighter pushes, or the monotone
    barrier, took more). screen: the scaled slack at z0 above which a point row of ``SCREENED_ROWS`` is
    left out of the NLP (``SCREEN`` by default, None: every row; only if z0 meets the touchdown
    equalities to ``SCREEN_EQ``); the solution meets every row at every point either way.
    info['mult_g'] is in the full layout (every point row, then the touchdown rows; a screened row's
    multiplier 0); info['screened'] counts the rows left out of the last solve, info['admitted'] the
    rows admitted back."""
    if screen == "default":
        screen = SCREEN
    n = prob.s_pts.size
    sf = np.broadcast_to(np.asarray(safety, dtype=float), (21,))
    active = np.ones((n, 21), bool)
    if screen is not None:
        prob.set_active(np.zeros((n, 21), bool))        # the touchdown rows alone
        if np.max(np.abs(prob.nlp(z0)[1][-8:])) <= SCREEN_EQ:       # else a cold start: see SCREEN_EQ
            options = dict(SCREEN_BARRIER, **(options or {}))
            active[:, SCREENED_ROWS] = prob.point_slacks(z0, sf)[:, SCREENED_ROWS] < screen
            if warm is not None:    # a row with a multiplier is at its bound: given whatever its slack
                active |= np.asarray(warm[0][:21 * n]).reshape(n, 21) != 0
    n_iter, n_eval, admitted, rnd = 0, 0, 0, 0
    while True:
        prob.set_active(active)
        z, info = _solve_ipopt_once(prob, z0, safety, tol, max_iter, print_level, hessian, warm, options)
        n_iter, n_eval = n_iter + info["n_iter"], n_eval + info["n_eval"]
        k = int(active.sum())
        lam = np.zeros((n, 21))
        lam[active] = info["mult_g"][:k]
        if active.all() or int(info["status"]) not in (0, 1):
            break
        sl = prob.point_slacks(z, sf)
        bad = ~active & (sl < 0)
        if not bad.any():
            break
        rnd += 1
        add = ~active & (bad.any(axis=0)[None, :] | (sl < ADMIT)) if rnd < ADMIT_ROUNDS else ~active
        admitted += int(add.sum())
        active = active | add
    prob.set_active(None)       # the problem's NLP is the full one again for its other users
    info = dict(info, n_iter=n_iter, n_eval=n_eval, screened=int((~active).sum()), admitted=admitted,
                mult_g=np.concatenate([lam.ravel(), info["mult_g"][k:]]))
    return z, info


def _solve_ipopt_once(prob, z0, safety, tol, max_iter, print_level, hessian, warm, options):
    """One IPOPT solve of the NLP with the problem's active rows (warm: in the full layout)."""
    import cyipopt
    ad = _IpoptAdapter(prob, cost_scale=(0.1 * prob.Mg) ** 2 / prob.speed)
    cl, cu = prob.nlp_bounds(safety)
    lb = np.full(prob.nz, -1.6)
    ub = np.full(prob.nz, 1.6)
    lb[0], ub[0] = 0.15, 2.5
    nlp = cyipopt.Problem(n=prob.nz, m=cl.size, problem_obj=ad, lb=lb, ub=ub, cl=cl, cu=cu)
    for k, v in ((("hessian_approximation", hessian),) + (("tol", tol), ("constr_viol_tol", 1e-10),
                 ("acceptable_tol", 1e-6), ("max_iter", int(max_iter)), ("print_level", int(print_level)),
                 ("mu_strategy", "adaptive"), ("sb", "yes"), ("print_timing_statistics", "yes" if print_level >= 5 else "no"), ("limited_memory_max_history", 20))):
        nlp.add_option(k, v)
    for k, v in dict(IPOPT_OPTIONS, **(options or {})).items():
        nlp.add_option(k, v)
    kw = {}
    if warm is not None:
        for k in ("warm_start_bound_push", "warm_start_bound_frac", "warm_start_slack_bound_push",
                  "warm_start_slack_bound_frac", "warm_start_mult_bound_push"):
            nlp.add_option(k, WARM_PUSH)
        nlp.add_option("warm_start_init_point", "yes")
        n = prob.s_pts.size
        lam = np.concatenate([np.asarray(warm[0][:21 * n]).reshape(n, 21)[prob.active], warm[0][21 * n:]])
        kw = dict(lagrange=lam, zl=warm[1], zu=warm[2])
    z, info = nlp.solve(np.clip(z0, lb, ub), **kw)
    info = dict(info, n_eval=ad.n_eval, n_iter=ad.n_hess)
    return z, info
