"""Minimum-torque periodic walking gaits (issue 9) and walking them on the FMU.

The gait (as in Hobon, Lakbakbi Elyaaqoubi, Abba, "Gait Optimization of a Rolling Knee Biped at Low
Walking Speeds", 2013): a single support phase of duration T on the flat left foot, anchored with its
ankle at (0, hp); the right (swing) foot leaves the ground behind at x = -d and lands flat at x = d
(d = speed * T, the step length); a plastic impact with unilateral impulses; the legs swap roles
(q0 <-> q5, q1 <-> q4, q2 <-> q3) and the hip moves back by d, which gives the start state again.

**Independent coordinates.** With the stance foot flat and anchored, q0 = 0 and (xH, zH) follow from
the stance leg (``contact_rows`` of the left flat foot: hip = ankle - leg), so the six angles
p = (q1, q2, q3, q4, q5, q6) (stance shin and thigh, swing thigh, shin and foot, trunk) are a set of
independent coordinates; they are also in one-to-one correspondence with the six actuator angles
th1..th6. Each is a Bezier polynomial of degree M (parameter ``degree``, >= 4) in the phase
s = t / T. Unknowns: the Bezier coefficients a_1..a_M of each coordinate (a_0 is the relabelled a_M,
so the start *position* is periodic by construction; q5's last coefficient is 0: the swing foot lands
flat) and T.

**Torques** by inverse dynamics of the constrained model (``Core.inverse_dynamics`` with
left='flat', right='none': 6 DOF, 6 torques, unique).

**Cost** C = (1/d) * integral Gamma^T Gamma dt (N^2.m^2.s/m), Gauss-Legendre quadrature in s.
Reported as well: the mechanical cost of transport integral sum |Gamma_i dth_i| dt / (M g d) and the
peak |Gamma_i| per joint.

**Impact.** At touchdown the consistent contact set is chosen by :func:`consistent_impact` (the rule
of the FMU's contact_auto): the candidates are "landing foot flat, rear foot released" and "both
feet flat"; the chosen one has every corner impulse >= 0 (a flat foot's impulse split on heel and
toe) and every released corner moving up after the impact. The optimiser imposes that the first
candidate is consistent (the rear foot lifts off at impact).

**Constraints** (``DEFAULT_LIMITS``, each checked on the constraint grid and, after the solve, on a
fine grid where the worst points are added to the grid and the problem solved again):

============================  ==================================================================
``normal_force``              stance Fz >= min_normal_force * M g (N)
``friction``                  |Fx| <= mu Fz (N)
``cop``                       centre of pressure inside the sole, cop_margin (5 mm) from heel/toe (m)
``clearance``                 swing heel and toe z >= clearance * (4 s (1 - s))^2: 1 cm at mid-step,
                              0 at lift-off and touchdown, flat there (m)
``knee_hyperextension``       knee flexion q2 - q1 (left), q3 - q4 (right) >= knee_flexion_min (rad)
``knee_flexion_max``          knee flexion <= knee_flexion_max (rad)
``joint_speed``               |dth_i| <= joint_speed (rad/s)
``torque``                    |Gamma_i| <= torque (N.m)
``landing_velocity``          swing heel and toe move down at touchdown, by >= landing_speed (m/s)
``impact_impulse``            heel and toe impulses of the landing foot >= 0 (N.s)
``landing_order``             the right heel alone, and the toe alone, would land with a normal
                              impulse >= landing_impulse (N.s): the flat landing stays consistent
                              whichever corner touches first (in closed loop they never touch at
                              exactly the same instant)
``landing_scuff``             swing heel and toe move horizontally by <= landing_vx at touchdown (m/s)
``liftoff_velocity``          rear heel and toe move up after the impact, by >= liftoff_speed (m/s)
``periodicity``               1e-8 - largest periodicity / landing-position error (rad/s, m)
============================  ==================================================================

:func:`optimize` returns a :class:`Gait` whose ``margins`` holds the smallest slack of each (>= 0 when
met); a request that cannot be met raises :class:`GaitInfeasible` naming the violated constraint.
Solver: SLSQP with finite-difference gradients through the C core, several starts; the paper's
simplex (Nelder-Mead) with penalty functions is ``method='nelder-mead'``.
"""
from __future__ import annotations

