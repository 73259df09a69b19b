"""Gait libraries (issue 16 item 4): the minimum-torque gait of each speed by continuation."""
from __future__ import annotations

import numpy as np

from .common import GaitInfeasible
from .solve import optimize

STEP = 0.05          # m/s: the default spacing of a library's speeds
FIRST = 0.1          # m/s: the default slowest speed


def library(knee, speeds=None, *, params=None, limits=None, progress=True, **options):
    """The minimum-torque gait of each walking speed, each found by continuation from its neighbour.

    Parameters
    ----------
    knee : 'CK' or 'RK'
    speeds : sequence of float, optional
        Walking speeds (m/s, > 0). Default: 0.1, 0.15, ... up to the fastest feasible one (the
        library stops at the first speed without a gait, which it keeps as its GaitInfeasible).
    params, limits : dict, optional
        As :func:`biped7.gait.optimize`.
    progress : bool
        A tqdm progress bar over the speeds.
    **options
        Passed to :func:`optimize` (e.g. intervals, nodes).

    Returns
    -------
    dict
        speed -> :class:`Gait`, or the :class:`GaitInfeasible` raised for a speed that has none
        (its message names the limit that stops it and what to relax), in increasing speed. Each
        speed starts from the gait of the nearest slower speed solved before it (its design
        re-timed to the new step), and falls back to the default starts if that fails.
    """
    if "guess" in options:
        raise ValueError("guess: library() chooses each speed's start itself (continuation)")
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
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=None if open_ended else len(todo), desc=f"gait library {knee}", unit="speed")
    out, prev = {}, None
    try:
        for v in todo:
            v = round(float(v), 10)
            try:
                g = optimize(knee, v, params=params, limits=limits, guess=prev, **options)
                out[v] = g
                prev = g
            except GaitInfeasible as e:
                out[v] = e
                if open_ended:
                    break
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{v:.2f} m/s")
    finally:
        if bar is not None:
            bar.close()
    return out


def fastest(lib):
    """(fastest speed with a gait, the GaitInfeasible of the next speed or None) of a library."""
    ok = [v for v, g in lib.items() if not isinstance(g, Exception)]
    bad = [v for v, g in lib.items() if isinstance(g, Exception) and (not ok or v > max(ok))]
    return (max(ok) if ok else None), (lib[min(bad)] if bad else None)
