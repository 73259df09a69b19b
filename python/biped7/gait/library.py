"""Gait libraries (issue 16 item 4): the minimum-torque gait of each speed by continuation (both ways),
:func:`library` for one knee, :func:`libraries` for both at once (two processes, each knee seeded with the
other's gaits)."""
from __future__ import annotations

import numpy as np

from .coarse import COARSE
from .common import GaitInfeasible, default_starts, one_blas_thread
from .result import Gait
from .solve import optimize

STEP = 0.05          # m/s: the default spacing of a library's speeds
FIRST = 0.1          # m/s: the default slowest speed
REL = 1e-6           # a gait replaces another only if cheaper by more than this (relative)
CHANGE = 1e-3        # ... and is carried on to its neighbours only if cheaper by more than this: smaller
                     # gains (the solver's polish, 1e-5 .. 2e-3) measured to carry nothing further
SKIP_ECHOES = True   # never re-solve a speed from a neighbour continued from its own present gait (False: the
                     # library before 2026-12-18 16:00, with CHANGE = REL; benchmarks/bench_library.py's peer)
BUMP = 1e-3          # a speed dearer than both neighbours by more than this (relative) is cold-started
COLD_BUMP_MAX = 1.0  # m/s: the fastest speed a fine-mesh bump is also cold-started at
FINE_BUMP = 5e-3     # on the fine mesh, a speed dearer than its neighbours' mean by more than this is
                     # solved from them again


def _cheaper(a, b):
    """The cheaper of two results (a Gait beats a GaitInfeasible; None loses to both)."""
    if a is None or isinstance(a, Exception):
        return b if b is not None else a
    if b is None or isinstance(b, Exception):
        return a
    return b if b.cost < a.cost * (1 - REL) else a


def _changed(old, new):
    """Whether ``new`` (the kept one of old and new) differs enough from ``old`` to be carried on."""
    if new is old:
        return False
    if old is None or isinstance(old, Exception):
        return True
    return new.cost < old.cost * (1 - CHANGE)


def _sweeps(out, vs, changed, moved, passes, solve, origin):
    """Sweeps down, up, down ... over the speeds vs: each speed re-solved from a neighbour in
    ``changed`` (the previous sweep's improvements) or ``moved`` (new gaits, spread both ways), the
    cheaper gait kept in ``out``; at most ``passes`` sweeps, ending when one changes nothing.
    ``origin``: speed -> (speed, gait) its kept gait was continued from; a neighbour whose gait was
    continued from this speed's present gait is not solved back from (that echo only repeats the
    solve: measured gains below 0.25 %, one IPOPT solve each)."""
    for k in range(passes):
        order = range(len(vs) - 1, -1, -1) if k % 2 == 0 else range(len(vs))
        step = 1 if k % 2 == 0 else -1                        # the neighbour we come from
        improved = set(moved) if k == 0 else set()
        for i in order:
            j = i + step
            if not (0 <= j < len(vs)) or vs[j] not in changed | improved:
                continue
            src = out[vs[j]]
            if isinstance(src, Exception):
                continue
            o = origin.get(vs[j])
            if SKIP_ECHOES and o is not None and o[0] == vs[i] and o[1] is out[vs[i]]:
                continue                                      # an echo: vs[j] came from this very gait
            _keep(out, vs[i], solve(vs[i], src), improved, origin, (vs[j], src))
        if k == 0 and moved:
            improved |= moved                                 # the next sweep carries them the other way
        changed = improved
        if not changed:
            break