import ctypes as C
import time as _time
from dataclasses import dataclass, field
from math import comb

import numpy as np

from . import core as _core

__all__ = ["optimize", "walk", "Gait", "GaitInfeasible", "consistent_impact", "relabel",
           "DEFAULT_LIMITS", "COORDS"]

COORDS = ("q1", "q2", "q3", "q4", "q5", "q6")     # the independent coordinates of the stance-flat mode
_P = np.array([1, 2, 3, 4, 5, 6])                 # their columns in X
# relabelling of X (legs swap roles): q0<->q5, q1<->q4, q2<->q3, q6, xH, zH
_SWAP = np.array([5, 4, 3, 2, 1, 0, 6, 7, 8])

DEFAULT_LIMITS = {
    "cop_margin": 0.005,         # m: centre of pressure at least this far inside heel and toe
    "clearance": 0.01,           # m: swing corners above clearance * (4 s (1 - s))^2
    "min_normal_force": 0.02,    # fraction of M g: stance normal force at least this
    "landing_speed": 0.01,       # m/s: swing corners move down at touchdown by at least this
    "landing_vx": 0.05,          # m/s: swing corners' horizontal speed at touchdown at most this
    "landing_impulse": 0.1,      # N.s: the right heel alone, and the toe alone, would push by this
    "liftoff_speed": 0.01,       # m/s: rear corners move up after the impact by at least this
    "knee_flexion_min": 0.0,     # rad: no hyper-extension (q2 - q1 >= 0, q3 - q4 >= 0)
    "knee_flexion_max": 2.0,     # rad
    "joint_speed": 8.0,          # rad/s: |dth_i|
    "torque": 150.0,             # N.m: |Gamma_i|
}
PERIODIC_TOL = 1e-8


class GaitInfeasible(ValueError):
    """No gait meets the constraints; ``constraint`` names the most violated one, ``margins`` holds
    the smallest slack of every constraint at the best point found."""

    def __init__(self, message, constraint, margins):
        super().__init__(message)
        self.constraint = constraint
        self.margins = margins


def relabel(X):
    """The state with the legs' roles swapped (q0<->q5, q1<->q4, q2<->q3); works on (..., 9)."""
    return np.asarray(X)[..., _SWAP]


# ---- Bezier polynomials ----------------------------------------------------------------------

def bernstein(degree, s):
    """Bernstein basis of the degree on phases s and its first two derivatives d/ds: 3 x (n, M+1)."""
    s = np.asarray(s, dtype=float)
    M = degree
    out = []
    for der in range(3):
        B = np.zeros((s.size, M + 1))
        for k in range(M + 1):
            # b_k = comb(M, k) s^k (1 - s)^(M - k), expanded: sum_j c_j s^j
            coef = np.zeros(M + 1)
            for j in range(M - k + 1):
                coef[k + j] = comb(M, k) * comb(M - k, j) * (-1) ** j
            poly = np.polynomial.Polynomial(coef).deriv(der) if der else np.polynomial.Polynomial(coef)
            B[:, k] = poly(s)
        out.append(B)
    return out


# ---- fast evaluation through the C core ---------------------------------------------------------

