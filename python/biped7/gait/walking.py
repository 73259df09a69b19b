"""Walking a gait on the FMU with contact_auto (:func:`walk`) and the step/tracking errors."""
from __future__ import annotations

import numpy as np

from .. import core as _core
from .common import _P, relabel
from .control import _KINDS, GaitController

def _row_start(row):
    start = {n: float(row[n]) for n in _core.X_NAMES}
    start.update({"d" + n: float(row["d" + n]) for n in _core.X_NAMES})
    return start


def walk(gait, steps, *, fmu=None, step=1e-3, kp=900.0, kd=60.0, params=None, controller_params=None,
         push=None, start=None, progress=None):
    """Walk the gait in closed loop on the FMU with its automatic contact (contact_auto).

    Parameters
    ----------
    gait : Gait
    steps : int
        Steps to walk: the run lasts steps * T (+ T/2 to see the last touchdown).
    fmu : path, optional
    step : float
        Communication step (s).
    kp, kd : float
        Gains of :class:`GaitController`.
    params : dict, optional
        The FMU's parameters (default: the gait's); e.g. {'m3': 22.0} for a trunk 10 % heavier than
        the controller's model.
    controller_params : dict, optional
        The controller's model parameters (default: the gait's).
    push : (time, dict), optional
        At that time (s), add the dict's increments to the state (e.g. (3.3, {'dq6': 0.3}) for a trunk
        push): the run is split there and restarted from the pushed state.
    start : dict, optional
        Start values overriding the gait's start (e.g. a perturbed initial state).

    Returns
    -------
    The :func:`biped7.simulate` result (columns of every FMU output, mode_left, mode_right; attribute
    ``events``), with the attribute ``touchdowns``: the (time, new stance foot) of each step change
    the controller saw.
    """
    from ..simulation import simulate
    from ..errors import SimulationError
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"steps = {steps}: must be >= 1")
    ctrl = GaitController(gait, kp, kd, controller_params, hold=step)
    fparams = dict(gait.params, **(params or {}))
    st = dict(gait.start, **(start or {}))
    stop = steps * gait.period + 0.5 * gait.period
    kw = dict(knee=gait.knee, params=fparams, step=step, fmu=fmu, torques=ctrl, contact_auto=True,
              progress=progress)
    try:
        res = _walk_runs(simulate, SimulationError, ctrl, stop, st, push, step, kw)
    except SimulationError as e:
        # the rows until the failure keep the step changes seen so far
        if e.result is not None:
            try:
                e.result.touchdowns = list(ctrl.touchdowns)
            except AttributeError:
                pass
        raise
    try:
        res.touchdowns = list(ctrl.touchdowns)
    except AttributeError:
        pass
    return res


def _walk_runs(simulate, SimulationError, ctrl, stop, st, push, step, kw):
    if push is None:
        res = simulate(stop, contact_left="flat", contact_right="none", start=st, **kw)
    else:
        tp, dx = push
        n1 = int(round(tp / step))
        r1 = simulate(n1 * step, contact_left="flat", contact_right="none", start=st, **kw)
        last = r1[-1]
        st2 = _row_start(last)
        for k, v in dx.items():
            st2[k] += v
        ctrl.t_offset = float(last["time"])
        try:
            r2 = simulate(stop - n1 * step, contact_left=_KINDS[int(last["mode_left"])],
                          contact_right=_KINDS[int(last["mode_right"])], start=st2, **kw)
        except SimulationError as e:
            if e.result is not None:
                e.result = _join(r1, e.result, float(last["time"]))
            raise
        res = _join(r1, r2, float(last["time"]))
    return res


def _join(r1, r2, t_offset):
    """Two simulate results one after the other (the second's time shifted; its first row, the
    restart state, replaces the first's last)."""
    r2 = r2.copy()
    r2["time"] += t_offset
    out = np.concatenate([np.asarray(r1)[:-1], np.asarray(r2)])
    ev = [getattr(r, "events", None) for r in (r1, r2)]
    if ev[0] is not None and ev[1] is not None:
        e2 = ev[1].copy()
        e2["time"] += t_offset
        out = out.view(type(r1))
        out.events = np.concatenate([ev[0], e2])
    return out


def step_errors(result, gait):
    """Step-to-step periodic error: at each step change the controller saw (``result.touchdowns``),
    the largest |p - p_d| (rad) and |p' - p'_d| (rad/s) over the six coordinates, in the frame of the
    new stance foot, at the first communication point after the touchdown, against the design at
    that phase. Rows (touchdown time, position error, rate error)."""
    t = result["time"]
    ref = GaitController(gait)
    out = []
    for tt, stance in getattr(result, "touchdowns", []):
        i = int(np.searchsorted(t, tt, side="right"))
        if i >= len(t):
            break
        X = np.array([result[n][i] for n in _core.X_NAMES])
        Xd = np.array([result["d" + n][i] for n in _core.X_NAMES])
        if stance == "right":
            X, Xd = relabel(X), relabel(Xd)
        pd, dpd, _ = ref.reference((t[i] - tt) / gait.period)
        out.append((tt, float(np.max(np.abs(X[_P] - pd))), float(np.max(np.abs(Xd[_P] - dpd)))))
    return np.array(out).reshape(-1, 3)


def tracking_errors(result, gait):
    """Largest |p - p_d(s)| (rad) of the six coordinates in the stance frame along the run, at every
    communication point, with the phase from ``result.touchdowns`` (the first step starts at t = 0)."""
    t = result["time"]
    ref = GaitController(gait)
    steps = [(0.0, "left")] + list(getattr(result, "touchdowns", []))
    err = np.full(len(t), np.nan)
    for k, (ta, stance) in enumerate(steps):
        tb = steps[k + 1][0] if k + 1 < len(steps) else np.inf
        for i in np.where((t >= ta) & (t < tb))[0]:
            X = np.array([result[n][i] for n in _core.X_NAMES])
            if stance == "right":
                X = relabel(X)
            err[i] = np.max(np.abs(X[_P] - ref.reference(min((t[i] - ta) / gait.period, ref.s_max))[0]))
    return err