@one_blas_thread
def library(knee, speeds=None, *, params=None, limits=None, anchors=None, passes=3, seeds=None, progress=True,
            **options):
    """The minimum-torque gait of each walking speed, by continuation from both neighbours and an anchor.

    The problem has local minima, and a continuation in one direction can follow a dearer branch for
    many speeds (CK continued upwards from 0.1 m/s: 23.1 at 0.2 m/s against the minimum 8.9). So the
    library explores (steps 1-4) on the coarse mesh of :mod:`biped7.gait.coarse` (4 intervals, 6 for
    slow gaits; a solve there costs ~0.1 s), where the mesh asked (``intervals``, default 12) is finer,
    then solves each speed once on that mesh from its coarse minimum (step 5); on a mesh of at most 6
    intervals (or with ``starts=``) steps 1-4 are :func:`optimize` itself and there is no step 5:

    1. upward pass: each speed from the gait of the next slower one (the default starts if that fails);
    2. anchors: a cold :func:`optimize` (several starts, the cheapest kept) at each anchor speed, kept
       where it is cheaper; seeds (``seeds=``): each seeded speed also solved from its seed;
    3. sweeps downwards and upwards: each speed is re-solved from a neighbour whose gait changed in the
       previous sweep by more than 0.1 % (``CHANGE``), and keeps the cheaper gait; at most ``passes``
       sweeps, ending when none changes so (smaller gains are kept, not carried on: measured on
       0.1-0.6 m/s, the third sweep's gains were all below 1e-4);
    4. a speed still dearer than both neighbours (a bump in cost against speed) is cold-started too,
       and a cheaper gait found so is swept both ways as in 3;
    5. each speed, upwards, solved on the asked mesh from its coarse minimum, with the constraint
       points where the slower speed's gait has an active constraint; then a speed dearer than the
       mean of its neighbours (a bump: the cost is convex in the speed where it rises) is solved from
       both neighbours' gaits and cold as well, the cheapest kept. Open-ended, the speeds go on
       upwards from the fastest fine gait while the fine mesh finds one.

    At the end of step 4 no speed is dearer (by more than 0.1 %) than the continuation of its
    neighbours, and each anchor speed is at least as cheap as a cold start. :func:`libraries` builds the
    libraries of both knees at once (two processes).

    Parameters
    ----------
    knee : 'CK' or 'RK'
    speeds : sequence of float, optional
        Walking speeds (m/s, > 0). Default: 0.1, 0.15, ... up to the fastest feasible one (the
        upward pass stops at the first speed without a gait, which it keeps as its GaitInfeasible).
    params, limits : dict, optional
        As :func:`biped7.gait.optimize`.
    anchors : sequence of float, optional
        Speeds (m/s, among ``speeds``) cold-started as well. Default: the middle and the fastest speed
        with a gait of the upward pass (if it found three or more); ``[]``: none.
    passes : int
        Most sweeps after the anchors (0: the upward pass only, as before).
    seeds : dict, optional
        speed (m/s) -> :class:`Gait` (e.g. another knee's library at the same speeds): each speed of
        the library that has a seed is also solved from it (step 2), the cheaper gait kept. Seeds at
        speeds not in the library, and entries that are not gaits, are ignored.
    progress : bool
        A tqdm progress bar over the solves.
    **options
        Passed to :func:`optimize` (e.g. intervals, nodes).

    Returns
    -------
    dict
        speed -> :class:`Gait`, or the :class:`GaitInfeasible` raised for a speed that has none
        (its message names the limit that stops it and what to relax), in increasing speed.
    """
    if "guess" in options:
        raise ValueError("guess: library() chooses each speed's start itself (continuation)")
    if not (isinstance(passes, (int, np.integer)) and not isinstance(passes, bool) and passes >= 0):
        raise ValueError(f"passes: {passes!r} is not a whole number >= 0")
    seeds = _check_seeds(seeds)
    open_ended = speeds is None
    todo = _speed_list(speeds)
    if anchors is not None:
        anchors = [round(float(a), 10) for a in np.atleast_1d(np.asarray(anchors, dtype=float))]
        if not open_ended:
            for a in anchors:
                if a not in todo:
                    raise ValueError(f"anchors: {a!r} m/s is not one of the speeds {todo}")
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=None, desc=f"gait library {knee}", unit="solve")
    try:
        solve = _Solver(knee, params, limits, options, bar)
        out = _explore(todo, open_ended, anchors, passes, seeds, solve)
        if solve.coarse:
            out = _polish(knee, out, params, limits, options, bar, open_ended)
    finally:
        if bar is not None:
            bar.close()
    return out


