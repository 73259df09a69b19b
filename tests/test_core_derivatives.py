"""Exact derivatives of the core (biped7_derivatives.c, issue 8) against independent references.

References:
- Pinocchio's analytic derivatives, with the biped rebuilt from model_spec section 1 by
  test_core_pinocchio.PinBiped (q_pin = T X, T constant):
  * CK (T square): computeABADerivatives (flight) and computeConstraintDynamicsDerivatives with
    RigidConstraintModel 6D (flat: ankle frame) / 3D (heel, toe) in LOCAL_WORLD_ALIGNED, at
    velocities consistent with the contacts (where Pinocchio's 6D spatial-acceleration constraint
    and our classical one coincide, with their derivatives).
  * both knees, any velocity: the differentiated KKT system assembled from Pinocchio's analytic
    pieces only (computeRNEADerivatives for D X'' + H + Q, getFrameJacobianTimeVariation for the
    derivative of A_c along a direction, getFrameAccelerationDerivatives for the classical point
    acceleration), solved by numpy. RK's bar turns with the knee (gamma = w1 q_shin + w2 q_thigh),
    a coupling Pinocchio's derivative algorithms cannot hold as a joint (mimic joints are refused),
    but q_pin = T X is linear, so the chain rule through T is exact. This reference is first checked
    against computeConstraintDynamicsDerivatives for CK.
- Central finite differences of b7_forward_dynamics (relative 1e-6), the exact linear response in
  Gamma, Pinocchio's frame Jacobians for the points.
"""
import numpy as np
import pytest

import pinocchio as pin  # noqa: E402  (a test dependency: its absence must fail, not skip)

from biped7.core import Core, NX, NU
from test_core_pinocchio import PinBiped, random_params, random_state

KINDS = ("none", "flat", "heel", "toe")
MODES = [(a, b) for a in KINDS for b in KINDS]
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
WORLD = pin.ReferenceFrame.WORLD
TOL_PIN = 1e-9


def rel(got, ref):
    ref = np.asarray(ref)
    scale = np.max(np.abs(ref))
    return np.max(np.abs(np.asarray(got) - ref)) / (scale if scale > 0 else 1.0)


def perp(u):
    """z x u in the plane"""
    return np.array([-u[1], u[0]])


def perp_rows(U):
    """z x (column of U), for a 2 x n matrix"""
    return np.vstack([-U[1], U[0]])


def contact_frame(kind, side):
    return f"{'ankle' if kind == 'flat' else kind}_{side}"


def rows_of(kind):
    return (0, 1, 5) if kind == "flat" else (0, 1)    # pin x, y (our x, z), angular z