class _Fast:
    """The C core called with pre-allocated buffers (void pointers, no per-call allocation).

    The optimiser evaluates the inverse dynamics and the contact rows tens of thousands of times;
    going through :class:`biped7.core.Core`'s convenience methods would cost more than the physics.
    """

    def __init__(self, core):
        self.core = core
        lib = C.CDLL(str(_core.library_path()))
        dp, ci = C.c_void_p, C.c_int
        lib.b7_contact_rows.restype = ci
        lib.b7_contact_rows.argtypes = [dp, ci, ci, dp, dp, dp, dp, dp]
        lib.b7_dynamics_terms.restype = None
        lib.b7_dynamics_terms.argtypes = [dp, dp, dp, dp, dp, dp]
        self.lib = lib
        self.m = core.model_address
        self.hp = core.params["hp"]
        self.B = core.input_matrix()

    def rows(self, foot, kind, X, Xd):
        """A (n, r, 9), drift (n, r), c (n, r) of one foot's contact rows at each state row."""
        n = X.shape[0]
        A, a, c = np.zeros((n, 3, 9)), np.zeros((n, 3)), np.zeros((n, 3))
        f = self.lib.b7_contact_rows
        pX, pXd, pA, pa, pc = X.ctypes.data, Xd.ctypes.data, A.ctypes.data, a.ctypes.data, c.ctypes.data
        k = _core.CONTACTS[kind]
        r = 3
        for i in range(n):
            r = f(self.m, foot, k, pX + 72 * i, pXd + 72 * i, pA + 216 * i, pa + 24 * i, pc + 24 * i)
        return A[:, :r], a[:, :r], c[:, :r]

    def states(self, P, dP, ddP):
        """X, Xd, Xdd (n, 9) of the stance-flat mode (left foot flat, ankle at (0, hp)) from the six
        independent coordinates (n, 6): hip = ankle - leg, from the left flat foot's contact rows."""
        n = P.shape[0]
        X, Xd, Xdd = np.zeros((n, 9)), np.zeros((n, 9)), np.zeros((n, 9))
        X[:, _P], Xd[:, _P], Xdd[:, _P] = P, dP, ddP
        A, a, c = self.rows(0, "flat", X, Xd)     # c: ankle relative to the hip (hip at 0)
        X[:, 7], X[:, 8] = -c[:, 0], self.hp - c[:, 1]
        # A_c Xd = 0 and A_c Xdd + A_c' Xd = 0 on the ankle rows (their hip entries are 1; the drift
        # holds only angle rates, so evaluating it with zero hip rates is exact)
        Xd[:, 7] = -np.einsum("nj,nj->n", A[:, 0], Xd)
        Xd[:, 8] = -np.einsum("nj,nj->n", A[:, 1], Xd)
        Xdd[:, 7] = -np.einsum("nj,nj->n", A[:, 0], Xdd) - a[:, 0]
        Xdd[:, 8] = -np.einsum("nj,nj->n", A[:, 1], Xdd) - a[:, 1]
        self.last_rows = A        # the stance rows at these states (they do not depend on xH, zH)
        return X, Xd, Xdd

    def inverse_dynamics(self, X, Xd, Xdd, A=None):
        """Gamma (n, 6) and F (n, 3: FxL, FzL, MyL) of the stance-flat mode (left flat, right none).

        The same unique torques as ``Core.inverse_dynamics(X, Xd, Xdd, 'flat', 'none')`` (tested to
        1e-9), solved as the square system D X'' + H + Q = B Gamma + A_cL^T F for all n points at
        once: the core's general minimum-norm SVD route costs 6x more per point.
        """
        n = X.shape[0]
        D, HQ, Q = np.zeros((n, 9, 9)), np.zeros((n, 9)), np.zeros((n, 9))
        f, m = self.lib.b7_dynamics_terms, self.m
        pX, pXd, pD, pH, pQ = X.ctypes.data, Xd.ctypes.data, D.ctypes.data, HQ.ctypes.data, Q.ctypes.data
        for i in range(n):
            f(m, pX + 72 * i, pXd + 72 * i, pD + 648 * i, pH + 72 * i, pQ + 72 * i)
        if A is None:
            A = self.rows(0, "flat", X, Xd)[0]
        K = np.empty((n, 9, 9))
        K[:, :, :6] = self.B
        K[:, :, 6:] = np.transpose(A, (0, 2, 1))
        rhs = np.einsum("nij,nj->ni", D, Xdd) + HQ + Q
        sol = np.linalg.solve(K, rhs[..., None])[..., 0]
        return sol[:, :6], sol[:, 6:]

    def corners(self, foot, X, Xd):
        """Heel and toe of a foot: positions (n, 2, 2: corner, xz) and velocities (n, 2, 2)."""
        pos, vel = np.zeros((X.shape[0], 2, 2)), np.zeros((X.shape[0], 2, 2))
        for j, kind in enumerate(("heel", "toe")):
            A, _, c = self.rows(foot, kind, X, Xd)
            pos[:, j] = c[:, :2]
            vel[:, j] = np.einsum("nrj,nj->nr", A, Xd)
        return pos, vel