def _coarse_level(options):
    """Whether a library of these optimize options explores on the coarse mesh (its fine mesh is finer)."""
    # (a mesh of 6 intervals or fewer is near the coarse one already: explored on itself)
    return options.get("method", "ipopt") == "ipopt" and int(options.get("intervals", 12)) > COARSE + 2 \
        and options.get("starts") is None


class _Solver:
    """solve(v, guess) of a library's exploration -> a start's result or the GaitInfeasible: on the
    coarse mesh (:mod:`.coarse`: a :class:`Coarse`, continued from ``guess``, a Coarse or a Gait, or
    from the default starts) where the library's mesh is finer, else :func:`optimize` itself."""

    def __init__(self, knee, params, limits, options, bar):
        self.knee, self.params, self.limits, self.options, self.bar = knee, params, limits, options, bar
        self.coarse = _coarse_level(options)
        self._probs = {}

    def _problem(self, v):
        from .coarse import CoarseProblem
        if v not in self._probs:
            o = self.options
            self._probs[v] = CoarseProblem(self.knee, v, self.params, self.limits, o.get("degree") or 5,
                                           o.get("nodes", 3), o.get("cost", "motor"))
        return self._probs[v]

    def __call__(self, v, guess):
        if self.coarse:
            g = self._coarse(v, guess)
        else:
            try:
                g = optimize(self.knee, v, params=self.params, limits=self.limits, guess=guess, **self.options)
            except GaitInfeasible as e:
                g = e
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"{v:.2f} m/s")
        return g

    def _coarse(self, v, guess):
        cp = self._problem(v)
        safety = self.options.get("safety") or 1e-3
        if guess is not None:
            c = cp.solve(cp.start_of(guess), "guess", safety)
            if c is not None:
                return c
        found = [cp.solve(cp.bezier_start(d), d, safety) for d in default_starts(v)]
        found = [c for c in found if c is not None]
        if not found:
            return GaitInfeasible(f"no {self.knee} gait at {v} m/s: no start converged on the coarse mesh", "coarse",
                                  {})
        return min(found, key=lambda c: c.cost)


