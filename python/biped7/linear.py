"""Statics, linearisation and LQR about a pose at rest, from the FMU alone.

The derivatives are the FMU's exact directional derivatives (fmi2GetDirectionalDerivative) at its
state right after initialisation (t = 0), on one cached FMU instance; ``method='fd'`` takes central
differences of its outputs instead. The minimal coordinates come from the contact Jacobian A_c, the
directional derivatives of the FMU's point outputs (:func:`contact_jacobian`), and the LQR's velocity
weight from the inertia matrix D, the second derivative of the FMU's kinetic energy
(:func:`mass_matrix`). The C core's library is needed only with an FMU built without derivatives.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _check
from ._lazy import LazyModule

control = LazyModule("control")   # python-control and scipy.linalg: imported at their first use
scipy = LazyModule("scipy")       # (import biped7 stays light)
from .fmu import (INPUT_NAMES, TH_NAMES, X_NAMES, XD_NAMES, XDD_NAMES, load, probe_instance)

OUTPUT_NAMES = TH_NAMES + ("xCoM", "zCoM")
#: finite-difference steps: positions (rad or m, per unit column of N), velocities, torques (N.m)
H_POS, H_VEL, H_GAMMA = 1e-5, 1e-4, 1.0
#: dependent coordinates are picked in this order by basis='coordinates' (the floating base first)
DEPENDENT_ORDER = ("xH", "zH", "q0", "q5", "q1", "q4", "q2", "q3", "q6")


def mode_name(knee, contact_left, contact_right):
    return f"knee={knee}, contact_left={contact_left}, contact_right={contact_right}"


class _Prober:
    """Outputs of the FMU at t = 0 for given (X, X', Gamma), on the cached probe instance."""

    READ = X_NAMES + XD_NAMES + XDD_NAMES + OUTPUT_NAMES

    def __init__(self, fmu, knee, contact_left, contact_right, params):
        self.info = load(fmu)
        self.knee = _check.knee(knee)
        self.left = _check.contact(contact_left, "contact_left")
        self.right = _check.contact(contact_right, "contact_right")
        self.params = _check.params(params, self.info)
        self.inst = probe_instance(self.info)
        self.count = 0

    def run(self, start, gamma):
        """dict of the READ outputs after initialising at ``start`` (dict) with torques ``gamma``."""
        self.inst.initialize(knee=self.knee, contact_left=self.left, contact_right=self.right,
                             start=start, params=self.params, inputs=gamma)
        self.count += 1
        return dict(zip(self.READ, self.inst.get_real(self.READ)))

    def at(self, X, Xd, gamma):
        """(X'' (9), the READ outputs) at X (9), X' (9), Gamma (6)."""
        start = dict(zip(X_NAMES, X))
        start.update(zip(XD_NAMES, Xd))
        y = self.run(start, gamma)
        return np.array([y[n] for n in XDD_NAMES]), y

    def operating_point(self, start):
        """The state (X, X') the FMU starts from at ``start`` (projected onto the contacts)."""
        y = self.run(start, np.zeros(6))
        return np.array([y[n] for n in X_NAMES]), np.array([y[n] for n in XD_NAMES])


def _prepare(start, fmu, knee, contact_left, contact_right, params, what):
    prober = _Prober(fmu, knee, contact_left, contact_right, params)
    start = _check.start(start, prober.info)
    _check.at_rest(start, what)
    X0, Xd0 = prober.operating_point(start)
    return prober, X0


def equilibrium_torques(start, *, knee, contact_left, contact_right, params=None, fmu=None):
    """Torques that hold a pose at rest, by least squares on the FMU's accelerations.

    At rest (X' = 0) the accelerations are affine in the torques, X''(Gamma) = a0 + G Gamma. Seven
    probes of the FMU (Gamma = 0 and the six unit torques, outputs ddq0..ddzH at t = 0) give a0 and
    G; Gamma minimises |X''(Gamma)|^2 (Euclidean, in rad/s2 and m/s2), and of those minimisers
    (double support: the torques are not unique) the one of least Euclidean norm.

    Parameters
    ----------
    start : dict
        The pose (state start values by name, velocities zero); projected onto the contacts by the FMU.
    knee, contact_left, contact_right, params, fmu
        As in :func:`biped7.simulate`.

    Returns
    -------
    Gamma : ndarray (6,)
        Torques Gamma1..Gamma6 (N.m).
    residual : ndarray (9,)
        The accelerations X'' (rad/s2, m/s2) the FMU returns at those torques (an eighth probe):
        zero where the pose can be held, non-zero where it cannot (e.g. on a toe with the CoM off
        the toe).
    """
    prober, X0 = _prepare(start, fmu, knee, contact_left, contact_right, params, "equilibrium_torques")
    zero = np.zeros(9)
    a0, _ = prober.at(X0, zero, np.zeros(6))
    G = np.empty((9, 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = 1.0
        G[:, i] = prober.at(X0, zero, e)[0] - a0
    gamma, *_ = np.linalg.lstsq(G, -a0, rcond=1e-9)
    residual, _ = prober.at(X0, zero, gamma)
    return gamma, residual


#: the FMU outputs whose derivatives are the rows of each contact (flat: ankle x, ankle z, and the foot
#: angle, which is the coordinate q0 / q5 itself; heel/toe: that corner's x, z)
_CONTACT_POINTS = {("left", "flat"): ("xAnkleL", "zAnkleL"), ("left", "heel"): ("xHeelL", "zHeelL"),
                   ("left", "toe"): ("xToeL", "zToeL"), ("right", "flat"): ("xAnkleR", "zAnkleR"),
                   ("right", "heel"): ("xHeelR", "zHeelR"), ("right", "toe"): ("xToeR", "zToeR")}


def _fmu_has_derivatives(info):
    cs = info.model_description.coSimulation
    return bool(cs is not None and cs.providesDirectionalDerivative and "xAnkleL" in info.variables)


def contact_jacobian(X, *, knee, contact_left, contact_right, params=None, fmu=None):
    """The stacked contact Jacobian A_c (rows x 9; left foot's rows, then the right's) at X (9, rad/m):
    flat: ankle x, ankle z, foot angle; heel/toe: point x, z (rows in m/rad and rad/rad).

    From the FMU: the exact directional derivatives (fmi2GetDirectionalDerivative) of its point
    outputs (xAnkleL, zHeelR, ...) with respect to the coordinates q0..zH, at X in flight (the points
    do not depend on the contacts). An FMU without derivatives (built before issue 8) falls back
    on the C core's rows."""
    left = _check.contact(contact_left, "contact_left")
    right = _check.contact(contact_right, "contact_right")
    X = np.asarray(X, dtype=float)
    info = load(fmu)
    if not _fmu_has_derivatives(info):
        from .core import PARAM_NAMES, Core
        core = Core(knee, {k: v for k, v in (params or {}).items() if k in PARAM_NAMES})
        rows = [core.contact_rows(f, k, X)[0] for f, k in (("left", left), ("right", right))]
        return np.vstack(rows) if any(r.size for r in rows) else np.zeros((0, 9))
    names = [n for f, k in (("left", left), ("right", right)) if k != "none" for n in _CONTACT_POINTS[f, k]]
    rows = []
    if names:
        inst = probe_instance(info)
        inst.initialize(knee=_check.knee(knee), contact_left="none", contact_right="none",
                        start=dict(zip(X_NAMES, X.tolist())), params=_check.params(params, info), inputs=np.zeros(6))
        unknown = [info.vr(n) for n in names]
        known = [info.vr(n) for n in X_NAMES]
        J = np.array([inst.fmu.getDirectionalDerivative(unknown, known, list(e)) for e in np.eye(9)]).T
        J = dict(zip(names, J))
    for f, k, i_foot in (("left", left, 0), ("right", right, 5)):
        if k == "none":
            continue
        px, pz = _CONTACT_POINTS[f, k]
        rows += [J[px], J[pz]]
        if k == "flat":
            rows.append(np.eye(9)[i_foot])
    return np.vstack(rows) if rows else np.zeros((0, 9))


def mass_matrix(X, *, knee, params=None, fmu=None):
    """D(X) (9 x 9, kg, kg.m, kg.m2): the inertia matrix, from the FMU's kinetic energy: Ekin =
    X'^T D X' / 2 is exactly quadratic in X', so its exact directional derivative along e_i at
    X' = e_j is D_ij (the FMU initialised in flight at (X, e_j), which it keeps as is)."""
    info = load(fmu)
    X = np.asarray(X, dtype=float)
    if not _fmu_has_derivatives(info):
        from .core import PARAM_NAMES, Core
        return Core(knee, {k: v for k, v in (params or {}).items() if k in PARAM_NAMES}).dynamics_terms(X)[0]
    inst = probe_instance(info)
    unknown = [info.vr("Ekin")]
    known = [info.vr(n) for n in XD_NAMES]
    D = np.empty((9, 9))
    p = _check.params(params, info)
    for j in range(9):
        start = dict(zip(X_NAMES, X.tolist()))
        start.update(zip(XD_NAMES, np.eye(9)[j].tolist()))
        inst.initialize(knee=_check.knee(knee), contact_left="none", contact_right="none", start=start,
                        params=p, inputs=np.zeros(6))
        D[:, j] = [inst.fmu.getDirectionalDerivative(unknown, known, list(e))[0] for e in np.eye(9)]
    return (D + D.T) / 2


def _rank(M, rtol=1e-9):
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(s > rtol * max(1.0, s[0])))


def minimal_basis(A_c, basis="svd"):
    """A basis N (9 x k, k = 9 - rank A_c) of the null space of A_c, and the state names.

    basis='svd': orthonormal (scipy.linalg.null_space), coordinates named xi1..xik.
    basis='coordinates': N has an identity block on k of the nine coordinates (the independent
    ones; the dependent ones are picked in the order xH, zH, q0, q5, q1, q4, q2, q3, q6 as long as
    they are independent columns of A_c); names xi_<coordinate>.
    basis=a sequence of k coordinate names: those are the independent ones.

    Returns (N, names) with names the k position-coordinate names.
    """
    A_c = np.atleast_2d(np.asarray(A_c, dtype=float)).reshape(-1, 9)
    r = _rank(A_c)
    k = 9 - r
    if isinstance(basis, str) and basis == "svd":
        N = np.eye(9) if A_c.shape[0] == 0 else scipy.linalg.null_space(A_c, rcond=1e-9)
        if N.shape[1] != k:
            raise ValueError(f"basis: null space of dimension {N.shape[1]}, expected {k}")
        return N, [f"xi{i + 1}" for i in range(k)]
    if isinstance(basis, str) and basis == "coordinates":
        dep = []
        for n in DEPENDENT_ORDER:
            if len(dep) == r:
                break
            j = X_NAMES.index(n)
            if _rank(A_c[:, dep + [j]]) > len(dep):
                dep.append(j)
        indep = [j for j in range(9) if j not in dep]
    else:
        if isinstance(basis, str):
            raise ValueError(f"basis = {basis!r}: must be 'svd', 'coordinates' or a list of coordinate names")
        names = list(basis)
        bad = [n for n in names if n not in X_NAMES]
        if bad or len(set(names)) != len(names):
            raise ValueError(f"basis = {basis!r}: must name distinct coordinates among {', '.join(X_NAMES)}")
        if len(names) != k:
            raise ValueError(f"basis = {basis!r}: this mode has {k} independent coordinates, got {len(names)}")
        indep = [X_NAMES.index(n) for n in names]
        dep = [j for j in range(9) if j not in indep]
        if _rank(A_c[:, dep]) < r:
            raise ValueError(f"basis = {basis!r}: the other coordinates cannot be solved from the contacts "
                             "(their columns of A_c are dependent)")
    N = np.zeros((9, k))
    N[indep, np.arange(k)] = 1.0
    if dep:
        N[dep, :] = -np.linalg.lstsq(A_c[:, dep], A_c[:, indep], rcond=1e-9)[0]
    return N, [f"xi_{X_NAMES[j]}" for j in indep]


@dataclass
class Linearization:
    """Everything :func:`linearize` computed (``sys`` is what it returns)."""
    sys: control.StateSpace
    X0: np.ndarray          # operating point (9): the FMU's initial state at start (rad, m)
    Gamma0: np.ndarray      # operating torques (6, N.m)
    N: np.ndarray           # 9 x k basis: X = X0 + N xi, X' = N eta
    Npinv: np.ndarray       # k x 9 pseudo-inverse: xi = N^+ (X - X0), eta = N^+ X'
    A_c: np.ndarray         # stacked contact Jacobian at X0
    Xdd0: np.ndarray        # accelerations at the operating point (zero at an equilibrium)
    mode: str
    probes: int = 0
    position_names: list = field(default_factory=list)


def _exact_columns(prober, X0, G0, N):
    """The FMU's exact directional derivatives (fmi2GetDirectionalDerivative, issue 8) at (X0, 0, G0):
    (dX''/dxi, d outputs/dxi, dX''/deta, dX''/dGamma), one call per column of N and per torque."""
    inst, info = prober.inst, prober.info
    prober.run(dict(zip(X_NAMES, X0)), G0)
    unknown = [info.vr(n) for n in XDD_NAMES + OUTPUT_NAMES]
    kx, kv, kg = ([info.vr(n) for n in names] for names in (X_NAMES, XD_NAMES, INPUT_NAMES))

    def cols(known, seeds):
        return np.array([inst.fmu.getDirectionalDerivative(unknown, known, list(map(float, v))) for v in seeds]).T
    Jx = cols(kx, N.T)
    Jv = cols(kv, N.T)
    Jg = cols(kg, np.eye(6))
    return Jx[:9], Jx[9:], Jv[:9], Jg[:9]


def linearization(start, Gamma, *, knee, contact_left, contact_right, params=None, dt=None, fmu=None,
                  basis="svd", method="exact"):
    """:func:`linearize` with its by-products (a :class:`Linearization`)."""
    prober, X0 = _prepare(start, fmu, knee, contact_left, contact_right, params, "linearize")
    G0 = _check.gamma(Gamma, "Gamma")
    if dt is not None:
        dt = _check.finite(dt, "dt")
        if dt < 0:
            raise ValueError(f"dt = {dt}: must be >= 0 (0 or None: continuous time)")
    A_c = contact_jacobian(X0, knee=knee, contact_left=contact_left, contact_right=contact_right,
                           params=prober.params, fmu=fmu)
    N, pnames = minimal_basis(A_c, basis)
    Npinv = np.linalg.pinv(N)
    k = N.shape[1]
    zero = np.zeros(9)
    Xdd0, y0 = prober.at(X0, zero, G0)

    if method not in ("exact", "fd"):
        raise ValueError(f"method = {method!r}: must be 'exact' or 'fd'")
    if method == "exact" and not prober.info.model_description.coSimulation.providesDirectionalDerivative:
        method = "fd"           # an FMU built before issue 8

    def central(fn, h, m):
        """Columns (d Xdd, d outputs) of central differences along m directions."""
        dX = np.empty((9, m))
        dY = np.empty((len(OUTPUT_NAMES), m))
        for j in range(m):
            ap, yp = fn(j, h)
            am, ym = fn(j, -h)
            dX[:, j] = (ap - am) / (2 * h)
            dY[:, j] = [(yp[n] - ym[n]) / (2 * h) for n in OUTPUT_NAMES]
        return dX, dY

    if method == "exact":
        Fxi, Cxi, Feta, FG = _exact_columns(prober, X0, G0, N)
    else:
        Fxi, Cxi = central(lambda j, h: prober.at(X0 + h * N[:, j] / np.linalg.norm(N[:, j]), zero, G0),
                           H_POS, k)
        Fxi *= np.linalg.norm(N, axis=0)    # per unit of xi_j, not per unit step along N_j/|N_j|
        Cxi *= np.linalg.norm(N, axis=0)
        Feta, _ = central(lambda j, h: prober.at(X0, h * N[:, j] / np.linalg.norm(N[:, j]), G0), H_VEL, k)
        Feta *= np.linalg.norm(N, axis=0)

        def gstep(i, h):
            g = G0.copy()
            g[i] += h
            return prober.at(X0, zero, g)
        FG, _ = central(gstep, H_GAMMA, 6)

    A = np.block([[np.zeros((k, k)), np.eye(k)], [Npinv @ Fxi, Npinv @ Feta]])
    B = np.vstack([np.zeros((k, 6)), Npinv @ FG])
    C = np.hstack([Cxi, np.zeros((len(OUTPUT_NAMES), k))])
    D = np.zeros((len(OUTPUT_NAMES), 6))
    if isinstance(basis, str) and basis == "svd":
        vnames = [f"eta{i + 1}" for i in range(k)]
    else:
        vnames = ["eta_" + n[3:] for n in pnames]
    mode = mode_name(knee, contact_left, contact_right)
    sys = control.ss(A, B, C, D, inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                     states=list(pnames) + vnames, name=f"biped7 {mode}")
    if dt:
        sys = control.sample_system(sys, dt, "zoh")
    return Linearization(sys=sys, X0=X0, Gamma0=G0, N=N, Npinv=Npinv, A_c=A_c, Xdd0=Xdd0, mode=mode,
                         probes=prober.count, position_names=list(pnames))


def linearize(start, Gamma, *, knee, contact_left, contact_right, params=None, dt=None, fmu=None,
              basis="svd", method="exact"):
    """The model linearised at a pose at rest, in minimal coordinates of the active contacts.

    Method. The operating point X0 is the state the FMU starts from at ``start`` (projected onto the
    contacts); it must be at rest (ValueError naming the first non-zero start velocity). A_c is the
    stacked contact Jacobian at X0 (C core, :func:`contact_jacobian`); N (9 x k, k = 9 - rank A_c)
    is a basis of its null space (``basis``, see :func:`minimal_basis`), so no constrained or
    redundant direction is left: single flat support k = 6 (12 states), double flat 3 (6), single
    heel or toe 7 (14), flight 9 (18), heel + toe 5 (10). The minimal state is s = (xi, eta) with
    X = X0 + N xi (the FMU's initialisation projects it onto the contacts: a second-order change)
    and X' = N eta (projected onto the contacts by the FMU as well). Central differences of the
    FMU's accelerations ddq0..ddzH at t = 0 (steps 1e-5 in xi, 1e-4 in eta per unit column of N,
    1 N.m in Gamma), mapped back with the pseudo-inverse N^+, give

        A = [[0, I], [N^+ dX''/dxi, N^+ dX''/deta]],   B = [[0], [N^+ dX''/dGamma]],

    and central differences of the FMU's outputs th1..th6, xCoM, zCoM give C (D = 0). It costs
    4 k + 14 probes (reset + initialisation each) of one cached FMU instance.

    method='exact' (the default): the same derivatives, exact to round-off, from the FMU's
    fmi2GetDirectionalDerivative at X0 along the columns of N (positions, then velocities) and the
    unit torques: one initialisation and 2 k + 6 calls. At X0 (on the contacts, at rest) along N the
    derivative of the projected and of the unprojected dynamics agree (the projection is second
    order), so both methods linearise the same system; 'fd' is the central-difference version.

    Parameters
    ----------
    start : dict
        The pose (state start values by name; velocities zero).
    Gamma : array (6,)
        Operating torques (N.m), e.g. from :func:`equilibrium_torques`.
    knee, contact_left, contact_right, params, fmu
        As in :func:`biped7.simulate`.
    dt : float, optional
        None or 0: continuous time; else the zero-order-hold discretisation with period dt (s),
        ``control.sample_system(sys, dt, 'zoh')``, which is what :func:`simulate` does to inputs.
    basis : 'svd', 'coordinates' or a list of coordinate names
        The minimal coordinates (:func:`minimal_basis`). The eigenvalues at an equilibrium do not
        depend on it.

    Returns
    -------
    control.StateSpace
        Inputs Gamma1..Gamma6 (N.m); states xi1..xik, eta1..etak (svd basis; rad, m and their
        rates) or xi_<q>, eta_<q> (coordinate basis); outputs th1..th6 (rad), xCoM, zCoM (m). All
        are deviations from the operating point (X0, 0, Gamma).
    """
    return linearization(start, Gamma, knee=knee, contact_left=contact_left, contact_right=contact_right,
                         params=params, dt=dt, fmu=fmu, basis=basis, method=method).sys


# ---- LQR ----------------------------------------------------------------------------------------

#: default LQR weights: Bryson's rule on the nine coordinates (deviations of 0.05 rad per leg or trunk
#: angle, 0.2 rad per foot angle, 0.02 m of the hip), the kinetic energy of the velocity deviation
#: (1 per 0.5 J), torques of 5 N.m; all mapped onto the minimal coordinates.
DEFAULT_SCALES = {"angle": 0.05, "foot_angle": 0.2, "length": 0.02, "energy": 0.5, "torque": 5.0}


def default_weights(N, X0=None, *, knee="RK", params=None, scales=None, fmu=None):
    """(Q, R) of the default LQR on the minimal state s = (xi, eta).

    Q = blockdiag(N^T Wq N, N^T D(X0) N / (2 energy)): Wq = diag(1/angle^2 for q1..q4, q6,
    1/foot_angle^2 for q0, q5, 1/length^2 for xH, zH) is Bryson's rule on the deviation of X, and
    eta^T N^T D N eta / 2 is the kinetic energy (J) of the velocity deviation (D at X0 from the FMU's
    kinetic energy, :func:`mass_matrix`; identity if X0 is None). R = I / torque^2 (N.m). Scales in ``DEFAULT_SCALES``. The cost does
    not depend on the choice of minimal coordinates.
    """
    s = dict(DEFAULT_SCALES, **(scales or {}))
    wq = np.array([1 / s["foot_angle"] ** 2] + [1 / s["angle"] ** 2] * 4 + [1 / s["foot_angle"] ** 2]
                  + [1 / s["angle"] ** 2] + [1 / s["length"] ** 2] * 2)
    if X0 is None:
        Dm = np.eye(9)
    else:
        Dm = mass_matrix(X0, knee=knee, params=params, fmu=fmu)
    Q = scipy.linalg.block_diag(N.T @ (wq[:, None] * N), N.T @ Dm @ N / (2 * s["energy"]))
    R = np.eye(6) / s["torque"] ** 2
    return (Q + Q.T) / 2, R


def _weights(Q, R, N, X0, knee, params, fmu=None):
    k = N.shape[1]
    Qd, Rd = default_weights(N, X0, knee=knee, params=params, fmu=fmu)
    if Q is None:
        Q = Qd
    else:
        Q = np.asarray(Q, dtype=float)
        if Q.shape == (18,):        # diagonal weights on (X, X'), mapped onto s
            Q = scipy.linalg.block_diag(N.T @ (Q[:9, None] * N), N.T @ (Q[9:, None] * N))
        elif Q.shape == (18, 18):
            T = scipy.linalg.block_diag(N, N)
            Q = T.T @ Q @ T
        elif Q.shape != (2 * k, 2 * k):
            raise ValueError(f"Q must have shape ({2 * k}, {2 * k}) (minimal state), (18, 18) or (18,) "
                             f"(weights on X, X'), got {Q.shape}")
        if not np.all(np.isfinite(Q)):
            raise ValueError("Q contains NaN or Inf")
    if R is None:
        R = Rd
    else:
        R = np.asarray(R, dtype=float)
        if R.ndim == 0:
            R = float(R) * np.eye(6)
        elif R.shape == (6,):
            R = np.diag(R)
        elif R.shape != (6, 6):
            raise ValueError(f"R must be a scalar, shape (6,) or (6, 6), got {R.shape}")
        if not np.all(np.isfinite(R)):
            raise ValueError("R contains NaN or Inf")
    Q = (Q + Q.T) / 2
    R = (R + R.T) / 2
    return Q, R


def uncontrollable_modes(A, B, dt=None):
    """The distinct eigenvalues of A that B cannot stabilise, with the number of uncontrollable
    directions at each: PBH test, rank [A - lambda I, B] < n, for the eigenvalues with
    Re lambda >= 0 (continuous time) or |lambda| >= 1 (discrete time, dt given), up to round-off.

    Returns a list of (eigenvalue, n - rank [A - lambda I, B]).
    """
    n = A.shape[0]
    lam = np.linalg.eigvals(A)
    rho = max(1.0, float(np.abs(lam).max()))
    scale = max(1.0, np.linalg.norm(A, 2), np.linalg.norm(B, 2))
    bad = []
    for l in lam:
        marginal = (abs(l) >= 1 - 1e-6) if dt else (l.real >= -1e-5 * rho)
        if not marginal or any(abs(l - m) <= 1e-4 * rho for m, _ in bad):
            continue
        s = np.linalg.svd(np.hstack([A - l * np.eye(n), B]), compute_uv=False)
        deficiency = int(np.sum(s < 1e-8 * scale))
        if deficiency:
            bad.append((complex(l), deficiency))
    return bad


_STATE_ORDER = tuple(X_NAMES) + tuple(XD_NAMES)


class LQRController:
    """An LQR state feedback about an equilibrium, usable as ``torques=`` of :func:`biped7.simulate`.

    ``ctrl(t, y)`` reads the states q0..zH, dq0..dzH from the output dict y, forms the minimal state
    s = (N^+ (X - X0), N^+ X') and returns Gamma_eq - K s (N.m).

    Attributes
    ----------
    K : ndarray (6, 2k)
        The gain (N.m per unit of the minimal state).
    Gamma_eq : ndarray (6,)
        Equilibrium torques (N.m).
    X0 : ndarray (9,)
        Operating point (rad, m).
    N, Npinv : ndarray
        Minimal-coordinate basis (9 x k) and its pseudo-inverse.
    sys : control.StateSpace
        The linearisation the gain was designed on.
    Q, R : ndarray
        The weights used. ``poles``: closed-loop eigenvalues. ``residual``: accelerations left at
        (X0, Gamma_eq) (rad/s2, m/s2).
    """

    def __init__(self, K, lin, Q, R, poles, residual, knee, contact_left, contact_right, params):
        self.K = np.asarray(K)
        self.lin = lin
        self.Gamma_eq = lin.Gamma0.copy()
        self.X0 = lin.X0.copy()
        self.N = lin.N
        self.Npinv = lin.Npinv
        self.sys = lin.sys
        self.Q, self.R = Q, R
        self.poles = poles
        self.residual = residual
        self.knee, self.contact_left, self.contact_right = knee, contact_left, contact_right
        self.params = params
        self._K_full = None

    @property
    def start(self):
        """The operating point as a start dict for :func:`biped7.simulate` (at rest)."""
        return dict(zip(X_NAMES, self.X0.tolist()))

    def state(self, y):
        """Minimal state s (2k) from a dict of outputs (q0.., dq0..)."""
        X = np.array([y[n] for n in X_NAMES])
        Xd = np.array([y[n] for n in XD_NAMES])
        return np.concatenate([self.Npinv @ (X - self.X0), self.Npinv @ Xd])

    def __call__(self, t, y):
        # Gamma_eq - K s with s = blockdiag(N+, N+) [X - X0; Xd]: the gain folded onto the 18
        # coordinates once, so a call is one gather and one 6 x 18 product
        if self._K_full is None:
            k = self.Npinv.shape[0]
            self._K_full = np.hstack([self.K[:, :k] @ self.Npinv, self.K[:, k:] @ self.Npinv])
            self._x_ref = np.concatenate([self.X0, np.zeros(len(XD_NAMES))])
        gather = getattr(y, "array", None)
        x = gather(_STATE_ORDER) if gather is not None else np.fromiter((y[n] for n in _STATE_ORDER), float, 18)
        return self.Gamma_eq - self._K_full @ (x - self._x_ref)

    def __repr__(self):
        return (f"LQRController({mode_name(self.knee, self.contact_left, self.contact_right)}, "
                f"{self.K.shape[1]} states, slowest pole {self.poles.real.max():.3g})")


def lqr(start, *, knee, contact_left, contact_right, Q=None, R=None, params=None, fmu=None, dt=None,
        basis="svd", residual_tol=1e-6):
    """LQR about the pose at rest ``start``, held by the equilibrium torques.

    Gamma_eq from :func:`equilibrium_torques`, the linearisation from :func:`linearize` about
    (start, Gamma_eq), the gain from ``control.lqr`` (``control.dlqr`` on the zero-order-hold model
    if dt is given: a design for a feedback sampled every dt s).

    Parameters
    ----------
    start, knee, contact_left, contact_right, params, fmu
        As in :func:`equilibrium_torques`.
    Q : array, optional
        State weight: (2k, 2k) on the minimal state, or (18, 18) / (18,) (its diagonal) on (X, X'),
        mapped through N. Default (:func:`default_weights`): Bryson's rule on X (0.05 rad per leg
        or trunk angle, 0.2 rad per foot angle, 0.02 m per hip coordinate: weights 400, 25, 2500)
        plus the kinetic energy of the velocity deviation (weight 1 per 0.5 J), mapped onto the
        minimal coordinates. With R's default its fastest closed-loop poles are about 60 rad/s
        (one flat foot, toe; 25 rad/s in double support), slow enough for the 1 ms sample-and-hold
        of :func:`simulate`, and the pushes of the examples keep the contacts valid.
    R : scalar, array (6,) or (6, 6), optional
        Torque weight; default I / (5 N.m)^2.
    dt : float, optional
        Sampling period for a discrete design (s).
    basis : see :func:`minimal_basis`.
    residual_tol : float
        The pose must be an equilibrium: |residual| <= residual_tol (rad/s2, m/s2), else ValueError.

    Returns
    -------
    LQRController

    Raises
    ------
    ValueError
        The pose cannot be held at rest (e.g. flight under gravity), or (A, B) is not
        stabilisable in this mode (PBH test on the eigenvalues with Re >= 0; e.g. flight with
        g = 0: the CoM and the angular momentum cannot be influenced by joint torques).
    """
    gamma, residual = equilibrium_torques(start, knee=knee, contact_left=contact_left,
                                          contact_right=contact_right, params=params, fmu=fmu)
    mode = mode_name(knee, contact_left, contact_right)
    if np.max(np.abs(residual)) > residual_tol:
        raise ValueError(f"lqr: the start pose cannot be held at rest in mode ({mode}): the accelerations "
                         f"left at the least-squares torques are up to {np.max(np.abs(residual)):.3g} "
                         f"(residual_tol = {residual_tol:g})")
    lin = linearization(start, gamma, knee=knee, contact_left=contact_left, contact_right=contact_right,
                        params=params, fmu=fmu, dt=dt, basis=basis)
    sys = lin.sys
    bad = uncontrollable_modes(sys.A, sys.B, dt)
    if bad:
        modes = ", ".join(f"{n} at eigenvalue {l.real:.3g}{l.imag:+.3g}j" for l, n in bad)
        raise ValueError(f"lqr: (A, B) is not stabilisable in mode ({mode}): PBH test, directions the "
                         f"torques cannot influence: {modes}")
    Qm, Rm = _weights(Q, R, lin.N, lin.X0, knee, params, fmu)
    if dt:
        K, _, poles = control.dlqr(sys, Qm, Rm)
    else:
        K, _, poles = control.lqr(sys, Qm, Rm)
    return LQRController(K, lin, Qm, Rm, np.asarray(poles), residual, knee, contact_left, contact_right,
                         params)


# ---- linearisation along a trajectory (moving states; issue 17) -----------------------------------

@dataclass
class TrajectoryLinearization:
    """The model linearised at each point of a trajectory (:func:`linearize_trajectory`).

    At point i the minimal state is z = (xi, eta) = (dX_ind, dX'_ind): deviations of the independent
    coordinates ``coordinates`` and of their rates; the full deviation is dX = N[i] xi,
    dX' = N[i] eta + M[i] xi (on the contacts to first order), and dz/dt = A[i] z + B[i] dGamma.
    """
    A: np.ndarray           # (n, 2k, 2k)
    B: np.ndarray           # (n, 2k, 6)
    N: np.ndarray           # (n, 9, k): dX per unit xi (identity on the independent rows)
    M: np.ndarray           # (n, 9, k): dX' per unit xi (zero on the independent rows)
    Xdd: np.ndarray         # (n, 9): the accelerations at the points (rad/s2, m/s2)
    coordinates: list       # the k independent coordinates (names of X)
    independent: np.ndarray  # their indices in X
    mode: str
    calls: int = 0          # directional-derivative calls made
    extra: np.ndarray = None         # (n, outputs, 24): gradients of the requested outputs
    extra_values: np.ndarray = None  # (n, outputs)


def linearize_trajectory(X, Xd, Gamma, *, knee, contact_left, contact_right, params=None, fmu=None,
                         coordinates=None, outputs=()):
    """The model linearised at moving states X, X' and torques Gamma (one point or n points), in
    minimal coordinates of the active contacts: the time-varying linear model along a trajectory.

    Unlike :func:`linearize` the points need not be at rest: each must satisfy the active contacts
    (positions and velocities; the FMU's initialisation projects it, a change of round-off size for a
    state taken from a simulation). The minimal coordinates are k independent coordinates of X
    (``coordinates``; default the ones :func:`minimal_basis` with basis='coordinates' picks, e.g.
    q1..q6 in single flat support) and their rates, the same at every point, so that the state
    z = (xi, eta) satisfies xi' = eta exactly (no time-varying basis to differentiate).

    Method, at each point: one initialisation of the cached FMU instance at (X, X', Gamma) and
    fmi2GetDirectionalDerivative (exact) of X'' and of the contact points' outputs (xAnkleL, ...)
    along the 9 unit positions, the 9 unit rates and the 6 unit torques: F_X, F_V (9 x 9), F_G
    (9 x 6) and the contact Jacobian A_c. N = the null-space basis of A_c with identity on the
    independent rows; on the contacts the dependent rates follow from A_c X' = 0, whose derivative
    along dX = N xi gives M: A_c M xi = -(dA_c/dX . N xi) X' (the curvature of the contact points, from
    the C core's exact directional derivative of its contact rows: FMI has no word for it). Then

        A = [[0, I], [S (F_X N + F_V M), S F_V N]],   B = [[0], [S F_G]]

    with S the independent rows. Checked against central differences of the FMU (tests).

    Parameters
    ----------
    X, Xd : array (9,) or (n, 9)
        Coordinates q0..q6, xH, zH (rad, m) and their rates (rad/s, m/s).
    Gamma : array (6,) or (n, 6)
        Torques (N.m) held at each point.
    knee, contact_left, contact_right, params, fmu
        As in :func:`biped7.simulate`.
    coordinates : list of str, optional
        The k independent coordinates (names of X).
    outputs : sequence of str
        FMU outputs (e.g. 'FzL') whose exact gradients d y / d(X, X', Gamma) (24 each) are wanted:
        ``extra`` (n, len(outputs), 24) and their values ``extra_values`` (n, len(outputs)).

    Returns
    -------
    TrajectoryLinearization (arrays with a leading axis n; for a single point n = 1).
    """
    from .core import PARAM_NAMES, Core
    X = np.atleast_2d(np.asarray(X, dtype=float))
    Xd = np.atleast_2d(np.asarray(Xd, dtype=float))
    G = np.atleast_2d(np.asarray(Gamma, dtype=float))
    n = X.shape[0]
    for name, a, w in (("X", X, 9), ("Xd", Xd, 9), ("Gamma", G, 6)):
        if a.ndim != 2 or a.shape != (n, w):
            raise ValueError(f"{name} must have shape ({w},) or (n, {w}) with n = {n} points, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or Inf")
    prober = _Prober(fmu, knee, contact_left, contact_right, params)
    info, inst = prober.info, prober.inst
    if not _fmu_has_derivatives(info):
        raise ValueError(f"linearize_trajectory: the FMU {info.path} provides no directional derivatives")
    feet = [(f, k, i) for f, k, i in (("left", prober.left, 0), ("right", prober.right, 5)) if k != "none"]
    pnames = [p for f, k, _ in feet for p in _CONTACT_POINTS[f, k]]
    outputs = tuple(outputs)
    bad = [o for o in outputs if o not in info.variables]
    if bad:
        raise ValueError(f"outputs: unknown FMU output(s) {', '.join(bad)}")
    unknown = [info.vr(v) for v in XDD_NAMES + tuple(pnames) + outputs]
    ne = len(outputs)
    extra = np.zeros((n, ne, 24))
    extra_values = np.zeros((n, ne))
    kx, kv, kg = ([info.vr(v) for v in names] for names in (X_NAMES, XD_NAMES, INPUT_NAMES))
    core = Core(prober.knee, {k: v for k, v in prober.params.items() if k in PARAM_NAMES})
    dd = inst.fmu.getDirectionalDerivative
    eye9, eye6 = np.eye(9), np.eye(6)
    indep = None
    out = {}
    calls = 0
    for i in range(n):
        start = dict(zip(X_NAMES, X[i].tolist()))
        start.update(zip(XD_NAMES, Xd[i].tolist()))
        y = prober.run(start, G[i])
        Xi = np.array([y[v] for v in X_NAMES])
        Xdi = np.array([y[v] for v in XD_NAMES])
        Jx = np.array([dd(unknown, kx, list(e)) for e in eye9]).T        # (9 + points, 9)
        Jv_all = np.array([dd(unknown, kv, list(e)) for e in eye9]).T
        Jg_all = np.array([dd(unknown, kg, list(e)) for e in eye6]).T
        Jv, Jg = Jv_all[:9], Jg_all[:9]
        if ne:
            extra[i] = np.hstack([Jx[-ne:], Jv_all[-ne:], Jg_all[-ne:]])
            extra_values[i] = [y[o] if o in y else inst.get_real([o])[0] for o in outputs]
        calls += 24
        rows, curv = [], []
        for j, (f, kind, ifoot) in enumerate(feet):
            rows += [Jx[9 + 2 * j], Jx[9 + 2 * j + 1]]
            if kind == "flat":
                rows.append(eye9[ifoot])
        A_c = np.vstack(rows) if rows else np.zeros((0, 9))
        if indep is None:
            if coordinates is None:
                _, names = minimal_basis(A_c, "coordinates")
                coordinates = [v[3:] for v in names]
            N0, _ = minimal_basis(A_c, list(coordinates))
            indep = np.array([X_NAMES.index(v) for v in coordinates])
            dep = np.array([j for j in range(9) if j not in indep], dtype=int)
            k = len(indep)
            for key, shape in (("A", (2 * k, 2 * k)), ("B", (2 * k, 6)), ("N", (9, k)), ("M", (9, k)),
                               ("Xdd", (9,))):
                out[key] = np.zeros((n,) + shape)
        N, _ = minimal_basis(A_c, list(coordinates))
        # curvature of the contact rows: (dA_c/dX . N_j) X', from the core's exact row derivatives
        Hc = np.zeros((A_c.shape[0], k))
        for j in range(k):
            parts = []
            for f, kind, _ in feet:
                dA, _, _ = core.contact_rows_dir(f, kind, Xi, Xdi, N[:, j], np.zeros(9))
                parts.append(dA @ Xdi)
            Hc[:, j] = np.concatenate(parts) if parts else []
        M = np.zeros((9, k))
        if A_c.shape[0]:
            M[dep] = -np.linalg.lstsq(A_c[:, dep], Hc, rcond=1e-12)[0]
        Fx, Fv, Fg = Jx[:9], Jv, Jg
        out["A"][i, :k, k:] = np.eye(k)
        out["A"][i, k:, :k] = (Fx @ N + Fv @ M)[indep]
        out["A"][i, k:, k:] = (Fv @ N)[indep]
        out["B"][i, k:] = Fg[indep]
        out["N"][i], out["M"][i] = N, M
        out["Xdd"][i] = [y[v] for v in XDD_NAMES]
    return TrajectoryLinearization(A=out["A"], B=out["B"], N=out["N"], M=out["M"], Xdd=out["Xdd"],
                                   coordinates=list(coordinates), independent=indep,
                                   mode=mode_name(knee, contact_left, contact_right), calls=calls,
                                   extra=extra, extra_values=extra_values)