def _split(F3, p):
    """Vertical force (or impulse) of a flat foot's wrench (Fx, Fz, M about the ankle) split on its
    heel and toe: (heel, toe). Both >= 0 is the same as the centre of pressure on the sole."""
    Fx, Fz, My = F3[..., 0], F3[..., 1], F3[..., 2]
    lp, lp1, hp = p["lp"], p["Lp"] - p["lp"], p["hp"]
    toe = (My - hp * Fx + lp * Fz) / (lp + lp1)
    return Fz - toe, toe


def consistent_impact(core, X, Xd_minus, landing="right"):
    """The plastic impact of a foot landing flat, with the consistent contact set.

    Candidates, in order: the landing foot flat with the rear foot released; both feet flat. The
    first whose corner impulses are all >= 0 (a flat foot's impulse split on heel and toe) and whose
    released corners move up (z velocity > 0) after the impact is chosen: the rule of the FMU's
    contact_auto. Returns a dict: 'contacts' (left, right), 'Xd_plus', 'impulse' (6), 'corner_impulse'
    {(foot, corner): N.s}, 'released_velocity' {(foot, corner): m/s}, 'consistent' (bool) and
    'candidates' (the same dicts for every candidate tried, consistent or not).
    """
    X = np.asarray(X, dtype=float)
    p = core.params
    land = _core._foot(landing)
    sets = [("none", "flat") if land == 1 else ("flat", "none"), ("flat", "flat")]
    tried = []
    for left, right in sets:
        Xp, imp = core.impact(X, Xd_minus, left, right)
        kinds = (left, right)
        cimp, vrel = {}, {}
        for f in (0, 1):
            if kinds[f] == "flat":
                h, t = _split(imp[3 * f:3 * f + 3], p)
                cimp[(f, "heel")], cimp[(f, "toe")] = float(h), float(t)
            else:
                for corner in ("heel", "toe"):
                    A, _, _ = core.contact_rows(f, corner, X, Xp)
                    vrel[(f, corner)] = float(A[1] @ Xp)
        ok = all(v >= 0 for v in cimp.values()) and all(v > 0 for v in vrel.values())
        tried.append({"contacts": kinds, "Xd_plus": Xp, "impulse": imp, "corner_impulse": cimp,
                      "released_velocity": vrel, "consistent": ok})
    chosen = next((c for c in tried if c["consistent"]), tried[0])
    return dict(chosen, candidates=tried)


# ---- the gait object -----------------------------------------------------------------------------

