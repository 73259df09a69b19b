"""The gait problem on a coarse mesh (issue 16): where the cold starts and the libraries' continuations
look for the basin of the minimum before the fine mesh polishes it.

The coarse transcription (:func:`coarse_intervals`: 4 intervals, 6 for slow gaits; the same constraints
on its Gauss nodes and knots, no refinement between them) has the fine problem's basins but few of its local minima, at about a
third of the cost an iteration (measured: ~5 ms against ~15 ms at 12 intervals). A coarse minimum is
judged by IPOPT's convergence on its own points only: it is a start, not a gait; the fine solve from
it (:func:`biped7.gait.optimize` with ``guess=`` a :class:`Coarse`) checks every constraint on the
fine grid.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np

from .. import core as _core

COARSE = 4           # intervals of the coarse mesh
SLOW_PERIOD = 1.5    # s: a gait whose default start's period d0 / v is longer gets 6 intervals
COARSE_TOL = 1e-6    # IPOPT's tolerance there (a start for the fine solve, not a result)
COARSE_MAXITER = 120  # and its iterations: the converged coarse solves measured took 13-60 (cold starts
                      # at 0.2-2.5 m/s, continuations), a start that fails ran to 300 (a third of a
                      # library's exploration time)


def coarse_intervals(speed):
    """Intervals of the coarse mesh at a walking speed (m/s): 4, or 6 where the default start's period
    d0 / v exceeds SLOW_PERIOD (0.1 and 0.15 m/s: 2.3 and 1.6 s, 5-7 times the stance leg's time constant
    sqrt(L / g) = 0.3 s: the motion has more shape in a step). Measured: at 0.1 m/s the 4-interval
    minimum led the fine solve to CK 22.41 and RK 46.15, where 6 intervals lead to 13.55 and 31.12 (the
    fine mesh's own cold starts: 13.55 and 46.15); at 0.2-1.5 m/s 4 intervals reached the fine multi-start
    minima and 6 once did not (RK 1.5 m/s: 5592 against 2775)."""
    from .common import default_starts
    return 6 if default_starts(speed)[0] / float(speed) > SLOW_PERIOD else COARSE


@dataclass
class Coarse:
    """A minimum of the coarse problem: knee, speed (m/s), cost (the problem's cost on this mesh),
    ``z`` (T (s), then the free spline coefficients of :class:`~biped7.gait.transcription.SplineProblem`
    at ``intervals``), ``start`` (what it was solved from), IPOPT's iterations and evaluations, the
    CPU time (s). ``points``: phases the fine solve from it imposes its constraints at besides its own
    nodes and knots (a library puts the neighbouring speed's refinement points there: its dips between
    the points are where this speed's will be, so the fine solve needs fewer re-solves)."""
    knee: str
    speed: float
    cost: float
    z: np.ndarray
    intervals: int
    degree: int
    start: object = None
    n_iter: int = 0
    n_eval: int = 0
    cpu: float = 0.0
    history: list = field(default_factory=list)   # (a Gait's has the fine solves: none here)
    points: list = field(default_factory=list)    # extra constraint phases for the fine solve from it

    @property
    def period(self):
        return float(self.z[0])

    @property
    def step_length(self):
        return self.speed * float(self.z[0])

    def reference(self, s):
        """(q1..q6 at the phases s (n, 6),): the design, as :meth:`Gait.reference` gives it."""
        from .transcription import knots, periodic_coefficients, spline_basis
        t = knots(self.degree, self.intervals)
        nc = len(t) - self.degree - 1
        alpha = (periodic_coefficients(nc)[1] @ np.asarray(self.z[1:])).reshape(6, nc)
        return (spline_basis(t, self.degree, np.atleast_1d(np.asarray(s, float)), (0,))[0] @ alpha.T,)


class CoarseProblem:
    """The coarse problem of one (knee, speed): :meth:`solve` from a start, :meth:`bezier_start` a
    default (Bezier) start, :meth:`start_of` a start from another gait (coarse or fine)."""

    def __init__(self, knee, speed, params=None, limits=None, degree=5, nodes=3, cost="motor"):
        from .transcription import SplineProblem
        self.prob = SplineProblem(knee, speed, params, degree, limits, coarse_intervals(speed), nodes, cost)
        self._old = None
        self.knee, self.speed = knee, float(speed)

    def bezier_start(self, d):
        """z of the old optimiser's Bezier guess of step length d (m)."""
        from .problem import _Problem
        from .solve import _bezier_guess
        if self._old is None:
            p = self.prob
            self._old = _Problem(self.knee, self.speed, p.params, 5, p.limits, n_grid=3, n_quad=4)
        return self.prob.from_bezier(*_bezier_guess(self._old, float(d)))

    def start_of(self, g):
        """z from a :class:`Coarse` or a :class:`Gait` at another speed: its design in phase and its
        step length (so the period is d / v), as a continuation starts."""
        p = self.prob
        if isinstance(g, Coarse) and g.intervals == p.intervals and g.degree == p.degree:
            z = np.array(g.z, dtype=float, copy=True)
        else:
            from .solve import _fit
            z = _fit(p, lambda s: g.reference(s)[0], 1.0)
        z[0] = float(g.step_length) / self.speed
        return z

    def solve(self, z0, start, safety=1e-3, maxiter=COARSE_MAXITER):
        """One IPOPT solve from z0 (at most ``maxiter`` iterations): a :class:`Coarse`, or None where IPOPT
        did not converge (or the core refused the start)."""
        from .transcription import solve_ipopt
        cs = _time.process_time()
        p = self.prob
        p.set_points([])
        try:
            z, info = solve_ipopt(p, z0, safety=safety, tol=COARSE_TOL, max_iter=maxiter)
        except (_core.CoreError, ValueError):
            return None
        if int(info["status"]) not in (0, 1):
            return None
        return Coarse(self.knee, self.speed, float(p.cost_of(z)), np.array(z, copy=True), p.intervals, p.degree,
                      start, int(info["n_iter"]), int(info["n_eval"]), _time.process_time() - cs)
