"""ctypes binding of the C physics core (``fmu_src/core/biped7.h``), the same code the FMU runs.

The harness takes its physics from the FMU; this binding serves what FMI has no word for
(inverse dynamics, the paper's matrices) and the core's own tests. Arrays are numpy float64,
X = [q0..q6, xH, zH] (rad, m), Gamma in N.m, forces F = [FxL FzL MyL FxR FzR MyR] (N, N.m).

    >>> from biped7.core import Core
    >>> rk = Core('RK')
    >>> D, H, Q = rk.dynamics_terms(X, Xd)
    >>> Xdd, F, info = rk.forward_dynamics(X, Xd, Gamma, 'flat', 'none')
"""
from __future__ import annotations

import ctypes as C
import os
import sys
from pathlib import Path

import numpy as np

NX, NU, MAXROWS = 9, 6, 6
PARAM_NAMES = ("m0", "I0", "sx", "sz", "hp", "lp", "Lp", "m1", "I1", "l1", "s1",
               "m2", "I2", "l2", "s2", "m3", "I3", "s3", "r1", "r2", "g", "mu")
X_NAMES = ("q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH")
CONTACTS = {"none": 0, "flat": 1, "heel": 2, "toe": 3}
KNEES = {"CK": 1, "RK": 2}
_REASON = 512


class CoreError(RuntimeError):
    """The core returned an error; the message is the core's reason."""

    def __init__(self, status, reason):
        super().__init__(reason)
        self.status = status


class _Params(C.Structure):
    _fields_ = [(n, C.c_double) for n in PARAM_NAMES]


class _Model(C.Structure):
    _fields_ = ([("knee", C.c_int), ("p", _Params)]
                + [(n, C.c_double) for n in ("M", "J0", "J3", "lp1", "r1", "r2", "l1p", "l2p", "rho",
                                             "w1", "w2", "c", "mk", "b1", "b2", "K1", "K2")]
                + [("B", C.c_double * (NX * NU))])


def _d(*shape):
    t = C.c_double
    for n in reversed(shape):
        t = t * n
    return t


class _Kinematics(C.Structure):
    _fields_ = [("hip", _d(2)), ("knee", _d(2, 2)), ("ankle", _d(2, 2)), ("heel", _d(2, 2)),
                ("toe", _d(2, 2)), ("com_foot", _d(2, 2)), ("com_shin", _d(2, 2)),
                ("com_thigh", _d(2, 2)), ("com_trunk", _d(2)), ("com", _d(2)), ("vcom", _d(2)),
                ("th", _d(NU)), ("dth", _d(NU)), ("Ekin", C.c_double), ("Epot", C.c_double)]


class _FD(C.Structure):
    _fields_ = [("Xdd", _d(NX)), ("F", _d(MAXROWS)), ("nrows", C.c_int), ("rank", C.c_int),
                ("redundant", C.c_int)]


class _ID(C.Structure):
    _fields_ = [("Gamma", _d(NU)), ("F", _d(MAXROWS)), ("residual", _d(NX)),
                ("torque_rank", C.c_int), ("unique", C.c_int)]


class _Contacts(C.Structure):
    _fields_ = [("kind", C.c_int * 2), ("anchor_x", _d(2)), ("slip", C.c_int * 2)]


class _SimOptions(C.Structure):
    _fields_ = [("tolerance", C.c_double), ("max_step", C.c_double), ("ground_tol", C.c_double),
                ("event_tol", C.c_double), ("contact_auto", C.c_int)]


class _Sim(C.Structure):
    _fields_ = [("t", C.c_double), ("X", _d(NX)), ("Xd", _d(NX)), ("Gamma", _d(NU)),
                ("ct", _Contacts), ("h", C.c_double), ("n_steps", C.c_long),
                ("n_rejected", C.c_long), ("n_eval", C.c_long), ("event_count", C.c_long),
                ("last_event_time", C.c_double), ("impulse", _d(MAXROWS)), ("ind", _d(4)),
                ("ind_valid", C.c_int), ("fd", _FD), ("fd_X", _d(NX)), ("fd_Xd", _d(NX)),
                ("fd_Gamma", _d(NU)), ("fd_kind", C.c_int * 2), ("fd_valid", C.c_int)]


class _Outputs(C.Structure):
    _fields_ = [("fd", _FD), ("kin", _Kinematics), ("xCoP", _d(2)), ("cop_defined", C.c_int * 2),
                ("contact_ok", C.c_int * 2), ("constraint_error", C.c_double), ("slip", C.c_int * 2),
                ("vslip", _d(2))]


class _Event(C.Structure):
    _fields_ = [("t", C.c_double), ("before", C.c_int * 2), ("after", C.c_int * 2), ("what", C.c_int * 4),
                ("impulse_n", _d(4)), ("impulse", _d(MAXROWS)), ("impact", C.c_int), ("policy", C.c_int),
                ("policy_corner", C.c_int), ("Ekin_before", C.c_double), ("Ekin_after", C.c_double),
                ("slip_before", C.c_int * 2), ("slip_after", C.c_int * 2)]


class _EventLog(C.Structure):
    _fields_ = [("n", C.c_int), ("n_lost", C.c_int), ("ev", _Event * 64)]


