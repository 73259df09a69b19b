"""The gait object (:class:`Gait`): the designed step, its samples, and saving/loading it."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, fields

import numpy as np

from .. import core as _core

FORMAT_VERSION = 2
# the Gait fields stored as arrays of the .npz; every other field goes into its JSON member "meta"
_ARRAYS = ("peak_torques", "time", "X", "Xd", "Xdd", "Gamma", "F", "alpha", "knots")
_READS = (1, 2)      # format versions load() reads (1: Bezier gaits, before the knots member)

@dataclass
class Gait:
    """A periodic gait: one single support step on the left foot, ending with the right foot's
    impact (the legs then swap roles).

    Attributes (SI units): knee, speed (m/s), step_length d (m), period T (s), cost
    (integral Gamma^T Gamma dt / d, N^2.m^2.s/m), cost_of_transport (integral sum |Gamma_i dth_i| dt
    / (M g d)), peak_torques (6, N.m), time (n, 0..T), X, Xd, Xdd (n, 9), Gamma (n, 6), F (n, 3: the
    stance foot's Fx, Fz, My), start (dict of FMU start values at t = 0), margins (name -> smallest
    slack, >= 0 when met), impact (dict of :func:`consistent_impact`), degree, alpha and knots: the
    design q1..q6 as a B-spline of that degree in s = t/T with the clamped knot vector ``knots`` and the
    coefficients ``alpha`` (6, n); a Bezier design of degree M (``method='slsqp-bezier'``) is the case
    knots = M+1 zeros and M+1 ones, alpha its Bezier coefficients (6, M+1). method, solve_time (s),
    params, limits; objective ('motor' or 'joint': the minimised cost, whose value ``cost`` is) and costs
    (both, N^2.m^2.s/m; 'joint' refers the knee torques to the joint, c Gamma2, c Gamma5).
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
    knots: np.ndarray = None
    objective: str = "motor"
    costs: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.knots is None:      # a Bezier design: the B-spline without interior knots
            self.knots = np.concatenate([np.zeros(self.degree + 1), np.ones(self.degree + 1)])

    def _spline(self):
        from scipy.interpolate import BSpline
        return BSpline(np.asarray(self.knots, dtype=float), np.asarray(self.alpha, dtype=float).T, int(self.degree),
                       extrapolate=True)

    def sample(self, n=None, s=None):
        """Re-sample the designed motion: (time, X, Xd, Xdd, Gamma, F) at n equally spaced phases
        (or at the phases s in [0, 1])."""
        s = np.linspace(0.0, 1.0, n) if s is None else np.asarray(s, dtype=float)
        p, dp, ddp = self.reference(s)
        V, _ = _core.Core(self.knee, self.params).gait_points(p, dp, ddp, jacobian=False)
        return s * self.period, V[:, 0:9], V[:, 9:18], V[:, 18:27], V[:, 27:33], V[:, 33:36]

    def reference(self, s):
        """The designed independent coordinates p = q1..q6 of the stance-flat mode at phases s = t/T
        (scalar or array; past 1 the design is extrapolated): (p, p', p'') in rad, rad/s, rad/s^2,
        each (6,) for a scalar s, else (len(s), 6). The controllers and the orbit analysis read the
        design through this (and :meth:`sample`) only, whatever the gait's representation."""
        ss = np.atleast_1d(np.asarray(s, dtype=float))
        b = self._spline()
        T = self.period
        out = (b(ss), b.derivative(1)(ss) / T, b.derivative(2)(ss) / T ** 2)
        return tuple(o[0] for o in out) if np.ndim(s) == 0 else out

    def result(self, n=None):
        """The designed step as a numpy structured array with the columns of a :func:`biped7.simulate`
        result that describe it (time, q0..zH, dq0..dzH, ddq0..ddzH, Gamma1..6, FxL FzL MyL (FxR..
        zero), xCoPL, th1..th6, dth1..dth6, the sole corners, knees and ankles, xCoM zCoM, xCoMTrunk
        zCoMTrunk): plotting helpers (biped7.plotting.StickFigure) take it."""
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
                    "xCoM", "zCoM", "xCoMTrunk", "zCoMTrunk"]
                 + [f"{a}{pt}{sd}" for pt in ("Knee", "Ankle") for sd in "LR" for a in "xz"])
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
                for pt, key in (("Heel", "heel"), ("Toe", "toe"), ("Knee", "knee"), ("Ankle", "ankle")):
                    out["x" + pt + sd][j], out["z" + pt + sd][j] = k[key][f]
            out["xCoM"][j], out["zCoM"][j] = k["com"]
            out["xCoMTrunk"][j], out["zCoMTrunk"][j] = k["com_trunk"]
        return out

    def save(self, path):
        """Write the gait to ``path`` (a NumPy ``.npz`` archive; the suffix is added if missing).

        Format (version :data:`FORMAT_VERSION`): one array member per array field (``time`` (n, s),
        ``X`` ``Xd`` ``Xdd`` (n, 9), ``Gamma`` (n, 6), ``F`` (n, 3), ``alpha`` (6, n_coef), ``knots``
        (n_coef + degree + 1; version 2), ``peak_torques`` (6)), and a member ``meta``: a JSON text with ``format_version`` and every other field (knee,
        speed, step_length, period, cost, start, margins, impact, params, limits, ...). No pickled
        objects: :func:`load` reads it with ``allow_pickle=False``. Returns the path written.
        """
        import os
        path = os.fspath(path)
        if not path.endswith(".npz"):
            path += ".npz"
        meta = {f.name: _encode(getattr(self, f.name)) for f in fields(self) if f.name not in _ARRAYS}
        meta["format_version"] = FORMAT_VERSION
        arrays = {k: np.asarray(getattr(self, k), dtype=float) for k in _ARRAYS}
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)     # the folder, if missing
        np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
        return path

    def summary(self):
        """One line: speed, d, T, C, cost of transport and peak torques."""
        pk = " ".join(f"{v:.1f}" for v in self.peak_torques)
        return (f"{self.knee} v={self.speed:.2f} m/s d={self.step_length:.3f} m T={self.period:.3f} s "
                f"C={self.cost:.1f} N^2m^2s/m CoT={self.cost_of_transport:.3f} peak |Gamma|=[{pk}] N.m")