@dataclass
class Gait:
    """A periodic gait: one single support step on the left foot, ending with the right foot's
    impact (the legs then swap roles).

    Attributes (SI units): knee, speed (m/s), step_length d (m), period T (s), cost
    (integral Gamma^T Gamma dt / d, N^2.m^2.s/m), cost_of_transport (integral sum |Gamma_i dth_i| dt
    / (M g d)), peak_torques (6, N.m), time (n, 0..T), X, Xd, Xdd (n, 9), Gamma (n, 6), F (n, 3: the
    stance foot's Fx, Fz, My), start (dict of FMU start values at t = 0), margins (name -> smallest
    slack, >= 0 when met), impact (dict of :func:`consistent_impact`), degree and alpha (6, M+1: the
    Bezier coefficients of q1..q6 in s = t/T), method, solve_time (s), params, limits.
    """
    knee: str
    speed: float
    step_length: float
    period: float
    cost: float
    cost_of_transport: float
    peak_torques: np.ndarray
    time: np.ndarray
    X: np.ndarray
    Xd: np.ndarray
    Xdd: np.ndarray
    Gamma: np.ndarray
    F: np.ndarray
    start: dict
    margins: dict
    impact: dict
    degree: int
    alpha: np.ndarray
    method: str
    solve_time: float
    params: dict
    limits: dict
    feasible: bool = True
    history: list = field(default_factory=list)
    scaled_margins: dict = field(default_factory=dict)

    def sample(self, n=None, s=None):
        """Re-sample the designed motion: (time, X, Xd, Xdd, Gamma, F) at n equally spaced phases
        (or at the phases s in [0, 1])."""
        s = np.linspace(0.0, 1.0, n) if s is None else np.asarray(s, dtype=float)
        ev = _Problem(self.knee, self.speed, self.params, self.degree, self.limits)
        r = ev.evaluate(self.alpha, self.period, s)
        return s * self.period, r["X"], r["Xd"], r["Xdd"], r["Gamma"], r["F"][:, :3]

    def result(self, n=None):
        """The designed step as a numpy structured array with the columns of a :func:`biped7.simulate`
        result that describe it (time, q0..zH, dq0..dzH, ddq0..ddzH, Gamma1..6, FxL FzL MyL (FxR..
        zero), xCoPL, th1..th6, dth1..dth6, the sole corners, xCoM zCoM): plotting helpers take it."""
        if n is None:
            t, X, Xd, Xdd, Gam, F = self.time, self.X, self.Xd, self.Xdd, self.Gamma, self.F
        else:
            t, X, Xd, Xdd, Gam, F = self.sample(n)
        core = _core.Core(self.knee, self.params)
        names = (["time"] + list(_core.X_NAMES) + ["d" + x for x in _core.X_NAMES]
                 + ["dd" + x for x in _core.X_NAMES] + [f"Gamma{i}" for i in range(1, 7)]
                 + ["FxL", "FzL", "MyL", "FxR", "FzR", "MyR", "xCoPL"]
                 + [f"th{i}" for i in range(1, 7)] + [f"dth{i}" for i in range(1, 7)]
                 + ["xHeelL", "zHeelL", "xToeL", "zToeL", "xHeelR", "zHeelR", "xToeR", "zToeR",
                    "xCoM", "zCoM"])
        out = np.zeros(len(t), dtype=[(k, float) for k in names])
        out["time"] = t
        for i, x in enumerate(_core.X_NAMES):
            out[x], out["d" + x], out["dd" + x] = X[:, i], Xd[:, i], Xdd[:, i]
        for i in range(6):
            out[f"Gamma{i + 1}"] = Gam[:, i]
        out["FxL"], out["FzL"], out["MyL"] = F[:, 0], F[:, 1], F[:, 2]
        for j in range(len(t)):
            k = core.kinematics(X[j], Xd[j])
            out["xCoPL"][j] = core.center_of_pressure(X[j], "left", "flat", F[j])[0]
            for i in range(6):
                out[f"th{i + 1}"][j], out[f"dth{i + 1}"][j] = k["th"][i], k["dth"][i]
            for f, sd in ((0, "L"), (1, "R")):
                out["xHeel" + sd][j], out["zHeel" + sd][j] = k["heel"][f]
                out["xToe" + sd][j], out["zToe" + sd][j] = k["toe"][f]
            out["xCoM"][j], out["zCoM"][j] = k["com"]
        return out

    def summary(self):
        """One line: speed, d, T, C, cost of transport and peak torques."""
        pk = " ".join(f"{v:.1f}" for v in self.peak_torques)
        return (f"{self.knee} v={self.speed:.2f} m/s d={self.step_length:.3f} m T={self.period:.3f} s "
                f"C={self.cost:.1f} N^2m^2s/m CoT={self.cost_of_transport:.3f} peak |Gamma|=[{pk}] N.m")


