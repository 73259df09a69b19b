"""Fast evaluation of the stance-flat mode through the C core (inverse dynamics, contact rows,
corners) and the consistent impact of a landing foot."""
from __future__ import annotations

import ctypes as C

import numpy as np

from .. import core as _core
from .common import _P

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