def load(path):
    """The :class:`Gait` saved by :meth:`Gait.save` at ``path`` (a ``.npz`` archive).

    Raises ``ValueError`` naming the file and the problem when it is not a saved gait, or of another
    format version.
    """
    import os
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            members = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a saved gait (.npz): {e}") from None
    missing = [k for k in ("meta",) + _ARRAYS if k not in members and k != "knots"]
    if missing:
        raise ValueError(f"{path}: not a saved gait: missing member(s) {', '.join(missing)}")
    try:
        meta = json.loads(str(members["meta"]))
    except ValueError as e:
        raise ValueError(f"{path}: the gait's meta member is not valid JSON: {e}") from None
    version = meta.pop("format_version", None)
    if version not in _READS:
        raise ValueError(f"{path}: gait format_version = {version!r}; this biped7 reads "
                         f"{', '.join(map(str, _READS))}")
    if version >= 2 and "knots" not in members:
        raise ValueError(f"{path}: not a saved gait: missing member(s) knots")
    names = {f.name for f in fields(Gait)}
    unknown = sorted(set(meta) - names)
    if unknown:
        raise ValueError(f"{path}: unknown gait field(s) {', '.join(unknown)}")
    kw = {k: _decode(v) for k, v in meta.items()}
    kw.update({k: np.array(members[k], dtype=float) for k in _ARRAYS if k in members})
    try:
        return Gait(**kw)
    except TypeError as e:
        raise ValueError(f"{path}: incomplete gait: {e}") from None


def _encode(o):
    """JSON-able form of a field: arrays, tuples and dicts with non-string keys tagged."""
    if isinstance(o, np.ndarray):
        return {"__array__": o.tolist()}
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, tuple):
        return {"__tuple__": [_encode(v) for v in o]}
    if isinstance(o, list):
        return [_encode(v) for v in o]
    if isinstance(o, dict):
        if all(isinstance(k, str) for k in o):
            return {k: _encode(v) for k, v in o.items()}
        return {"__items__": [[_encode(k), _encode(v)] for k, v in o.items()]}
    return o


def _decode(o):
    if isinstance(o, list):
        return [_decode(v) for v in o]
    if isinstance(o, dict):
        if set(o) == {"__array__"}:
            return np.array(o["__array__"], dtype=float)
        if set(o) == {"__tuple__"}:
            return tuple(_decode(v) for v in o["__tuple__"])
        if set(o) == {"__items__"}:
            return {_decode(k): _decode(v) for k, v in o["__items__"]}
        return {k: _decode(v) for k, v in o.items()}
    return o