class PinRef:
    """Reference Jacobians of X''(X, Xd, Gamma) and F from Pinocchio's analytic derivatives."""

    def __init__(self, core, pm):
        self.core, self.pm, self.m, self.d, self.T = core, pm, pm.model, pm.model.createData(), pm.T
        self.B = core.input_matrix()

    def _rows(self, mode, q, v, a):
        """A (n x 9), e = classical accelerations at a, dA/dX columns, de/dX, de/dXd (X-coordinates)."""
        m, d, T = self.m, self.d, self.T
        pin.computeForwardKinematicsDerivatives(m, d, q, v, a)
        pin.updateFramePlacements(m, d)
        A, E, Eq, Ev, fids = [], [], [], [], []
        for side, kind in zip(("left", "right"), mode):
            if kind == "none":
                continue
            fid = self.pm.frames[contact_frame(kind, side)]
            # WORLD spatial quantities (the same for every point of the body), then the point
            # p: v_p = v_o + w x p, classical a_p = a_o + alpha x p + w x v_p, differentiated with
            # dp/dq = the point's translation Jacobian
            v_dq, a_dq, a_dv, a_da = pin.getFrameAccelerationDerivatives(m, d, fid, WORLD)
            vel = pin.getFrameVelocity(m, d, fid, WORLD)
            acc = pin.getFrameAcceleration(m, d, fid, WORLD)
            P = d.oMf[fid].translation[:2]
            Jp = pin.getFrameJacobian(m, d, fid, LWA)[:2]
            w, alpha = vel.angular[2], acc.angular[2]
            vp = vel.linear[:2] + w * perp(P)
            cls = acc.linear[:2] + alpha * perp(P) + w * perp(vp)
            dvp_dq = v_dq[:2] + np.outer(perp(P), v_dq[5]) + w * perp_rows(Jp)
            dcls_dq = (a_dq[:2] + np.outer(perp(P), a_dq[5]) + alpha * perp_rows(Jp)
                       + np.outer(perp(vp), v_dq[5]) + w * perp_rows(dvp_dq))
            dvp_dv = a_da[:2] + np.outer(perp(P), a_da[5])
            dcls_dv = a_dv[:2] + np.outer(perp(P), a_dv[5]) + np.outer(perp(vp), a_da[5]) + w * perp_rows(dvp_dv)
            J = pin.getFrameJacobian(m, d, fid, LWA)
            for r in rows_of(kind):
                A.append(J[r] @ T)
                if r < 2:
                    E.append(cls[r]); Eq.append(dcls_dq[r] @ T); Ev.append(dcls_dv[r] @ T)
                else:
                    E.append(alpha); Eq.append(a_dq[5] @ T); Ev.append(a_dv[5] @ T)
                fids.append((fid, r))
        return np.array(A).reshape(-1, NX), np.array(E), np.array(Eq).reshape(-1, NX), np.array(Ev).reshape(-1, NX), fids

    def _dA_T_F(self, q, fids, lam):
        """Columns j: (d A / d X_j)^T F, from the Jacobian's time variation along T e_j."""
        m, d, T = self.m, self.d, self.T
        out = np.zeros((NX, NX))
        for j in range(NX):
            pin.computeJointJacobiansTimeVariation(m, d, q, T[:, j])
            pin.updateFramePlacements(m, d)
            dA = np.array([pin.getFrameJacobianTimeVariation(m, d, fid, LWA)[r] @ T for fid, r in fids])
            out[:, j] = dA.reshape(-1, NX).T @ lam
        return out

    def jacobians(self, X, Xd, G, mode):
        core, m, d, T = self.core, self.m, self.d, self.T
        Xdd, F, info = core.forward_dynamics(X, Xd, G, *mode)
        q, v, a = T @ X, T @ Xd, T @ Xdd
        pin.computeRNEADerivatives(m, d, q, v, a)
        Kq, Kv = T.T @ d.dtau_dq @ T, T.T @ d.dtau_dv @ T
        M = pin.crba(m, d, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        D = T.T @ M @ T
        A, E, Eq, Ev, fids = self._rows(mode, q, v, a)
        n = A.shape[0]
        lam = np.array([F[i] for i in range(3) if mode[0] != "none" and i < (3 if mode[0] == "flat" else 2)]
                       + [F[3 + i] for i in range(3) if mode[1] != "none" and i < (3 if mode[1] == "flat" else 2)])
        # the contact rows must be the core's own (sanity of the reference's frame mapping)
        assert np.allclose(E, A @ Xdd + np.concatenate(
            [core.contact_rows(s, k, X, Xd)[1] for s, k in zip(("left", "right"), mode) if k != "none"] or [[]]),
            atol=1e-9 * (1 + np.max(np.abs(E), initial=0)))
        Rq = Kq - (self._dA_T_F(q, fids, lam) if n else 0)
        K = np.block([[D, -A.T], [A, np.zeros((n, n))]])
        rhs_X = -np.vstack([Rq, Eq])
        rhs_Xd = -np.vstack([Kv, Ev])
        rhs_G = np.vstack([self.B, np.zeros((n, NU))])
        sol = [np.linalg.solve(K, r) for r in (rhs_X, rhs_Xd, rhs_G)]

        def unstack(L):
            out, k = np.zeros((6, L.shape[1])), 0
            for f, kind in enumerate(mode):
                for i in range({"none": 0, "flat": 3}.get(kind, 2)):
                    out[3 * f + i] = L[k]
                    k += 1
            return out
        return {"Xdd_X": sol[0][:NX], "Xdd_Xd": sol[1][:NX], "Xdd_Gamma": sol[2][:NX],
                "F_X": unstack(sol[0][NX:]), "F_Xd": unstack(sol[1][NX:]), "F_Gamma": unstack(sol[2][NX:])}


def consistent(core, X, Xd, mode):
    """Xd projected onto the velocities the contacts allow (A Xd = 0)."""
    rows = [core.contact_rows(s, k, X)[0] for s, k in zip(("left", "right"), mode) if k != "none"]
    if not rows:
        return Xd
    A = np.vstack(rows)
    N = np.linalg.svd(A)[2][A.shape[0]:].T
    return N @ (N.T @ Xd)


@pytest.fixture(scope="module", params=["CK", "RK"])
def cases(request):
    knee = request.param
    rng = np.random.default_rng(88 + (knee == "RK"))
    out = []
    for _ in range(3):
        p = random_params(rng)
        core, pm = Core(knee, p), PinBiped(knee, p)
        for _ in range(2):
            X, Xd = random_state(rng)
            out.append((core, pm, X, Xd, rng.uniform(-20, 20, NU)))
    return knee, out


def test_ck_aba_derivatives_flight():
    """CK flight against pinocchio.computeABADerivatives (T square: X'' = T^-1 ddq)."""
    rng = np.random.default_rng(7)
    worst = 0
    for _ in range(4):
        p = random_params(rng)
        core, pm = Core("CK", p), PinBiped("CK", p)
        T, Ti, B = pm.T, np.linalg.inv(pm.T), core.input_matrix()
        X, Xd = random_state(rng)
        G = rng.uniform(-20, 20, NU)
        pin.computeABADerivatives(pm.model, pm.data, T @ X, T @ Xd, Ti.T @ B @ G)
        J = core.forward_dynamics_jac(X, Xd, G)
        worst = max(worst, rel(J["Xdd_X"], Ti @ pm.data.ddq_dq @ T), rel(J["Xdd_Xd"], Ti @ pm.data.ddq_dv @ T),
                    rel(J["Xdd_Gamma"], Ti @ pm.data.Minv @ Ti.T @ B))
    assert worst <= TOL_PIN, worst


def test_ck_constraint_dynamics_derivatives_every_mode():
    """CK, every contact mode, against computeConstraintDynamicsDerivatives (6D flat, 3D heel/toe),
    at contact-consistent velocities; also validates PinRef for the RK test."""
    rng = np.random.default_rng(8)
    p = random_params(rng)
    core, pm = Core("CK", p), PinBiped("CK", p)
    ref = PinRef(core, pm)
    m, d, T = pm.model, pm.data, pm.T
    Ti, B = np.linalg.inv(T), core.input_matrix()
    worst = {"core": 0, "pinref": 0}
    for mode in MODES[1:]:
        X, Xd = random_state(rng)
        Xd = consistent(core, X, Xd, mode)
        G = rng.uniform(-20, 20, NU)
        cms, cds = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
        for side, kind in zip(("left", "right"), mode):
            if kind == "none":
                continue
            fr = m.frames[pm.frames[contact_frame(kind, side)]]
            ct = pin.ContactType.CONTACT_6D if kind == "flat" else pin.ContactType.CONTACT_3D
            cms.append(pin.RigidConstraintModel(ct, m, fr.parentJoint, fr.placement, LWA))
            cds.append(cms[-1].createData())
        pin.initConstraintDynamics(m, d, cms, cds)
        prox = pin.ProximalSettings(1e-14, 1e-12, 100)
        pin.constraintDynamics(m, d, T @ X, T @ Xd, Ti.T @ B @ G, cms, cds, prox)
        ddq_dq, ddq_dv, ddq_dtau, dl_dq, dl_dv, dl_dtau = pin.computeConstraintDynamicsDerivatives(m, d, cms, cds, prox)
        sel, k = [], 0      # pin lambda rows -> F rows
        for side, kind in zip(("left", "right"), mode):
            if kind == "none":
                continue
            f0 = 0 if side == "left" else 3
            for our, pr in zip(range(3), rows_of(kind)):
                sel.append((f0 + our, k + pr))
            k += 6 if kind == "flat" else 3

        def F_of(Lq):
            out = np.zeros((6, Lq.shape[1]))
            for our, pr in sel:
                out[our] = Lq[pr]
            return out
        pinJ = {"Xdd_X": Ti @ ddq_dq @ T, "Xdd_Xd": Ti @ ddq_dv @ T, "Xdd_Gamma": Ti @ ddq_dtau @ Ti.T @ B,
                "F_X": F_of(dl_dq @ T), "F_Xd": F_of(dl_dv @ T), "F_Gamma": F_of(dl_dtau @ Ti.T @ B)}
        J, R = core.forward_dynamics_jac(X, Xd, G, *mode), ref.jacobians(X, Xd, G, mode)
        for key, val in pinJ.items():
            worst["core"] = max(worst["core"], rel(J[key], val))
            worst["pinref"] = max(worst["pinref"], rel(R[key], val))
    print(worst)
    assert max(worst.values()) <= TOL_PIN, worst


def test_every_mode_against_pinocchio_pieces(cases):
    """Both knees, all 16 modes, any velocity: core Jacobians = PinRef (Pinocchio's analytic pieces)."""
    knee, states = cases
    worst = {}
    for i, mode in enumerate(MODES):
        core, pm, X, Xd, G = states[i % len(states)]
        J, R = core.forward_dynamics_jac(X, Xd, G, *mode), PinRef(core, pm).jacobians(X, Xd, G, mode)
        for key in J:
            if mode == ("none", "none") and key.startswith("F"):
                assert np.all(J[key] == 0)
                continue
            worst[key] = max(worst.get(key, 0), rel(J[key], R[key]))
    print(knee, worst)
    assert max(worst.values()) <= TOL_PIN, worst


def fd_jac(core, X, Xd, G, mode, h=1e-6):
    """Central differences of forward_dynamics, scaled steps."""
    out = {}
    for name, base, n in (("X", X, NX), ("Xd", Xd, NX), ("Gamma", G, NU)):
        cx, cf = np.zeros((NX, n)), np.zeros((6, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = h * max(1.0, abs(base[j]))
            args = {"X": X, "Xd": Xd, "Gamma": G}
            args_p, args_m = dict(args), dict(args)
            args_p[name], args_m[name] = base + e, base - e
            xp, fp, _ = core.forward_dynamics(args_p["X"], args_p["Xd"], args_p["Gamma"], *mode)
            xm, fm, _ = core.forward_dynamics(args_m["X"], args_m["Xd"], args_m["Gamma"], *mode)
            cx[:, j], cf[:, j] = (xp - xm) / (2 * e[j]), (fp - fm) / (2 * e[j])
        out["Xdd_" + name], out["F_" + name] = cx, cf
    return out


def test_against_finite_differences(cases):
    knee, states = cases
    worst = 0
    for i, mode in enumerate(MODES):
        core, pm, X, Xd, G = states[i % len(states)]
        J, FD = core.forward_dynamics_jac(X, Xd, G, *mode), fd_jac(core, X, Xd, G, mode)
        for key in J:
            # the Gamma columns are compared exactly below; F of a free mode is zero
            worst = max(worst, rel(J[key], FD[key]) if np.any(FD[key]) else np.max(np.abs(J[key])))
    assert worst <= 1e-6, worst


def test_gamma_columns_are_the_exact_linear_response(cases):
    """X'' and F are affine in Gamma: a central difference with unit steps has no truncation error."""
    knee, states = cases
    worst = 0
    for i, mode in enumerate(MODES):
        core, pm, X, Xd, G = states[i % len(states)]
        J = core.forward_dynamics_jac(X, Xd, G, *mode)
        for j in range(NU):
            e = np.zeros(NU)
            e[j] = 1.0
            xp, fp, _ = core.forward_dynamics(X, Xd, G + e, *mode)
            xm, fm, _ = core.forward_dynamics(X, Xd, G - e, *mode)
            worst = max(worst, rel(J["Xdd_Gamma"][:, j], (xp - xm) / 2))
            if mode != ("none", "none"):
                worst = max(worst, rel(J["F_Gamma"][:, j], (fp - fm) / 2))
    assert worst <= 1e-11, worst


def test_jacobians_equal_directional_derivatives(cases):
    """Column by column, and along random directions (linearity of the stencil's scaled steps)."""
    knee, states = cases
    rng = np.random.default_rng(3)
    worst = 0
    for i, mode in enumerate(MODES):
        core, pm, X, Xd, G = states[i % len(states)]
        J = core.forward_dynamics_jac(X, Xd, G, *mode)
        # relative to the whole matrix: some columns are zero in exact arithmetic (the angle of a
        # flat foot, held by its contact, does not change the accelerations)
        sx, sxd = np.max(np.abs(J["Xdd_X"])), np.max(np.abs(J["Xdd_Xd"]))
        for j in range(NX):
            e = np.zeros(NX)
            e[j] = 1.0
            dx, df = core.forward_dynamics_dir(X, Xd, G, *mode, e, np.zeros(NX), np.zeros(NU))
            worst = max(worst, np.max(np.abs(dx - J["Xdd_X"][:, j])) / sx)
            dx, df = core.forward_dynamics_dir(X, Xd, G, *mode, np.zeros(NX), e, np.zeros(NU))
            worst = max(worst, np.max(np.abs(dx - J["Xdd_Xd"][:, j])) / sxd)
        dX, dXd, dG = rng.normal(size=NX) * 10, rng.normal(size=NX) * 0.1, rng.normal(size=NU)
        dx, df = core.forward_dynamics_dir(X, Xd, G, *mode, dX, dXd, dG)
        worst = max(worst, rel(dx, J["Xdd_X"] @ dX + J["Xdd_Xd"] @ dXd + J["Xdd_Gamma"] @ dG))
        if mode != ("none", "none"):
            worst = max(worst, rel(df, J["F_X"] @ dX + J["F_Xd"] @ dXd + J["F_Gamma"] @ dG))
    assert worst <= 1e-12, worst


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_term_functions_are_low_degree_polynomials(knee):
    """The exactness claim: stencils of 4, 6 and 8 points agree to round-off (the terms are
    polynomials of degree <= 4 along the chain-rule line); 2 points do not (H has degree 4), and D, Q
    (degree 2) are already exact with 2 points."""
    rng = np.random.default_rng(11)
    core = Core(knee, random_params(rng))
    for _ in range(5):
        X, Xd = random_state(rng)
        dX, dXd = rng.normal(size=NX), rng.normal(size=NX)
        r = {n: core.dynamics_terms_dir(X, Xd, dX, dXd, n) for n in (2, 4, 6, 8)}
        for n in (4, 8):
            for a, b in zip(r[n], r[6]):
                assert rel(a, b) <= 1e-13
        assert rel(r[2][1], r[6][1]) > 1e-6          # H: degree 4
        assert rel(r[2][0], r[6][0]) <= 1e-13 and rel(r[2][2], r[6][2]) <= 1e-13
        # lines moving X alone or X' alone: degree <= 2 (what the Jacobians' 4-point columns rely on)
        for a, b in ((dX, 0 * dXd), (0 * dX, dXd)):
            for u, v in zip(core.dynamics_terms_dir(X, Xd, a, b, 2), core.dynamics_terms_dir(X, Xd, a, b, 8)):
                assert rel(u, v) <= 1e-13


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_terms_and_rows_against_pinocchio_and_differences(knee):
    """dD, dH + dQ against Pinocchio (dD X'' + dH + dQ = T^T drnea/dq T dX at X''; dH/dXd = T^T drnea/dv T);
    contact rows against central differences and dc = A dX."""
    rng = np.random.default_rng(12)
    p = random_params(rng)
    core, pm = Core(knee, p), PinBiped(knee, p)
    T = pm.T
    for _ in range(3):
        X, Xd = random_state(rng)
        a = rng.normal(size=NX)
        pin.computeRNEADerivatives(pm.model, pm.data, T @ X, T @ Xd, T @ a)
        dX, dXd = rng.normal(size=NX), rng.normal(size=NX)
        dD, dH, dQ = core.dynamics_terms_dir(X, Xd, dX, dXd)
        ref = T.T @ pm.data.dtau_dq @ T @ dX + T.T @ pm.data.dtau_dv @ T @ dXd
        assert rel(dD @ a + dH + dQ, ref) <= TOL_PIN
        for side in ("left", "right"):
            for kind in ("flat", "heel", "toe"):
                dA, dad, dc = core.contact_rows_dir(side, kind, X, Xd, dX, dXd)
                A, _, _ = core.contact_rows(side, kind, X, Xd)
                assert rel(dc, A @ dX) <= 1e-13
                h = 1e-6
                P = core.contact_rows(side, kind, X + h * dX, Xd + h * dXd)
                Mn = core.contact_rows(side, kind, X - h * dX, Xd - h * dXd)
                assert rel(dA, (P[0] - Mn[0]) / (2 * h)) <= 1e-6
                assert rel(dad, (P[1] - Mn[1]) / (2 * h)) <= 1e-6


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_kinematics_against_pinocchio(knee):
    """Every point's derivative = Pinocchio's frame Jacobian times dX; CoM, Ekin, Epot, vcom, th, dth
    against Pinocchio / differences."""
    rng = np.random.default_rng(13)
    p = random_params(rng)
    core, pm = Core(knee, p), PinBiped(knee, p)
    B = core.input_matrix()
    for _ in range(3):
        X, Xd = random_state(rng)
        dX, dXd = rng.normal(size=NX), rng.normal(size=NX)
        dk = core.kinematics_dir(X, Xd, dX, dXd)
        pts, _, _, _ = pm.points(X, Xd)
        for f, side in enumerate(("left", "right")):
            for name in ("knee", "ankle", "heel", "toe", "com_foot", "com_shin", "com_thigh"):
                assert rel(dk[name][f], pts[f"{name}_{side}"][1] @ dX) <= 1e-12, (name, side)
        assert rel(dk["com_trunk"], pts["com_trunk"][1] @ dX) <= 1e-12
        assert rel(dk["hip"], pts["hip"][1] @ dX) <= 1e-12
        pin.jacobianCenterOfMass(pm.model, pm.data, pm.T @ X)
        assert rel(dk["com"], pm.data.Jcom[:2] @ pm.T @ dX) <= 1e-12
        assert rel(dk["th"], B.T @ dX) <= 1e-15 and rel(dk["dth"], B.T @ dXd) <= 1e-15
        h = 1e-6
        kp, km = core.kinematics(X + h * dX, Xd + h * dXd), core.kinematics(X - h * dX, Xd - h * dXd)
        for name in ("vcom", "Ekin", "Epot", "com_foot", "com_shin", "knee"):
            assert rel(dk[name], (np.asarray(kp[name]) - km[name]) / (2 * h)) <= 1e-6, name


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_redundant_double_support(knee):
    """Both feet flat under straight vertical legs (rank 5 of 6): dX'' is unique and matches central
    differences along directions that keep the rows dependent (legs stay vertical); A^T dF is the
    right generalised force of the differentiated KKT system."""
    rng = np.random.default_rng(14)
    core = Core(knee)
    p = core.params
    X = np.zeros(NX)
    X[8] = p["hp"] + p["l1"] + p["l2"]
    Xd = np.zeros(NX)
    Xd[[0, 5, 6, 7, 8]] = rng.normal(size=5) * 0.3
    G = rng.uniform(-5, 5, NU)
    assert core.forward_dynamics(X, Xd, G, "flat", "flat")[2]["redundant"]
    for _ in range(3):
        dX = np.zeros(NX)
        dX[[0, 5, 6, 7, 8]] = rng.normal(size=5)
        dXd, dG = rng.normal(size=NX), rng.normal(size=NU)
        dx, dF = core.forward_dynamics_dir(X, Xd, G, "flat", "flat", dX, dXd, dG)
        h = 1e-6
        xp = core.forward_dynamics(X + h * dX, Xd + h * dXd, G + h * dG, "flat", "flat")
        xm = core.forward_dynamics(X - h * dX, Xd - h * dXd, G - h * dG, "flat", "flat")
        assert xp[2]["redundant"] and xm[2]["redundant"]
        assert rel(dx, (xp[0] - xm[0]) / (2 * h)) <= 1e-6
        # D dX'' - A^T dF = B dG - (dD X'' + dH + dQ - dA^T F): checked with the core's own pieces
        Xdd, F, _ = core.forward_dynamics(X, Xd, G, "flat", "flat")
        D, _, _ = core.dynamics_terms(X, Xd)
        dD, dH, dQ = core.dynamics_terms_dir(X, Xd, dX, dXd)
        A = np.vstack([core.contact_rows(s, "flat", X, Xd)[0] for s in ("left", "right")])
        dA = np.vstack([core.contact_rows_dir(s, "flat", X, Xd, dX, dXd)[0] for s in ("left", "right")])
        lhs = D @ dx - A.T @ dF
        rhs = core.input_matrix() @ dG - (dD @ Xdd + dH + dQ - dA.T @ F)
        assert rel(lhs, rhs) <= 1e-10


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_outputs_against_differences(knee):
    """xCoP, the event indicators (corner heights, corner normal forces), constraint_error and the rest
    of the outputs against central differences of the core's own output functions, every mode."""
    rng = np.random.default_rng(15)
    core = Core(knee, random_params(rng))
    worst = 0
    for mode in MODES:
        X, Xd = random_state(rng)
        X[[0, 5]] *= 0.3                # feet near flat, so that the centre of pressure is defined
        G = rng.uniform(-20, 20, NU)
        anchors = tuple(rng.uniform(-0.5, 0.5, 2))
        dX, dXd, dG = rng.normal(size=NX), rng.normal(size=NX), rng.normal(size=NU)
        d = core.outputs_dir(X, Xd, G, *mode, anchors, dX, dXd, dG)
        h = 1e-6

        def outs(s):
            Xs, Xds, Gs = X + s * h * dX, Xd + s * h * dXd, G + s * h * dG
            xdd, F, _ = core.forward_dynamics(Xs, Xds, Gs, *mode)
            cop = [core.center_of_pressure(Xs, f, mode[f], F[3 * f:3 * f + 3]) for f in range(2)]
            return {"Xdd": xdd, "F": F, "xCoP": np.array([c[0] for c in cop]),
                    "indicators": core.event_indicators(Xs, Xds, Gs, *mode),
                    "constraint_error": core.constraint_error(Xs, *mode, anchors),
                    "Ekin": core.kinematics(Xs, Xds)["Ekin"]}
        p_, m_ = outs(1), outs(-1)
        for key in p_:
            fd = (np.asarray(p_[key]) - m_[key]) / (2 * h)
            worst = max(worst, rel(d[key], fd) if np.any(fd) else np.max(np.abs(d[key])))
    assert worst <= 1e-6, worst


def test_bad_input_is_named():
    core = Core("RK")
    X, Xd = core.default_state()
    z9, z6 = np.zeros(NX), np.zeros(NU)
    bad = z9.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"direction dX\[q3\] = nan"):
        core.forward_dynamics_dir(X, Xd, z6, "flat", "flat", bad, z9, z6)
    with pytest.raises(ValueError, match=r"direction dXd\[q3\] = nan"):
        core.forward_dynamics_dir(X, Xd, z6, "flat", "flat", z9, bad, z6)
    with pytest.raises(ValueError, match=r"direction dGamma\[Gamma2\] = inf"):
        core.forward_dynamics_dir(X, Xd, z6, "flat", "flat", z9, z9, np.array([0, np.inf, 0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="contact_left = 7"):
        core.forward_dynamics_jac(X, Xd, z6, 7, "flat")
    with pytest.raises(ValueError, match="Gamma3 = nan"):
        core.forward_dynamics_jac(X, Xd, np.array([0, 0, np.nan, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="npoints = 3"):
        core.dynamics_terms_dir(X, Xd, z9, z9, 3)
    with pytest.raises(ValueError, match=r"direction dX\[zH\] = -inf"):
        core.outputs_dir(X, Xd, z6, "flat", "flat", (0.0, 0.1), np.where(np.arange(NX) == 8, -np.inf, 0.0), z9, z6)
    with pytest.raises(ValueError, match=r"dq4 = nan"):
        core.kinematics_dir(X, np.where(np.arange(NX) == 4, np.nan, 0.0), z9, z9)
