"""Gait libraries (issue 16 item 4): the minimum-torque gait of each speed by continuation (both ways)."""
from __future__ import annotations

import numpy as np

from .common import GaitInfeasible
from .solve import optimize

STEP = 0.05          # m/s: the default spacing of a library's speeds
FIRST = 0.1          # m/s: the default slowest speed
REL = 1e-6           # a gait replaces another only if cheaper by more than this (relative)
BUMP = 1e-3          # a speed dearer than both neighbours by more than this (relative) is cold-started


def _cheaper(a, b):
    """The cheaper of two results (a Gait beats a GaitInfeasible; None loses to both)."""
    if a is None or isinstance(a, Exception):
        return b if b is not None else a
    if b is None or isinstance(b, Exception):
        return a
    return b if b.cost < a.cost * (1 - REL) else a


def _sweeps(out, vs, changed, moved, passes, solve):
    """Sweeps down, up, down ... over the speeds vs: each speed re-solved from a neighbour in
    ``changed`` (the previous sweep's improvements) or ``moved`` (new gaits, spread both ways), the
    cheaper gait kept in ``out``; at most ``passes`` sweeps, ending when one improves nothing."""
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
            g = _cheaper(out[vs[i]], solve(vs[i], src))
            if g is not out[vs[i]]:
                out[vs[i]] = g
                improved.add(vs[i])
        if k == 0 and moved:
            improved |= moved                                 # the next sweep carries them the other way
        changed = improved
        if not changed:
            break


def library(knee, speeds=None, *, params=None, limits=None, anchors=None, passes=3, progress=True, **options):
    """The minimum-torque gait of each walking speed, by continuation from both neighbours and an anchor.

    The problem has local minima, and a continuation in one direction can follow a dearer branch for
    many speeds (CK continued upwards from 0.1 m/s: 23.1 at 0.2 m/s against the minimum 8.9). So:

    1. upward pass: each speed from the gait of the next slower one (the default starts if that fails);
    2. anchors: a cold :func:`optimize` (several starts, the cheapest kept) at each anchor speed, kept
       where it is cheaper;
    3. sweeps downwards and upwards: each speed is re-solved from a neighbour whose gait changed in the
       previous sweep, and keeps the cheaper gait; at most ``passes`` sweeps, ending when none improves;
    4. a speed still dearer than both neighbours (a bump in cost against speed) is cold-started too,
       and a cheaper gait found so is swept both ways as in 3.

    At the end no speed's gait is dearer (by more than 1e-6 relative) than the continuation of its
    neighbours' gaits, and each anchor speed is at least as cheap as a cold start.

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
    if not (isinstance(passes, (int, np.integer)) and passes >= 0):
        raise ValueError(f"passes: {passes!r} is not a whole number >= 0")
    open_ended = speeds is None
    if open_ended:
        todo = list(FIRST + STEP * np.arange(200))
    else:
        todo = list(np.atleast_1d(np.asarray(speeds, dtype=float)))
        if not todo:
            raise ValueError("speeds = []: give at least one speed (m/s), or None for 0.1 m/s upwards")
        for v in todo:
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"speeds: {v!r} is not a positive speed (m/s)")
        todo = sorted(set(todo))
    todo = [round(float(v), 10) for v in todo]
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

    def solve(v, guess):
        try:
            g = optimize(knee, v, params=params, limits=limits, guess=guess, **options)
        except GaitInfeasible as e:
            g = e
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{v:.2f} m/s")
        return g

    out, prev = {}, None
    try:
        for v in todo:                                        # 1. upward pass
            out[v] = g = solve(v, prev)
            if isinstance(g, GaitInfeasible):
                if open_ended:
                    break
            else:
                prev = g
        vs = list(out)
        ok = [v for v in vs if not isinstance(out[v], Exception)]
        if anchors is None:
            anchors = sorted({ok[len(ok) // 2], ok[-1]}) if len(ok) >= 3 else []
        moved = set()
        for a in anchors:                                     # 2. cold starts at the anchors
            if a in out:
                g = _cheaper(out[a], solve(a, None))
                if g is not out[a]:
                    out[a] = g
                    moved.add(a)
        _sweeps(out, vs, set(vs), moved, passes, solve)      # 3. (the first sweep tries every speed)
        if passes:                                            # 4. a bump: dearer than both neighbours
            moved = set()
            for i in range(1, len(vs) - 1):
                c = [getattr(out[vs[i + d]], "cost", None) for d in (-1, 0, 1)]
                if None not in c and vs[i] not in anchors and c[1] > max(c[0], c[2]) * (1 + BUMP):
                    g = _cheaper(out[vs[i]], solve(vs[i], None))
                    if g is not out[vs[i]]:
                        out[vs[i]] = g
                        moved.add(vs[i])
            if moved:
                _sweeps(out, vs, set(), moved, passes, solve)
    finally:
        if bar is not None:
            bar.close()
    return out


def fastest(lib):
    """(fastest speed with a gait, the GaitInfeasible of the next speed or None) of a library."""
    ok = [v for v, g in lib.items() if not isinstance(g, Exception)]
    bad = [v for v, g in lib.items() if isinstance(g, Exception) and (not ok or v > max(ok))]
    return (max(ok) if ok else None), (lib[min(bad)] if bad else None)
