"""Shared definitions of the gait package: the independent coordinates, the default limits, the
leg relabelling, the Bezier basis and the infeasibility error."""
from __future__ import annotations

from math import comb

import numpy as np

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

    def __reduce__(self):
        # picklable with its three arguments, so it crosses process boundaries (Dask workers, multiprocessing)
        return (type(self), (str(self), self.constraint, self.margins))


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


def one_blas_thread(fn):
    """Run ``fn`` with the BLAS libraries loaded in the process (numpy's, scipy's, IPOPT's) at one
    thread, restored after (threadpoolctl). The gait code's products and least squares are of small
    matrices, where a second BLAS thread only waits for a core: measured on 2 cores with another
    process busy, CK 0.6 m/s: 3.0 s wall, four least-squares fits of 0.24 s each, against 1.7 s with
    one thread (the fits then ~1 ms)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from threadpoolctl import threadpool_limits
        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)
    return wrapper


def default_starts(speed):
    """optimize's default initial step lengths (m) at a walking speed (m/s): d0 = 0.2 + 0.3 v (clipped to
    0.15..0.6 m), 0.8 d0 and 1.25 d0."""
    d0 = float(np.clip(0.2 + 0.3 * float(speed), 0.15, 0.6))
    return [d0, 0.8 * d0, 1.25 * d0]