# ---- the optimisation problem -----------------------------------------------------------------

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
        Model parameters (INTERFACE.md names); the rest keep their defaults.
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


# ---- walking on the FMU -----------------------------------------------------------------------

_KINDS = {0: "none", 1: "flat", 2: "heel", 3: "toe"}


class GaitController:
    """Feedforward plus computed-torque feedback along a gait, for ``simulate(torques=...)``.

    The stance foot is the one the gait's current step stands on; the step starts (phase s = 0) at
    the touchdown of the other foot, read from the FMU outputs (``mode_left``, ``mode_right``: the
    swing foot touching the ground in any mode after 30 % of a step; the time is the FMU's
    ``last_event_time``, located inside the communication step). With the right foot as stance the
    measured state is relabelled (legs swapped) and the torques mapped back (Gamma1..6 reversed).
    The law, in the six independent coordinates p = q1..q6 of the flat stance:

        p''_ref = p''_d(s) + kp (p_d(s) - p) + kd (p'_d(s) - p')
        Gamma   = inverse dynamics of the controller's model (flat stance) for p''_ref

    which is the feedforward Gamma_d(s) exactly when the robot is on the reference. The phase runs
    on time, s = (t - t_step) / T; past s = 1 (a late touchdown) the Bezier polynomials are
    extrapolated up to ``s_max``.

    Parameters
    ----------
    gait : Gait
    kp, kd : float
        Feedback gains (1/s^2, 1/s) on every coordinate.
    params : dict, optional
        The controller's model parameters (default: the gait's); differ from the FMU's to test
        robustness against model error.
    """

    def __init__(self, gait, kp=900.0, kd=60.0, params=None, s_max=1.3, hold=0.0):
        self.gait, self.kp, self.kd, self.s_max = gait, float(kp), float(kd), float(s_max)
        self.hold = float(hold)
        cparams = dict(gait.params, **(params or {}))
        self.core = _core.Core(gait.knee, {k: v for k, v in cparams.items() if k in _core.PARAM_NAMES})
        self.fast = _Fast(self.core)
        self.T = gait.period
        self.alpha = gait.alpha
        self.reset()

    def reset(self, stance="left", t_step=0.0, t_offset=0.0):
        self.stance, self.t_step, self.t_offset = stance, t_step, t_offset
        self.touchdowns = []          # (time, foot) of each step change

    def reference(self, s):
        """p, p', p'' of the design at phase s (rad, rad/s, rad/s^2)."""
        B0, B1, B2 = bernstein(self.gait.degree, np.atleast_1d(s))
        a = self.alpha.T
        return (B0 @ a)[0], (B1 @ a)[0] / self.T, (B2 @ a)[0] / self.T ** 2

    def __call__(self, t, y):
        t = t + self.t_offset
        ml, mr = int(y.get("mode_left", 1)), int(y.get("mode_right", 0))
        swing_down = mr if self.stance == "left" else ml
        if swing_down != 0 and t - self.t_step > 0.3 * self.T:
            self.stance = "right" if self.stance == "left" else "left"
            self.t_step = float(y.get("last_event_time", t - self.t_offset)) + self.t_offset
            self.touchdowns.append((self.t_step, self.stance))
        X = np.array([y[n] for n in _core.X_NAMES])
        Xd = np.array([y["d" + n] for n in _core.X_NAMES])
        if self.stance == "right":
            X, Xd = relabel(X), relabel(Xd)
        # the torques are held over [t, t + hold): aim at the middle of that interval, where the
        # state is predicted to first order (a zero-order hold lags by hold/2 otherwise)
        h2 = 0.5 * self.hold
        s = min((t + h2 - self.t_step) / self.T, self.s_max)
        pd, dpd, ddpd = self.reference(s)
        X, Xd = X.copy(), Xd.copy()
        if h2:
            X[_P] += h2 * Xd[_P]
            Xd[_P] += h2 * (ddpd + self.kp * (pd - X[_P]) + self.kd * (dpd - Xd[_P]))
        a = ddpd + self.kp * (pd - X[_P]) + self.kd * (dpd - Xd[_P])
        kinds = (ml, mr) if self.stance == "left" else (mr, ml)       # (stance, swing) modes
        Xdd = np.zeros(9)
        Xdd[_P] = a
        landing = t - self.t_step < 0.2 * self.T
        if kinds == (1, 0) or (kinds[1] == 0 and not landing):
            # flat stance (the designed mode; also a stance foot that has rolled onto its heel or toe
            # mid-step, which the flat-foot torques put back down): 6 DOF, 6 torques, square solve
            X[0], Xd[0] = 0.0, 0.0
            A, drift, _ = self.fast.rows(0, "flat", X[None], Xd[None])
            Xdd[7] = -A[0, 0] @ Xdd - drift[0, 0]
            Xdd[8] = -A[0, 1] @ Xdd - drift[0, 1]
            G = self.fast.inverse_dynamics(X[None], Xd[None], Xdd[None], A)[0][0]
        else:
            # a landing foot still on its heel or toe, or both feet down: the same
            # accelerations plus the stance foot driven flat, torques by the core's least-squares
            # inverse dynamics in the actual modes (hip accelerations from the stance contact rows)
            Xdd[0] = -self.kp * X[0] - self.kd * Xd[0]
            kind = _KINDS[kinds[0]] if kinds[0] else "flat"
            A, drift, _ = self.core.contact_rows("left", kind, X, Xd)
            Xdd[7] = -A[0, :7] @ Xdd[:7] - drift[0]
            Xdd[8] = -A[1, :7] @ Xdd[:7] - drift[1]
            try:
                G = self.core.inverse_dynamics(X, Xd, Xdd, _KINDS[kinds[0]], _KINDS[kinds[1]])[0]
            except _core.CoreError:
                G = self.core.inverse_dynamics(X, Xd, Xdd, "none", "none")[0]
            if kinds[0] in (2, 3) and landing:
                G = G.copy()
                G[0] = 0.0        # a foot landing on its heel or toe rolls flat passively
        return G[::-1].copy() if self.stance == "right" else G