#: b7_event.what
EVENT_WHAT = {0: "none", 1: "touchdown", 2: "lift-off"}
CONTACT_NAMES = {v: k for k, v in CONTACTS.items()}
CORNERS = (("left", "heel"), ("left", "toe"), ("right", "heel"), ("right", "toe"))

_MIRRORS = (_Params, _Model, _Kinematics, _FD, _ID, _Contacts, _SimOptions, _Sim, _Outputs)


def library_path() -> Path:
    """The core's shared library: $BIPED7_CORE_LIB if set, else the one installed inside the package
    (biped7/_bin/libbiped7.so, .dylib or .dll: ``pip install ./python`` builds it), else
    build/libbiped7.so of this checkout (an editable install; ``./build.sh core``)."""
    env = os.environ.get("BIPED7_CORE_LIB")
    if env:
        return Path(env)
    ext = ".dylib" if sys.platform == "darwin" else ".dll" if os.name == "nt" else ".so"
    installed = Path(__file__).resolve().parent / "_bin" / ("libbiped7" + ext)
    if installed.is_file():
        return installed
    return Path(__file__).resolve().parents[2] / "build" / "libbiped7.so"


_lib = None


def _load():
    global _lib
    if _lib is not None:
        return _lib
    path = library_path()
    if not path.exists():
        raise FileNotFoundError(f"biped7 core library not found at {path}: run ./build.sh core "
                                "(or set BIPED7_CORE_LIB)")
    lib = C.CDLL(str(path))
    P = C.POINTER
    dp = C.c_void_p          # numpy arrays are passed as a.ctypes.data (far cheaper than data_as)
    R = C.c_char_p
    sz = C.c_size_t
    sig = {
        "b7_params_default": (None, [P(_Params)]),
        "b7_model_init": (C.c_int, [P(_Model), C.c_int, P(_Params), R, sz]),
        "b7_dynamics_terms": (None, [P(_Model), dp, dp, dp, dp, dp]),
        "b7_input_matrix": (None, [P(_Model), dp]),
        "b7_contact_rows": (C.c_int, [P(_Model), C.c_int, C.c_int, dp, dp, dp, dp, dp]),
        "b7_kinematics_eval": (None, [P(_Model), dp, dp, P(_Kinematics)]),
        "b7_forward_dynamics": (C.c_int, [P(_Model), dp, dp, dp, C.c_int, C.c_int, P(_FD), R, sz]),
        "b7_forward_dynamics_ct": (C.c_int, [P(_Model), dp, dp, dp, P(_Contacts), P(_FD), R, sz]),
        "b7_inverse_dynamics": (C.c_int, [P(_Model), dp, dp, dp, C.c_int, C.c_int, P(_ID), R, sz]),
        "b7_impact": (C.c_int, [P(_Model), dp, dp, C.c_int, C.c_int, dp, dp, R, sz]),
        "b7_constraint_error": (C.c_double, [P(_Model), dp, P(_Contacts)]),
        "b7_project_position": (C.c_int, [P(_Model), dp, P(_Contacts), C.c_double, R, sz]),
        "b7_center_of_pressure": (C.c_int, [P(_Model), dp, C.c_int, C.c_int, dp, dp]),
        "b7_contact_ok": (C.c_int, [P(_Model), dp, C.c_int, C.c_int, dp]),
        "b7_default_state": (None, [P(_Model), dp, dp]),
        "b7_sim_options_default": (None, [P(_SimOptions)]),
        "b7_sim_init": (C.c_int, [P(_Model), P(_Sim), P(_SimOptions), C.c_double, dp, dp, C.c_int,
                                  C.c_int, dp, R, sz]),
        "b7_sim_set_contacts": (C.c_int, [P(_Model), P(_Sim), P(_SimOptions), C.c_int, C.c_int, dp, R, sz]),
        "b7_sim_step": (C.c_int, [P(_Model), P(_Sim), P(_SimOptions), C.c_double, R, sz]),
        "b7_sim_outputs": (C.c_int, [P(_Model), P(_Sim), P(_Outputs), R, sz]),
        "b7_struct_sizes": (None, [P(C.c_size_t)]),
        "b7_sim_step_events": (C.c_int, [P(_Model), P(_Sim), P(_SimOptions), C.c_double, P(_EventLog), R, sz]),
        "b7_corners": (None, [P(_Model), dp, dp, dp, dp]),
        "b7_corner_forces": (None, [P(_Model), dp, C.c_int, C.c_int, dp, dp]),
        "b7_event_indicators": (C.c_int, [P(_Model), dp, dp, dp, P(_Contacts), dp, R, sz]),
        "b7_contact_resolve": (C.c_int, [P(_Model), C.c_double, dp, dp, dp, P(_Contacts), C.c_int, P(_Event), R, sz]),
        # exact derivatives (biped7_derivatives.c)
        "b7_forward_dynamics_dir": (C.c_int, [P(_Model), dp, dp, dp, C.c_int, C.c_int, dp, dp, dp, dp, dp, R, sz]),
        "b7_forward_dynamics_jac": (C.c_int, [P(_Model), dp, dp, dp, C.c_int, C.c_int, dp, dp, dp, dp, dp, dp,
                                              R, sz]),
        "b7_dynamics_terms_dir": (C.c_int, [P(_Model), dp, dp, dp, dp, C.c_int, dp, dp, dp, R, sz]),
        "b7_contact_rows_dir": (C.c_int, [P(_Model), C.c_int, C.c_int, dp, dp, dp, dp, dp, dp, dp]),
        "b7_kinematics_dir": (C.c_int, [P(_Model), dp, dp, dp, dp, P(_Kinematics), R, sz]),
        "b7_outputs_dir": (C.c_int, [P(_Model), dp, dp, dp, P(_Contacts), C.c_double, C.c_double, dp, dp, dp,
                                     P(_Outputs), dp, R, sz]),
        # the gait optimiser's point function and its Jacobian (biped7_gait_derivatives.c)
        "b7_gait_point": (C.c_int, [P(_Model), dp, dp, dp, C.c_int, dp, dp, R, sz]),
        "b7_gait_points": (C.c_int, [P(_Model), C.c_int, dp, dp, dp, C.c_int, dp, dp, R, sz]),
        "b7_gait_hessian": (C.c_int, [P(_Model), C.c_int, dp, dp, dp, dp, C.c_double, dp, R, sz]),
        "b7_gait_touchdown": (C.c_int, [P(_Model), dp, dp, dp, dp, dp, R, sz]),
        "b7_gait_touchdown_hessian": (C.c_int, [P(_Model), dp, dp, dp, dp, C.c_double, dp, R, sz]),
    }
    for name, (res, args) in sig.items():
        f = getattr(lib, name)
        f.restype = res
        f.argtypes = args
    sizes = (C.c_size_t * 9)()
    lib.b7_struct_sizes(sizes)
    for mirror, size in zip(_MIRRORS, sizes):
        if C.sizeof(mirror) != size:
            raise RuntimeError(f"biped7.core: ctypes mirror {mirror.__name__} has size "
                               f"{C.sizeof(mirror)}, the library's struct {size}: rebuild")
    _lib = lib
    return lib