def _explore(todo, open_ended, anchors, passes, seeds, solve):
    """Steps 1-4 of :func:`library` with ``solve``: speed -> its cheapest start (Gait or Coarse) or the
    GaitInfeasible."""
    out, prev, origin = {}, None, {}
    for v in todo:                                            # 1. upward pass
        out[v] = g = solve(v, None if prev is None else prev[1])
        origin[v] = prev
        if isinstance(g, GaitInfeasible):
            if open_ended:
                break
        else:
            prev = (v, g)
    vs = list(out)
    ok = [v for v in vs if not isinstance(out[v], Exception)]
    if anchors is None:
        anchors = sorted({ok[len(ok) // 2], ok[-1]}) if len(ok) >= 3 else []
    moved = set()
    for a in anchors:                                         # 2. cold starts at the anchors
        if a in out:
            _keep(out, a, solve(a, None), moved, origin)
    for v in vs:                                              # ... and the seeds
        if v in seeds:
            _keep(out, v, solve(v, seeds[v]), moved, origin)
    _finish(out, vs, moved, anchors, passes, solve, True, origin)
    return out


def _polish(knee, coarse, params, limits, options, bar=None, open_ended=False):
    """The fine gait of each speed of an exploration on the coarse mesh: :func:`optimize` from its
    coarse minimum (its default starts if that fails), in increasing speed, each with the slower speed's
    refinement points; a speed without a coarse minimum is solved from the fine gait of the next slower
    speed alone, so that its GaitInfeasible names the fine problem's limit. Then each speed dearer than
    the mean of its neighbours (by ``FINE_BUMP``) is solved from their fine gaits too (and cold up to
    ``COLD_BUMP_MAX``), the cheaper kept: the coarse minima's
    order is not always the fine ones' (CK 0.15 m/s: the cheapest coarse minimum of the exploration led
    to 30.67, the neighbours' fine gaits to 28.67, a cold start to 19.72)."""
    # (measured too: continuing each speed on the fine mesh from the fine gait of the neighbour its coarse
    # minimum was continued from, where there is one: the same gaits and the same time, CK 0.1-2.5 m/s
    # 65-69 s CPU either way; the simpler rule kept)
    from dataclasses import replace
    out, prev = {}, None
    for v, c in coarse.items():
        alone = isinstance(c, Exception) and prev is not None   # no coarse minimum: the slower fine gait only
        if alone:
            c = prev
        elif prev is not None:                    # the slower speed's refinement points
            h = [e for e in prev.history if "points" in e]
            c = replace(c, points=h[-1]["points"] if h else [])
        out[v] = g = _fine_one(knee, v, c, params, limits, options, not alone)
        if bar is not None:
            bar.update(1)
        if isinstance(g, Gait):
            prev = g
    if open_ended:
        _extend(knee, out, params, limits, options, bar)
    vs = list(out)

    def bump(i):
        """Dearer than the mean of its neighbours by FINE_BUMP (the cost is convex in the speed where it
        rises, ~v^3; measured CK 0.95 m/s: 609 between 433 and 613)."""
        c = [getattr(out[vs[i + d]], "cost", None) for d in (-1, 0, 1)]
        return None not in c and c[1] > 0.5 * (c[0] + c[2]) * (1 + FINE_BUMP)

    for i in range(1, len(vs) - 1):
        # from the neighbours' gaits, then (still a bump) a cold start: measured useful at the slow end
        # (CK 0.15 m/s: 19.72 against 28.67 from the neighbours), dear and far off fast (CK 1.7 m/s:
        # 5188 against 3184; 2.3 m/s: 7767 against 7572)
        for guess in (out[vs[i - 1]], out[vs[i + 1]], None):
            if not bump(i) or (guess is None and vs[i] > COLD_BUMP_MAX):
                break
            out[vs[i]] = _cheaper(out[vs[i]], _fine_one(knee, vs[i], guess, params, limits, options))
            if bar is not None:
                bar.update(1)
    return out


def _extend(knee, out, params, limits, options, bar=None):
    """An open-ended library whose fastest speed has a fine gait (the fine mesh walks where the coarse
    one stopped, or a seed found one there: CK 2.55 m/s) goes on upwards, each speed from the gait of the
    one before alone, until the first without a gait."""
    while out and isinstance(out[max(out)], Gait):
        v = round(max(out) + STEP, 10)
        out[v] = _fine_one(knee, v, out[max(out)], params, limits, options, False)
        if bar is not None:
            bar.update(1)
    return out


def _fine_one(knee, v, guess, params, limits, options, fallback=True):
    """optimize(knee, v, guess=guess) in this process, or the GaitInfeasible it raises (``fallback``
    False: from the guess alone, no default starts if it fails)."""
    try:
        return optimize(knee, v, params=params, limits=limits, guess=guess, workers=1, _fallback=fallback,
                        **options)
    except GaitInfeasible as e:
        return e


def _keep(out, v, g, moved, origin, src=None):
    """Keep the cheaper of out[v] and g (g solved from ``src`` = (speed, gait), None: a cold start or
    a seed); a change beyond CHANGE joins ``moved`` (to be carried on)."""
    new = _cheaper(out[v], g)
    if _changed(out[v], new):
        moved.add(v)
    if new is not out[v]:
        origin[v] = src
    out[v] = new


def _finish(out, vs, moved, anchors, passes, solve, first_all, origin):
    """Steps 3 and 4 of :func:`library`: the sweeps, then the cold starts at bumps and their sweeps."""
    _sweeps(out, vs, set(vs) if first_all else set(), moved, passes, solve, origin)
    if passes:
        moved = set()
        for i in range(1, len(vs) - 1):
            c = [getattr(out[vs[i + d]], "cost", None) for d in (-1, 0, 1)]
            if None not in c and vs[i] not in anchors and c[1] > max(c[0], c[2]) * (1 + BUMP):
                _keep(out, vs[i], solve(vs[i], None), moved, origin)
        if moved:
            _sweeps(out, vs, set(), moved, passes, solve, origin)


def _speed_list(speeds):
    """The sorted, rounded speeds of a request (None: 0.1 m/s upwards in steps of 0.05)."""
    if speeds is None:
        return [round(float(v), 10) for v in FIRST + STEP * np.arange(200)]
    try:
        todo = list(np.atleast_1d(np.asarray(speeds, dtype=float)))
    except (TypeError, ValueError):
        raise ValueError(f"speeds = {speeds!r}: must be a sequence of speeds (m/s)") from None
    if not todo:
        raise ValueError("speeds = []: give at least one speed (m/s), or None for 0.1 m/s upwards")
    for v in todo:
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"speeds: {v!r} is not a positive speed (m/s)")
    return [round(float(v), 10) for v in sorted(set(todo))]


def _check_seeds(seeds):
    """seeds -> dict rounded speed -> Gait (entries that are not gaits, e.g. a GaitInfeasible, dropped)."""
    if seeds is None:
        return {}
    if not isinstance(seeds, dict):
        raise ValueError(f"seeds = {type(seeds).__name__}: must be a dict speed (m/s) -> Gait, e.g. a library")
    out = {}
    for v, g in seeds.items():
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"seeds: key {v!r} is not a speed (m/s)") from None
        if not (np.isfinite(x) and x > 0):
            raise ValueError(f"seeds: key {v!r} is not a positive speed (m/s)")
        if isinstance(g, Gait):
            out[round(x, 10)] = g
        elif not isinstance(g, Exception):
            raise ValueError(f"seeds[{v!r}] = {type(g).__name__}: must be a Gait (or a GaitInfeasible, ignored)")
    return out


@one_blas_thread
def _explore_lib(knee, todo, open_ended, params, limits, anchors, passes, options):
    """A knee's exploration (:func:`_explore`, on the coarse mesh where the options' mesh is finer)."""
    return _explore(todo, open_ended, anchors, passes, {}, _Solver(knee, params, limits, options, None))


@one_blas_thread
def _reseed(knee, lib, seeds, params, limits, passes, options, fine=False, open_ended=False):
    """A library improved by seeds (another knee's results on the same mesh): each seeded speed solved
    from its seed, kept where cheaper, and a change carried on by the sweeps and bump starts of
    :func:`library`; ``fine``: the seeds and the library are fine gaits (solved on the asked mesh, a
    seed alone, no default starts if it fails; ``open_ended``: then :func:`_extend`), else as the
    library's exploration solves. (Measured and not kept: seeding only the speeds where the coarse solve
    from the seed's coarse minimum ends in another minimum than this knee's own: 106.6 s against 172 s
    wall for both knees' whole range, but in the 0.1-0.6 m/s library it skipped RK 0.6 m/s, 161.35
    against 154.19.)"""
    out = dict(lib)
    vs = list(out)
    if fine:
        def solve(v, guess):
            return _fine_one(knee, v, guess, params, limits, options, guess is None)
    else:
        solve = _Solver(knee, params, limits, options, None)
    moved, origin = set(), {}
    for v in vs:
        if v in seeds:
            _keep(out, v, solve(v, seeds[v]), moved, origin)
    if moved:
        _finish(out, vs, moved, [], passes, solve, False, origin)
    if fine and open_ended:
        _extend(knee, out, params, limits, options)
    return out


_polish = one_blas_thread(_polish)


def libraries(knees=("CK", "RK"), speeds=None, *, params=None, limits=None, anchors=None, passes=3, cross=True,
              workers=2, progress=True, **options):
    """The gait libraries of several knees at once: :func:`library` of each knee in its own process
    (``workers`` at a time), then, with ``cross``, each knee's library seeded with the other knees'
    gaits at the same speeds (``seeds=``; in parallel too), the cheaper gait kept and carried on.

    Parameters
    ----------
    knees : sequence of 'CK' / 'RK'
        Distinct knees (default both).
    speeds, params, limits, anchors, passes, **options
        As :func:`library`, the same for every knee.
    cross : bool
        Seed each knee's gaits with the other knees' (the motions of the two knees are alike; RK's
        continuation can end in a dearer minimum than the one reached from CK's gait).
    workers : int
        Processes (>= 1; 1: everything in this process, one knee after the other).
    progress : bool
        A tqdm bar over the knees' libraries.

    Returns
    -------
    dict
        knee -> library (speed -> :class:`Gait` or :class:`GaitInfeasible`, as :func:`library`).
    """
    knees = list(knees) if not isinstance(knees, str) else [knees]
    if not knees or len(set(knees)) != len(knees) or any(k not in ("CK", "RK") for k in knees):
        raise ValueError(f"knees = {knees!r}: must be distinct 'CK' / 'RK'")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers = {workers!r}: must be an integer >= 1")
    if "guess" in options or "seeds" in options:
        raise ValueError("guess/seeds: libraries() chooses each speed's start itself")
    _speed_list(speeds)                                       # bad speeds fail here, before any process starts

    def others(libs, k):
        seeds = {}
        for o in knees:
            if o != k:
                for v, g in libs[o].items():
                    if not isinstance(g, Exception) and (v not in seeds or g.cost < seeds[v].cost):
                        seeds[v] = g
        return seeds

    todo, open_ended = _speed_list(speeds), speeds is None
    coarse = _coarse_level(options)
    stages = [(_explore_lib, lambda k, libs: (k, todo, open_ended, params, limits, anchors, passes, options))]
    if coarse:
        stages.append((_polish, lambda k, libs: (k, libs[k], params, limits, options, None, open_ended)))
    if cross and len(knees) > 1:
        # the other knee's fine gaits (on the coarse mesh the seeds found no more: the fine minima they
        # lead to are what differs, measured RK 0.6 m/s 154.17 from CK's fine gait against 161.35)
        stages.append((_reseed, lambda k, libs: (k, libs[k], others(libs, k), params, limits, passes, options,
                                                 coarse, open_ended)))
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(knees) * len(stages), desc="gait libraries", unit="stage")
    try:
        libs = {}
        if workers == 1 or len(knees) == 1:
            for fn, args in stages:
                libs = _stage(fn, args, knees, libs, None, bar)
            return libs
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        # fork where there is one (Linux): the workers start at once with biped7 loaded, and a script that
        # calls this without an ``if __name__ == "__main__"`` guard is not re-run in them (spawn would)
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(knees)), mp_context=ctx) as ex:
            for fn, args in stages:
                libs = _stage(fn, args, knees, libs, ex, bar)
        return libs
    finally:
        if bar is not None:
            bar.close()


def _stage(fn, args, knees, libs, ex, bar):
    """One stage of :func:`libraries` for every knee: fn(*args(knee, libs)), in the pool ``ex`` (None:
    here, one knee after the other) -> knee -> its library."""
    out = {}
    if ex is None:
        for k in knees:
            out[k] = fn(*args(k, libs))
            if bar is not None:
                bar.update(1)
        return out
    fut = {k: ex.submit(fn, *args(k, libs)) for k in knees}
    for k in knees:
        out[k] = fut[k].result()
        if bar is not None:
            bar.update(1)
    return out


def fastest(lib):
    """(fastest speed with a gait, the GaitInfeasible of the next speed or None) of a library."""
    ok = [v for v, g in lib.items() if not isinstance(g, Exception)]
    bad = [v for v, g in lib.items() if isinstance(g, Exception) and (not ok or v > max(ok))]
    return (max(ok) if ok else None), (lib[min(bad)] if bad else None)