def _row_start(row):
    start = {n: float(row[n]) for n in _core.X_NAMES}
    start.update({"d" + n: float(row["d" + n]) for n in _core.X_NAMES})
    return start


def walk(gait, steps, *, fmu=None, step=1e-3, kp=900.0, kd=60.0, params=None, controller_params=None,
         push=None, start=None, progress=None):
    """Walk the gait in closed loop on the FMU with its automatic contact (contact_auto).

    Parameters
    ----------
    gait : Gait
    steps : int
        Steps to walk: the run lasts steps * T (+ T/2 to see the last touchdown).
    fmu : path, optional
    step : float
        Communication step (s).
    kp, kd : float
        Gains of :class:`GaitController`.
    params : dict, optional
        The FMU's parameters (default: the gait's); e.g. {'m3': 22.0} for a trunk 10 % heavier than
        the controller's model.
    controller_params : dict, optional
        The controller's model parameters (default: the gait's).
    push : (time, dict), optional
        At that time (s), add the dict's increments to the state (e.g. (3.3, {'dq6': 0.3}) for a trunk
        push): the run is split there and restarted from the pushed state.
    start : dict, optional
        Start values overriding the gait's start (e.g. a perturbed initial state).

    Returns
    -------
    The :func:`biped7.simulate` result (columns of every FMU output, mode_left, mode_right; attribute
    ``events``), with the attribute ``touchdowns``: the (time, new stance foot) of each step change
    the controller saw.
    """
    from .simulation import simulate
    from .errors import SimulationError
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"steps = {steps}: must be >= 1")
    ctrl = GaitController(gait, kp, kd, controller_params, hold=step)
    fparams = dict(gait.params, **(params or {}))
    st = dict(gait.start, **(start or {}))
    stop = steps * gait.period + 0.5 * gait.period
    kw = dict(knee=gait.knee, params=fparams, step=step, fmu=fmu, torques=ctrl, contact_auto=True,
              progress=progress)
    try:
        res = _walk_runs(simulate, SimulationError, ctrl, stop, st, push, step, kw)
    except SimulationError as e:
        # the rows until the failure keep the step changes seen so far
        if e.result is not None:
            try:
                e.result.touchdowns = list(ctrl.touchdowns)
            except AttributeError:
                pass
        raise
    try:
        res.touchdowns = list(ctrl.touchdowns)
    except AttributeError:
        pass
    return res