def _vec(x, n, name):
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,) and x.flags.c_contiguous:
        return x
    a = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1))
    if a.size != n:
        raise ValueError(f"{name} must have {n} entries, got shape {np.shape(x)}")
    return a


def _fill(buf, x, name):
    """buf[:] = x, refusing anything but exactly len(buf) numbers (no broadcasting of a scalar)."""
    try:
        if np.size(x) != buf.size:
            raise ValueError
        buf[:] = np.reshape(x, -1) if np.ndim(x) != 1 else x
    except (ValueError, TypeError):
        raise ValueError(f"{name} must have {buf.size} entries, got shape {np.shape(x)}") from None


def _ptr(a):
    return a.ctypes.data


def _kind(k, name):
    if type(k) is str and k in CONTACTS:
        return CONTACTS[k]
    if isinstance(k, str):
        if k not in CONTACTS:
            raise ValueError(f"{name} = {k!r}: must be one of {', '.join(CONTACTS)}")
        return CONTACTS[k]
    return int(k)


def _foot(foot):
    if foot in ("left", 0):
        return 0
    if foot in ("right", 1):
        return 1
    raise ValueError(f"foot = {foot!r}: must be 'left' or 'right'")


def default_params() -> dict:
    """The default parameters (README.md's variable table), as a dict name -> value (SI)."""
    lib = _load()
    p = _Params()
    lib.b7_params_default(C.byref(p))
    return {n: getattr(p, n) for n in PARAM_NAMES}


