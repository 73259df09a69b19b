"""Walking a gait on the FMU with contact_auto (:func:`walk`) and the step/tracking errors."""
from __future__ import annotations

import numpy as np

from .. import core as _core
from .common import _P, relabel
from .control import _KINDS, GaitController

def _check_walk(gait, steps, push, start, step, controller):
    """Every argument of :func:`walk` checked before any work: a ValueError naming it."""
    import math
    import numbers
    from .. import _check
    from ..fmu import KNEES, STATE_NAMES
    if not hasattr(gait, "period") or not hasattr(gait, "start") or not hasattr(gait, "knee"):
        raise ValueError(f"gait = {gait!r}: must be a biped7.gait.Gait")
    if gait.knee not in KNEES:
        raise ValueError(f"gait.knee = {gait.knee!r}: the FMU's knees are {', '.join(KNEES)}")
    period = float(gait.period)
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"gait.period = {gait.period!r}: must be a finite time > 0 s")
    if isinstance(steps, bool) or not isinstance(steps, (numbers.Integral, numbers.Real)):
        raise ValueError(f"steps = {steps!r}: must be a whole number of steps >= 1")
    if not (math.isfinite(float(steps)) and float(steps) == int(steps) and int(steps) >= 1):
        raise ValueError(f"steps = {steps!r}: must be a whole number of steps >= 1")
    steps = int(steps)
    if step is not None:
        step = _check.finite(step, "step")
        if not 0 < step <= 0.05:
            raise ValueError(f"step = {step}: the communication step must be in (0, 0.05] s")
    ctrl_dt = getattr(controller, "dt", None) if controller is not None else None
    if ctrl_dt is not None and step is not None and abs(step - ctrl_dt) > 1e-12:
        raise ValueError(f"step = {step}: the controller was designed for a sample period of {ctrl_dt} s; "
                         "leave step unset (it walks with the controller's)")
    cg = getattr(controller, "gait", None)
    if cg is not None and cg is not gait:
        same = (cg.knee == gait.knee and abs(cg.period - gait.period) < 1e-12
                and dict(cg.params) == dict(gait.params)
                and np.allclose(cg.reference(np.linspace(0, 1, 7))[0], gait.reference(np.linspace(0, 1, 7))[0]))
        if not same:
            raise ValueError(f"controller: designed for another gait ({cg.knee} {cg.speed:g} m/s, T = {cg.period:.4g} s) "
                             f"than the one walked ({gait.knee} {gait.speed:g} m/s, T = {gait.period:.4g} s)")
    stop = steps * period + 0.5 * period
    if push is not None:
        try:
            tp, dx = push
        except (TypeError, ValueError):
            raise ValueError(f"push = {push!r}: must be (time, dict of state increments)") from None
        tp = _check.finite(tp, "push time")
        if not 0 < tp < stop:
            raise ValueError(f"push time = {tp} s: must be inside the walk, (0, {stop:.4g}) s for {steps} step(s)")
        if not isinstance(dx, dict) or not dx:
            raise ValueError(f"push increments = {dx!r}: must be a non-empty dict state name -> increment")
        for k, v in dx.items():
            if k not in STATE_NAMES:
                raise ValueError(f"push increments[{k!r}]: unknown state name; the states are {', '.join(STATE_NAMES)}")
            _check.finite(v, f"push increments[{k!r}]")
        push = (tp, {k: float(v) for k, v in dx.items()})
    if start is not None:
        if not isinstance(start, dict):
            raise ValueError(f"start must be a dict of state start values, got {type(start).__name__}")
        for k, v in start.items():
            if k not in STATE_NAMES:
                raise ValueError(f"start[{k!r}]: unknown state name; the states are {', '.join(STATE_NAMES)}")
            _check.finite(v, f"start[{k!r}]")
    return steps, stop, push, step


def walk(gait, steps, *, fmu=None, step=None, kp=900.0, kd=60.0, params=None, controller_params=None,
         push=None, start=None, progress=None, controller=None):
    """Walk the gait in closed loop on the FMU with its automatic contact (contact_auto).

    The loop is :class:`biped7.orbit.Walker`: torques held over each communication step, and the
    control grid restarted at every touchdown of the swing foot (the FMU state saved before each
    step, a step that contains the touchdown taken again up to just after it), so every step of
    the walk is the same sampled-data map (``biped7.orbit.step_map``).

    Parameters
    ----------
    gait : Gait
    steps : int
        Steps to walk: the run lasts steps * T (+ T/2 to see the last touchdown).
    fmu : path, optional
    step : float, optional
        Communication step (s): the controller's sample period (default: the controller's ``dt``,
        1 ms for the computed-torque controller).
    kp, kd : float
        Gains of the default computed-torque controller (:class:`GaitController`).
    params : dict, optional
        The FMU's parameters (default: the gait's); e.g. {'m3': 22.0} for a trunk 10 % heavier than
        the controller's model.
    controller_params : dict, optional
        The computed-torque controller's model parameters (default: the gait's).
    push : (time, dict), optional
        At the first sample at or after that time (s), add the dict's increments to the state (e.g.
        (3.3, {'dq6': 0.3}) for a trunk push); the FMU restarts from the pushed state.
    start : dict, optional
        Start values overriding the gait's start (e.g. a perturbed initial state).
    progress : bool, optional
        A progress bar over the steps (default: more than 50 steps).
    controller : None, 'computed-torque' or a controller for this gait (e.g. :func:`biped7.orbit.lqr`)
        None: the computed-torque one.

    Returns
    -------
    The :func:`biped7.simulate`-like result (columns of every FMU output, mode_left, mode_right,
    Gamma1..6; attribute ``events``), one row per sample (and one at each section just after a
    touchdown), with the attribute ``touchdowns``: the (time, new stance foot) of each step change.

    Raises
    ------
    ValueError
        A bad argument (named), before any work.
    SimulationError, biped7.orbit.WalkStopped
        The FMU failed / the robot left the gait; ``.result`` holds the rows so far.
    """
    from .. import orbit
    from ..errors import SimulationError
    steps, stop, push, step = _check_walk(gait, steps, push, start, step, controller)
    if controller is None or (isinstance(controller, str) and controller == "computed-torque"):
        dt = 1e-3 if step is None else step
        law = orbit.ComputedTorqueLaw(gait, dt, kp, kd, controller_params)
    elif isinstance(controller, str):
        raise ValueError(f"controller = {controller!r}: must be None, 'computed-torque' or a controller object")
    else:
        law = getattr(controller, "law", controller)
        dt = float(getattr(controller, "dt", None) or getattr(law, "dt", None) or (step or 1e-3))
        if not callable(law):
            raise ValueError(f"controller = {controller!r}: has no walking law (callable law(j, X, Xd, kinds))")
    w = orbit.Walker(gait, fmu=fmu, params=params, dt=dt)
    st = dict(gait.start, **(start or {}))
    record = []
    bar = None
    show = progress if progress is not None else steps > 50
    on_td = None
    if show:
        from tqdm.auto import tqdm
        bar = tqdm(total=steps, unit="step", desc="biped7.gait.walk", leave=False)

        def on_td(*_):
            bar.update(1)
    try:
        w.start(st)
        td = w.walk(law, stop_time=stop, record=record, push=push, on_touchdown=on_td)
    except (SimulationError, orbit.WalkStopped) as e:
        td = getattr(w, "_touchdowns", [])
        try:
            e.result = orbit._result(w, record, td) if record else None
        except Exception:
            e.result = None
        raise
    finally:
        if bar is not None:
            bar.close()
        w.inst.free()
    return orbit._result(w, record, td)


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