def _walk_runs(simulate, SimulationError, ctrl, stop, st, push, step, kw):
    if push is None:
        res = simulate(stop, contact_left="flat", contact_right="none", start=st, **kw)
    else:
        tp, dx = push
        n1 = int(round(tp / step))
        r1 = simulate(n1 * step, contact_left="flat", contact_right="none", start=st, **kw)
        last = r1[-1]
        st2 = _row_start(last)
        for k, v in dx.items():
            st2[k] += v
        ctrl.t_offset = float(last["time"])
        try:
            r2 = simulate(stop - n1 * step, contact_left=_KINDS[int(last["mode_left"])],
                          contact_right=_KINDS[int(last["mode_right"])], start=st2, **kw)
        except SimulationError as e:
            if e.result is not None:
                e.result = _join(r1, e.result, float(last["time"]))
            raise
        res = _join(r1, r2, float(last["time"]))
    return res


def _join(r1, r2, t_offset):
    """Two simulate results one after the other (the second's time shifted; its first row, the
    restart state, replaces the first's last)."""
    r2 = r2.copy()
    r2["time"] += t_offset
    out = np.concatenate([np.asarray(r1)[:-1], np.asarray(r2)])
    ev = [getattr(r, "events", None) for r in (r1, r2)]
    if ev[0] is not None and ev[1] is not None:
        e2 = ev[1].copy()
        e2["time"] += t_offset
        out = out.view(type(r1))
        out.events = np.concatenate([ev[0], e2])
    return out


def step_errors(result, gait):
    """Step-to-step periodic error: at each step change the controller saw (``result.touchdowns``),
    the largest |p - p_d| (rad) and |p' - p'_d| (rad/s) over the six coordinates, in the frame of the
    new stance foot, at the first communication point after the touchdown, against the design at
    that phase. Rows (touchdown time, position error, rate error)."""
    t = result["time"]
    ref = GaitController(gait)
    out = []
    for tt, stance in getattr(result, "touchdowns", []):
        i = int(np.searchsorted(t, tt, side="right"))
        if i >= len(t):
            break
        X = np.array([result[n][i] for n in _core.X_NAMES])
        Xd = np.array([result["d" + n][i] for n in _core.X_NAMES])
        if stance == "right":
            X, Xd = relabel(X), relabel(Xd)
        pd, dpd, _ = ref.reference((t[i] - tt) / gait.period)
        out.append((tt, float(np.max(np.abs(X[_P] - pd))), float(np.max(np.abs(Xd[_P] - dpd)))))
    return np.array(out).reshape(-1, 3)


def tracking_errors(result, gait):
    """Largest |p - p_d(s)| (rad) of the six coordinates in the stance frame along the run, at every
    communication point, with the phase from ``result.touchdowns`` (the first step starts at t = 0)."""
    t = result["time"]
    ref = GaitController(gait)
    steps = [(0.0, "left")] + list(getattr(result, "touchdowns", []))
    err = np.full(len(t), np.nan)
    for k, (ta, stance) in enumerate(steps):
        tb = steps[k + 1][0] if k + 1 < len(steps) else np.inf
        for i in np.where((t >= ta) & (t < tb))[0]:
            X = np.array([result[n][i] for n in _core.X_NAMES])
            if stance == "right":
                X = relabel(X)
            err[i] = np.max(np.abs(X[_P] - ref.reference(min((t[i] - ta) / gait.period, ref.s_max))[0]))
    return err