class Core:
    """One model (knee design and parameters) of the C core.

    Parameters
    ----------
    knee : 'CK' or 'RK'
    params : dict, optional
        Parameter values by name (README.md's variable table); the rest keep their defaults.
    """

    def __init__(self, knee="RK", params=None):
        lib = _load()
        if knee not in KNEES:
            raise ValueError(f"knee = {knee!r}: must be 'CK' or 'RK'")
        p = _Params()
        lib.b7_params_default(C.byref(p))
        for k, v in (params or {}).items():
            if k not in PARAM_NAMES:
                raise ValueError(f"unknown parameter {k!r}; known: {', '.join(PARAM_NAMES)}")
            setattr(p, k, float(v))
        self._m = _Model()
        reason = C.create_string_buffer(_REASON)
        st = lib.b7_model_init(C.byref(self._m), KNEES[knee], C.byref(p), reason, _REASON)
        if st != 0:
            raise ValueError(reason.value.decode())
        self.knee = knee
        self.params = {n: getattr(p, n) for n in PARAM_NAMES}
        self._lib = lib
        self._mref = C.byref(self._m)
        self._reason = C.create_string_buffer(_REASON)
        # Work arrays with cached addresses: copying into them is cheaper than asking numpy for a
        # fresh array's address on every call (the hot paths below are called millions of times).
        self._w = {k: np.zeros(n) for k, n in (("X", NX), ("Xd", NX), ("G", NU), ("D", NX * NX),
                                               ("H", NX), ("Q", NX))}
        self._wp = {k: v.ctypes.data for k, v in self._w.items()}

    def _call(self, fn, *args):
        reason = self._reason       # written only on failure; one Core is not for concurrent threads
        st = fn(self._mref, *args, reason, _REASON)
        if st != 0:
            msg = reason.value.decode()
            if st == 2:
                raise ValueError(msg)
            raise CoreError(st, msg)

    @property
    def total_mass(self):
        return self._m.M

    @property
    def model_address(self):
        """Address (int) of this core's ``b7_model``, valid while the Core lives: for code that calls the
        C functions of ``library_path()`` itself with pre-allocated buffers (``biped7.gait``)."""
        return C.addressof(self._m)

    def default_state(self):
        """(X, Xd) of the default start: double support, legs apart, feet flat, at rest."""
        X, Xd = np.zeros(NX), np.zeros(NX)
        self._lib.b7_default_state(C.byref(self._m), _ptr(X), _ptr(Xd))
        return X, Xd

    def _load_state(self, X, Xd):
        w = self._w
        _fill(w["X"], X, "X")
        if Xd is None:
            w["Xd"][:] = 0.0
        else:
            _fill(w["Xd"], Xd, "Xd")

    def dynamics_terms(self, X, Xd=None):
        """D (9x9, kg.m2 / kg.m / kg), H (9, Coriolis/centrifugal), Q (9, gravity) at (X, Xd)."""
        self._load_state(X, Xd)
        wp, w = self._wp, self._w
        self._lib.b7_dynamics_terms(self._mref, wp["X"], wp["Xd"], wp["D"], wp["H"], wp["Q"])
        return w["D"].reshape(NX, NX).copy(), w["H"].copy(), w["Q"].copy()

    def input_matrix(self):
        """B (9x6): generalised forces of the six joint torques."""
        B = np.zeros((NX, NU))
        self._lib.b7_input_matrix(C.byref(self._m), _ptr(B))
        return B

    def contact_rows(self, foot, kind, X, Xd=None):
        """(A_c, A_c' X', c) of one foot: rows x 9 Jacobian, drift and the constrained coordinates
        (flat: ankle x, ankle z, foot angle; heel/toe: point x, z)."""
        X = _vec(X, NX, "X")
        Xd = np.zeros(NX) if Xd is None else _vec(Xd, NX, "Xd")
        A, a, c = np.zeros((3, NX)), np.zeros(3), np.zeros(3)
        n = self._lib.b7_contact_rows(C.byref(self._m), _foot(foot), _kind(kind, "kind"), _ptr(X),
                                      _ptr(Xd), _ptr(A), _ptr(a), _ptr(c))
        return A[:n].copy(), a[:n].copy(), c[:n].copy()

    def kinematics(self, X, Xd=None):
        """Points (m), CoM and its velocity, th and dth, Ekin and Epot (J) as a dict of arrays."""
        X = _vec(X, NX, "X")
        Xd = np.zeros(NX) if Xd is None else _vec(Xd, NX, "Xd")
        k = _Kinematics()
        self._lib.b7_kinematics_eval(C.byref(self._m), _ptr(X), _ptr(Xd), C.byref(k))
        out = {name: np.array(getattr(k, name)) for name, _ in _Kinematics._fields_
               if name not in ("Ekin", "Epot")}
        out["Ekin"], out["Epot"] = k.Ekin, k.Epot
        return out

    def forward_dynamics(self, X, Xd, Gamma, left="none", right="none"):
        """X'' (9), F (6: FxL FzL MyL FxR FzR MyR) and info {'rank', 'nrows', 'redundant'}."""
        self._load_state(X, Xd)
        _fill(self._w["G"], Gamma, "Gamma")
        r = _FD()
        wp = self._wp
        self._call(self._lib.b7_forward_dynamics, wp["X"], wp["Xd"], wp["G"],
                   _kind(left, "contact_left"), _kind(right, "contact_right"), C.byref(r))
        info = {"rank": r.rank, "nrows": r.nrows, "redundant": bool(r.redundant)}
        return (np.frombuffer(r.Xdd, dtype=float).copy(), np.frombuffer(r.F, dtype=float).copy(), info)

    def inverse_dynamics(self, X, Xd, Xdd, left="none", right="none"):
        """Torques (6) that produce X'' (least norm where not unique), the wrenches F (6) and the
        residual X''(Gamma) - X'' (9, zero where the motion is producible), and info."""
        X, Xd, Xdd = _vec(X, NX, "X"), _vec(Xd, NX, "Xd"), _vec(Xdd, NX, "Xdd")
        r = _ID()
        self._call(self._lib.b7_inverse_dynamics, _ptr(X), _ptr(Xd), _ptr(Xdd),
                   _kind(left, "contact_left"), _kind(right, "contact_right"), C.byref(r))
        return (np.array(r.Gamma), np.array(r.F), np.array(r.residual),
                {"torque_rank": r.torque_rank, "unique": bool(r.unique)})

    def impact(self, X, Xd_minus, left="none", right="none"):
        """Plastic impact onto the contacts: (Xd_plus (9), impulse (6, N.s / N.m.s))."""
        X, Xm = _vec(X, NX, "X"), _vec(Xd_minus, NX, "Xd_minus")
        Xp, imp = np.zeros(NX), np.zeros(MAXROWS)
        self._call(self._lib.b7_impact, _ptr(X), _ptr(Xm), _kind(left, "contact_left"),
                   _kind(right, "contact_right"), _ptr(Xp), _ptr(imp))
        return Xp, imp

    def _contacts(self, left, right, anchors):
        ct = _Contacts()
        ct.kind[0], ct.kind[1] = _kind(left, "contact_left"), _kind(right, "contact_right")
        ct.anchor_x[0], ct.anchor_x[1] = anchors
        return ct

    def constraint_error(self, X, left, right, anchors):
        """Largest violation (m, rad) of the contacts held at anchor x positions (left, right)."""
        X = _vec(X, NX, "X")
        return self._lib.b7_constraint_error(C.byref(self._m), _ptr(X),
                                             C.byref(self._contacts(left, right, anchors)))

    def project_position(self, X, left, right, anchors, tol=1e-13):
        """X moved (least D-norm change) onto the contacts held at the anchors."""
        X = _vec(X, NX, "X").copy()
        self._call(self._lib.b7_project_position, _ptr(X),
                   C.byref(self._contacts(left, right, anchors)), C.c_double(tol))
        return X

    def center_of_pressure(self, X, foot, kind, F_foot):
        """(x, defined) of the centre of pressure of one foot with wrench (Fx, Fz, My)."""
        X, F = _vec(X, NX, "X"), _vec(F_foot, 3, "F_foot")
        x = np.zeros(1)
        ok = self._lib.b7_center_of_pressure(C.byref(self._m), _ptr(X), _foot(foot),
                                             _kind(kind, "kind"), _ptr(F), _ptr(x))
        return float(x[0]), bool(ok)

    def contact_ok(self, X, foot, kind, F_foot):
        X, F = _vec(X, NX, "X"), _vec(F_foot, 3, "F_foot")
        return bool(self._lib.b7_contact_ok(C.byref(self._m), _ptr(X), _foot(foot),
                                            _kind(kind, "kind"), _ptr(F)))

    def corners(self, X, Xd=None):
        """Heights z (4) and vertical velocities vz (4) of the sole corners, in the order left heel,
        left toe, right heel, right toe (m, m/s)."""
        X = _vec(X, NX, "X")
        Xd = np.zeros(NX) if Xd is None else _vec(Xd, NX, "Xd")
        z, vz = np.zeros(4), np.zeros(4)
        self._lib.b7_corners(C.byref(self._m), _ptr(X), _ptr(Xd), _ptr(z), _ptr(vz))
        return z, vz

    def corner_forces(self, X, foot, kind, F_foot):
        """Normal forces (heel, toe) in N of a foot in mode ``kind`` with wrench (Fx, Fz, My)."""
        X, F = _vec(X, NX, "X"), _vec(F_foot, 3, "F_foot")
        N = np.zeros(2)
        self._lib.b7_corner_forces(C.byref(self._m), _ptr(X), _foot(foot), _kind(kind, "kind"), _ptr(F), _ptr(N))
        return N

    def event_indicators(self, X, Xd, Gamma, left, right):
        """The 4 event indicators (free corner: height in m; active corner: normal force in N)."""
        X, Xd, G = _vec(X, NX, "X"), _vec(Xd, NX, "Xd"), _vec(Gamma, NU, "Gamma")
        g = np.zeros(4)
        self._call(self._lib.b7_event_indicators, _ptr(X), _ptr(Xd), _ptr(G),
                   C.byref(self._contacts(left, right, (0.0, 0.0))), _ptr(g))
        return g

    def simulator(self, X, Xd, left="flat", right="flat", t0=0.0, tolerance=None, max_step=None,
                  contact_auto=False, event_tolerance=None, Gamma=None):
        """A Simulator (the FMU's integrator, without FMI) started at (X, Xd)."""
        return Simulator(self, X, Xd, left, right, t0, tolerance, max_step, contact_auto, event_tolerance, Gamma)

    # ---- exact derivatives (biped7_derivatives.c): analytic, to round-off, no finite differences ----

    def forward_dynamics_dir(self, X, Xd, Gamma, left, right, dX, dXd, dGamma):
        """Directional derivative of forward_dynamics along (dX, dXd, dGamma): (dXdd (9), dF (6)).
        Redundant contacts: dXdd is unique, dF the minimum-norm solution of the differentiated
        KKT system."""
        a = [_vec(v, n, name).copy() for v, n, name in ((X, NX, "X"), (Xd, NX, "Xd"), (Gamma, NU, "Gamma"),
                                                          (dX, NX, "dX"), (dXd, NX, "dXd"), (dGamma, NU, "dGamma"))]
        dXdd, dF = np.zeros(NX), np.zeros(MAXROWS)
        self._call(self._lib.b7_forward_dynamics_dir, _ptr(a[0]), _ptr(a[1]), _ptr(a[2]),
                   _kind(left, "contact_left"), _kind(right, "contact_right"), _ptr(a[3]), _ptr(a[4]),
                   _ptr(a[5]), _ptr(dXdd), _ptr(dF))
        return dXdd, dF

    def forward_dynamics_jac(self, X, Xd, Gamma, left="none", right="none"):
        """Exact Jacobians of forward_dynamics as a dict: 'Xdd_X', 'Xdd_Xd' (9x9), 'Xdd_Gamma' (9x6),
        'F_X', 'F_Xd' (6x9), 'F_Gamma' (6x6)."""
        a = [_vec(v, n, name).copy() for v, n, name in ((X, NX, "X"), (Xd, NX, "Xd"), (Gamma, NU, "Gamma"))]
        out = {"Xdd_X": np.zeros((NX, NX)), "Xdd_Xd": np.zeros((NX, NX)), "Xdd_Gamma": np.zeros((NX, NU)),
               "F_X": np.zeros((MAXROWS, NX)), "F_Xd": np.zeros((MAXROWS, NX)),
               "F_Gamma": np.zeros((MAXROWS, NU))}
        self._call(self._lib.b7_forward_dynamics_jac, _ptr(a[0]), _ptr(a[1]), _ptr(a[2]),
                   _kind(left, "contact_left"), _kind(right, "contact_right"),
                   *(_ptr(out[k]) for k in ("Xdd_X", "Xdd_Xd", "Xdd_Gamma", "F_X", "F_Xd", "F_Gamma")))
        return out

    def dynamics_terms_dir(self, X, Xd, dX, dXd, npoints=6):
        """Directional derivatives (dD (9x9), dH (9), dQ (9)) along (dX, dXd), by the exact central
        stencil of npoints (2, 4, 6, 8) along the chain-rule line of the trigonometry."""
        a = [_vec(v, NX, name).copy() for v, name in ((X, "X"), (Xd, "Xd"), (dX, "dX"), (dXd, "dXd"))]
        dD, dH, dQ = np.zeros((NX, NX)), np.zeros(NX), np.zeros(NX)
        self._call(self._lib.b7_dynamics_terms_dir, *(_ptr(v) for v in a), int(npoints), _ptr(dD), _ptr(dH),
                   _ptr(dQ))
        return dD, dH, dQ

    def contact_rows_dir(self, foot, kind, X, Xd, dX, dXd):
        """Directional derivatives (dA, dadot, dc) of contact_rows along (dX, dXd)."""
        a = [_vec(v, NX, name).copy() for v, name in ((X, "X"), (Xd, "Xd"), (dX, "dX"), (dXd, "dXd"))]
        A, ad, c = np.zeros((3, NX)), np.zeros(3), np.zeros(3)
        n = self._lib.b7_contact_rows_dir(self._mref, _foot(foot), _kind(kind, "kind"), *(_ptr(v) for v in a),
                                          _ptr(A), _ptr(ad), _ptr(c))
        return A[:n].copy(), ad[:n].copy(), c[:n].copy()

    GAIT_NV = 44     # values of gait_point: X, Xd, Xdd (9 each), Gamma (6), F (3), right heel/toe pos, vel (8)

    def gait_point(self, p, dp, ddp, jacobian=True, corner_rates=True):
        """The stance-flat point of a gait (left foot flat, ankle at (0, hp), q0 = 0) from p = q1..q6
        (rad), p' (rad/s), p'' (rad/s^2): (values (44,), Jacobian (44, 18) w.r.t. (p, p', p'') or
        None). values = X, Xd, Xdd (9 each), Gamma (6, N.m), F (3: FxL, FzL, MyL), right heel (x, z),
        toe (x, z) (m), heel velocity, toe velocity (m/s). Exact derivatives from the core's own terms
        (b7_gait_point); the corner velocities' rows are zero when corner_rates is False."""
        v, J = self.gait_points(np.reshape(p, (1, 6)), np.reshape(dp, (1, 6)), np.reshape(ddp, (1, 6)),
                                jacobian, corner_rates)
        return v[0], (J[0] if J is not None else None)

    def gait_points(self, P, dP, ddP, jacobian=True, corner_rates=True):
        """:meth:`gait_point` at n points at once (one call into the core): P, dP, ddP (n, 6) -> values
        (n, 44), Jacobians (n, 44, 18) or None. corner_rates: True (every point), False, or 'last'
        (the last point only)."""
        P, dP, ddP = self._gait_inputs(P, dP, ddP)
        n = P.shape[0]
        V = np.zeros((n, self.GAIT_NV))
        J = np.zeros((n, self.GAIT_NV, 18)) if jacobian else None
        cr = 2 if corner_rates == "last" else (1 if corner_rates else 0)
        st = self._lib.b7_gait_points(self._mref, n, P.ctypes.data, dP.ctypes.data, ddP.ctypes.data, cr,
                                      V.ctypes.data, J.ctypes.data if jacobian else None, self._reason, _REASON)
        self._gait_status(st)
        return V, J

    def gait_hessian(self, P, dP, ddP, nu, h=1e-7):
        """At each of n points the Hessian (n, 18, 18) in (p, p', p'') of nu_i . values_i (nu (n, 44)):
        forward differences (step h) of the exact Jacobian of :meth:`gait_point` (corner velocities
        excluded), the blocks that vanish (V is linear in p'', its slope a function of p) set to 0."""
        P, dP, ddP = self._gait_inputs(P, dP, ddP)
        n = P.shape[0]
        nu = np.ascontiguousarray(np.asarray(nu, dtype=float))
        if nu.shape != (n, self.GAIT_NV):
            raise ValueError(f"nu must have shape ({n}, {self.GAIT_NV}), got {nu.shape}")
        H = np.empty((n, 18, 18))
        st = self._lib.b7_gait_hessian(self._mref, n, P.ctypes.data, dP.ctypes.data, ddP.ctypes.data,
                                       nu.ctypes.data, float(h), H.ctypes.data, self._reason, _REASON)
        self._gait_status(st)
        return H

    def gait_touchdown(self, p, dp, ddp, jacobian=True):
        """The touchdown rows of a gait whose step ends at the stance-flat point (p, p', p'') (rad,
        rad/s, rad/s^2; as :meth:`gait_point`), unscaled (b7_gait_touchdown): right heel and toe -vz,
        -vz, vx, vx (m/s); heel and toe shares of the impulse onto the right foot flat, the left
        released (N.s); the left heel's and toe's z velocity after it (m/s); the normal impulses onto
        the right heel alone and the toe alone (N.s); the right ankle's x and z - hp (m); the
        relabelled post-impact rates on q1..q6 (rad/s). Returns (rows (18,), Jacobian (18, 18) with
        respect to (p, p', p'') or None), the derivatives exact."""
        P, dP, ddP = self._gait_inputs(p, dp, ddp)
        if P.shape[0] != 1:
            raise ValueError(f"gait_touchdown takes one point (6 values each), got {P.shape[0]}")
        rows = np.zeros(18)
        J = np.zeros((18, 18)) if jacobian else None
        st = self._lib.b7_gait_touchdown(self._mref, P.ctypes.data, dP.ctypes.data, ddP.ctypes.data, rows.ctypes.data,
                                         J.ctypes.data if jacobian else None, self._reason, _REASON)
        self._gait_status(st)
        return rows, J

    def gait_touchdown_hessian(self, p, dp, ddp, w, h=1e-7):
        """The Hessian (18, 18) in (p, p', p'') of w . rows of :meth:`gait_touchdown` (w (18,)):
        forward differences (step h) of the exact Jacobian along p, the blocks that vanish (the rows are
        linear in p' at fixed p and free of p'') set to 0."""
        P, dP, ddP = self._gait_inputs(p, dp, ddp)
        if P.shape[0] != 1:
            raise ValueError(f"gait_touchdown_hessian takes one point (6 values each), got {P.shape[0]}")
        w = np.ascontiguousarray(np.asarray(w, dtype=float))
        if w.shape != (18,):
            raise ValueError(f"w must have shape (18,), got {w.shape}")
        H = np.zeros((18, 18))
        st = self._lib.b7_gait_touchdown_hessian(self._mref, P.ctypes.data, dP.ctypes.data, ddP.ctypes.data,
                                                 w.ctypes.data, float(h), H.ctypes.data, self._reason, _REASON)
        self._gait_status(st)
        return H

    @staticmethod
    def _gait_inputs(P, dP, ddP):
        P, dP, ddP = (np.ascontiguousarray(np.asarray(a, dtype=float).reshape(-1, 6)) for a in (P, dP, ddP))
        n = P.shape[0]
        if dP.shape[0] != n or ddP.shape[0] != n:
            raise ValueError(f"P, dP, ddP must have the same number of rows, got {n}, {dP.shape[0]}, "
                             f"{ddP.shape[0]}")
        return P, dP, ddP

    def _gait_status(self, st):
        if st != 0:
            msg = self._reason.value.decode()
            if st == 2:
                raise ValueError(msg)
            raise CoreError(st, msg)

    def kinematics_dir(self, X, Xd, dX, dXd):
        """Directional derivative of every entry of kinematics() along (dX, dXd), same dict layout."""
        a = [_vec(v, NX, name).copy() for v, name in ((X, "X"), (Xd, "Xd"), (dX, "dX"), (dXd, "dXd"))]
        k = _Kinematics()
        self._call(self._lib.b7_kinematics_dir, *(_ptr(v) for v in a), C.byref(k))
        out = {name: np.array(getattr(k, name)) for name, _ in _Kinematics._fields_
               if name not in ("Ekin", "Epot")}
        out["Ekin"], out["Epot"] = k.Ekin, k.Epot
        return out

    def outputs_dir(self, X, Xd, Gamma, left, right, anchors, dX, dXd, dGamma, baumgarte=(0.0, 0.0)):
        """Directional derivatives of the continuous outputs in the mode (left, right) held at anchors
        (x, x): dict with 'Xdd', 'F', 'xCoP', 'constraint_error', 'indicators' (4) and every entry of
        kinematics(). baumgarte = (alpha 1/s, beta 1/s2): of the stabilised dynamics (Model Exchange)."""
        a = [_vec(v, n, name).copy() for v, n, name in ((X, NX, "X"), (Xd, NX, "Xd"), (Gamma, NU, "Gamma"),
                                                          (dX, NX, "dX"), (dXd, NX, "dXd"), (dGamma, NU, "dGamma"))]
        o, g = _Outputs(), np.zeros(4)
        self._call(self._lib.b7_outputs_dir, _ptr(a[0]), _ptr(a[1]), _ptr(a[2]),
                   C.byref(self._contacts(left, right, anchors)), float(baumgarte[0]), float(baumgarte[1]),
                   _ptr(a[3]), _ptr(a[4]), _ptr(a[5]), C.byref(o), _ptr(g))
        out = {name: np.array(getattr(o.kin, name)) for name, _ in _Kinematics._fields_
               if name not in ("Ekin", "Epot")}
        out.update({"Ekin": o.kin.Ekin, "Epot": o.kin.Epot, "Xdd": np.array(o.fd.Xdd), "F": np.array(o.fd.F),
                    "xCoP": np.array(o.xCoP), "constraint_error": o.constraint_error, "indicators": g})
        return out


class Simulator:
    """The core's integrator (DOPRI5 with projection onto the contacts), as the FMU runs it."""

    def __init__(self, core, X, Xd, left, right, t0=0.0, tolerance=None, max_step=None, contact_auto=False,
                 event_tolerance=None, Gamma=None):
        self.core = core
        lib = core._lib
        self.opts = _SimOptions()
        lib.b7_sim_options_default(C.byref(self.opts))
        if tolerance is not None:
            self.opts.tolerance = tolerance
        if max_step is not None:
            self.opts.max_step = max_step
        if event_tolerance is not None:
            self.opts.event_tol = event_tolerance
        self._s = _Sim()
        X, Xd = _vec(X, NX, "X"), _vec(Xd, NX, "Xd")
        corr = np.zeros(1)
        # with contact_auto, b7_sim_init checks that no free corner starts below the ground and selects
        # the mode at zero torques; it runs again once the torques are set (as in the FMU)
        self.opts.contact_auto = 1 if contact_auto else 0
        core._call(lib.b7_sim_init, C.byref(self._s), C.byref(self.opts), C.c_double(t0), _ptr(X),
                   _ptr(Xd), _kind(left, "contact_left"), _kind(right, "contact_right"), _ptr(corr))
        self.correction = float(corr[0])
        #: events of the run: list of dicts (time, foot, corner, what, impulse, ...)
        self.events = []
        self._log = _EventLog()
        if Gamma is not None:
            self.set_torques(Gamma)
        if contact_auto:
            self.resolve()

    def resolve(self, trigger=0):
        """The contact mode selection (and impact) at the current state, as at an event (trigger: the
        mask of the indicators that crossed, bit 2 foot + corner)."""
        ev = _Event()
        X, Xd = np.array(self._s.X), np.array(self._s.Xd)
        G = np.array(self._s.Gamma)
        self.core._call(self.core._lib.b7_contact_resolve, C.c_double(self._s.t), _ptr(X), _ptr(Xd), _ptr(G),
                        C.byref(self._s.ct), C.c_int(trigger), C.byref(ev))
        self._s.X[:] = X
        self._s.Xd[:] = Xd
        self._s.ind_valid = 0
        return ev

    @property
    def modes(self):
        return tuple(CONTACT_NAMES[k] for k in self._s.ct.kind)

    @property
    def slips(self):
        """The feet's slip states (0 sticking or free, +1 / -1 sliding forward / backward)."""
        return tuple(int(self._s.ct.slip[f]) if self._s.ct.kind[f] else 0 for f in range(2))

    @property
    def event_count(self):
        return self._s.event_count

    @property
    def last_event_time(self):
        return self._s.last_event_time

    @property
    def t(self):
        return self._s.t

    @property
    def X(self):
        return np.array(self._s.X)

    @property
    def Xd(self):
        return np.array(self._s.Xd)

    @property
    def anchors(self):
        return tuple(self._s.ct.anchor_x)

    def set_torques(self, Gamma):
        G = _vec(Gamma, NU, "Gamma")
        for i in range(NU):
            self._s.Gamma[i] = G[i]
        # (as in the FMU, the next step starts from the indicators the last one ended with: a torque
        # that turns a force negative at once is located at the start by the root finder)

    def set_contacts(self, left, right):
        imp = np.zeros(MAXROWS)
        self.core._call(self.core._lib.b7_sim_set_contacts, C.byref(self._s), C.byref(self.opts),
                        _kind(left, "contact_left"), _kind(right, "contact_right"), _ptr(imp))
        return imp

    def step(self, h):
        if not self.opts.contact_auto:
            self.core._call(self.core._lib.b7_sim_step, C.byref(self._s), C.byref(self.opts), C.c_double(h))
            return
        log = self._log
        try:
            self.core._call(self.core._lib.b7_sim_step_events, C.byref(self._s), C.byref(self.opts), C.c_double(h),
                            C.byref(log))
        finally:
            for e in log.ev[:log.n]:
                for c, (foot, corner) in enumerate(CORNERS):
                    if e.what[c]:
                        self.events.append({"time": e.t, "foot": foot, "corner": corner,
                                            "what": EVENT_WHAT[e.what[c]], "impulse": e.impulse_n[c],
                                            "before": tuple(CONTACT_NAMES[k] for k in e.before),
                                            "after": tuple(CONTACT_NAMES[k] for k in e.after),
                                            "policy": e.policy, "Ekin_before": e.Ekin_before,
                                            "Ekin_after": e.Ekin_after, "impulses": np.array(e.impulse)})
                for f, foot in enumerate(("left", "right")):
                    if e.slip_before[f] != e.slip_after[f] and e.before[f] == e.after[f]:
                        self.events.append({"time": e.t, "foot": foot, "corner": "sole",
                                            "what": "slip" if e.slip_after[f] else "stick", "impulse": 0.0,
                                            "before": tuple(CONTACT_NAMES[k] for k in e.before),
                                            "after": tuple(CONTACT_NAMES[k] for k in e.after),
                                            "policy": e.policy, "Ekin_before": e.Ekin_before,
                                            "Ekin_after": e.Ekin_after, "impulses": np.array(e.impulse),
                                            "slip": int(e.slip_after[f])})

    def outputs(self):
        o = _Outputs()
        self.core._call(self.core._lib.b7_sim_outputs, C.byref(self._s), C.byref(o))
        return {"Xdd": np.array(o.fd.Xdd), "F": np.array(o.fd.F), "redundant": bool(o.fd.redundant),
                "xCoP": np.array(o.xCoP), "contact_ok": tuple(bool(v) for v in o.contact_ok),
                "constraint_error": o.constraint_error, "Ekin": o.kin.Ekin, "Epot": o.kin.Epot,
                "th": np.array(o.kin.th), "dth": np.array(o.kin.dth), "slip": tuple(o.slip),
                "vslip": np.array(o.vslip)}
