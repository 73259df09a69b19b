"""Simulation of the nonlinear model: the FMU stepped through fmpy's ``FMU2Slave``."""
from __future__ import annotations

import math
import re

import numpy as np

from . import _check
from .errors import SimulationError
from .fmu import INPUT_NAMES, Instance, load

#: runs longer than this (simulated seconds) or with more steps show a progress bar by default
PROGRESS_MIN_TIME = 2.0
PROGRESS_MIN_STEPS = 2000


def _torque_source(torques, times):
    """(kind, value): 'const' with an array of 6, 'table' with a per-step (n+1, 6) array, or
    'feedback' with the callable."""
    if torques is None:
        return "const", np.zeros(6)
    if callable(torques):
        return "feedback", torques
    try:
        a = np.asarray(torques, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"torques: cannot be read as numbers: {torques!r}") from None
    if a.shape == (6,):
        return "const", _check.gamma(a)
    if a.ndim == 2 and a.shape[1] == 7 and a.shape[0] >= 1:
        if not np.all(np.isfinite(a)):
            raise ValueError("torques table contains NaN or Inf")
        tt = a[:, 0]
        if np.any(np.diff(tt) < 0):
            raise ValueError("torques table: the time column (column 0) must be non-decreasing")
        # zero-order hold: at t_k the last row with time <= t_k (the first row before its time)
        tol = 1e-9 * max(1.0, float(times[-1]))
        idx = np.searchsorted(tt, times + tol, side="right") - 1
        return "table", a[np.clip(idx, 0, len(tt) - 1), 1:]
    n_points = len(times)
    if a.ndim == 2 and a.shape[1] == 6 and a.shape[0] in (n_points - 1, n_points):
        # one row per communication step: row k held over [t_k, t_k+1)
        if not np.all(np.isfinite(a)):
            raise ValueError("torques table contains NaN or Inf")
        return "table", np.vstack([a, a[-1:]]) if a.shape[0] == n_points - 1 else a
    raise ValueError("torques must be None, an array of shape (6,), a table of shape (n, 7) "
                     f"(time, Gamma1..Gamma6), one of shape ({n_points - 1}, 6) (a row per step) "
                     f"or a callable f(t, y); got an array of shape {a.shape}")


def _schedule(contacts, times, step):
    """{communication-point index: (left, right)} from a list of (time, left, right)."""
    if contacts is None:
        return {}
    out = {}
    last = -math.inf
    for i, entry in enumerate(contacts):
        try:
            t, left, right = entry
        except (TypeError, ValueError):
            raise ValueError(f"contacts[{i}] = {entry!r}: must be (time, contact_left, contact_right)") from None
        t = _check.finite(t, f"contacts[{i}] time")
        _check.contact(left, f"contacts[{i}] contact_left")
        _check.contact(right, f"contacts[{i}] contact_right")
        if t < 0 or t > times[-1] + 1e-9 * step:
            raise ValueError(f"contacts[{i}] time = {t}: outside [0, stop_time = {times[-1]}]")
        if t < last:
            raise ValueError(f"contacts[{i}] time = {t}: the schedule must be in time order")
        last = t
        k = int(np.searchsorted(times, t - 1e-9 * step, side="left"))
        out[min(k, len(times) - 1)] = (left, right)
    return out


def _time_grid(stop_time, step):
    stop_time = _check.finite(stop_time, "stop_time")
    step = _check.finite(step, "step")
    if stop_time <= 0:
        raise ValueError(f"stop_time = {stop_time}: must be > 0 s")
    if step <= 0:
        raise ValueError(f"step = {step}: must be > 0 s")
    n = max(1, int(math.ceil(stop_time / step - 1e-9)))
    times = np.arange(n + 1) * step
    times[-1] = stop_time
    return times


#: dtype of the events table of :func:`simulate` with ``contact_auto=True``
EVENT_DTYPE = np.dtype([("time", float), ("foot", "U5"), ("corner", "U4"), ("what", "U9"), ("impulse", float),
                        ("mode_before", "U4"), ("mode_after", "U4"), ("Ekin_before", float), ("Ekin_after", float)])

_EVENT_RE = re.compile(r"event: t = (?P<time>\S+) s, foot = (?P<foot>\w+), corner = (?P<corner>\w+), "
                       r"what = (?P<what>[\w-]+), impulse = (?P<impulse>\S+) N\.s, mode (?P<before>\w+) -> (?P<after>\w+) "
                       r".*kinetic energy (?P<e0>\S+) J -> (?P<e1>\S+) J")


def events_from_log(log):
    """The contact events of an FMU log (list of (status, category, message)) as a numpy structured
    array of :data:`EVENT_DTYPE`: time (s), foot ('left'/'right'), corner ('heel'/'toe'; 'sole' for a
    friction event), what ('touchdown', 'lift-off', 'roll-over'; 'slip', 'stick': the foot starts or stops
    sliding, Coulomb friction), impulse (the corner's normal impulse, N.s; 0 when the
    corner comes down at rest or leaves), mode_before/mode_after of that foot, and the kinetic energy
    (J) of the whole robot just before and after the event instant. One row per corner that changed
    (both corners of a foot landing flat together: two rows with the same time); the rows of one
    instant share its kinetic energies, so a lift-off row shows the loss of the touchdown impact that
    happened at the same instant (e.g. the swing heel striking as the rear foot leaves)."""
    rows = []
    for _, category, message in log:
        if category != "logEvents":
            continue
        m = _EVENT_RE.search(message)
        if m:
            rows.append((float(m["time"]), m["foot"], m["corner"], m["what"], float(m["impulse"]), m["before"],
                         m["after"], float(m["e0"]), float(m["e1"])))
    return np.array(rows, dtype=EVENT_DTYPE)


class SimulationResult(np.ndarray):
    """The structured array :func:`simulate` returns with ``contact_auto=True``: rows and columns as
    without, plus the attribute ``events`` (a structured array, see :func:`events_from_log`)."""

    def __array_finalize__(self, obj):
        self.events = getattr(obj, "events", np.zeros(0, dtype=EVENT_DTYPE))


def _with_events(result, log):
    out = result.view(SimulationResult)
    out.events = events_from_log(log)
    return out


def simulate(stop_time, *, knee="RK", contact_left="flat", contact_right="flat", start=None, params=None,
             torques=None, step=1e-3, fmu=None, contacts=None, progress=None, log=None, contact_auto=False):
    """Simulate the nonlinear biped (the FMU) from t = 0 to ``stop_time``.

    Parameters
    ----------
    stop_time : float
        End time (s).
    knee : 'CK' or 'RK'
        Knee design.
    contact_left, contact_right : 'none', 'flat', 'heel' or 'toe'
        Active contact of each foot at the start.
    start : dict, optional
        Start values of the states by name (q0..q6, xH, zH in rad/m; dq0..dq6, dxH, dzH in rad/s, m/s);
        the others keep the FMU's defaults. The FMU projects the start onto the active contacts.
    params : dict, optional
        Parameter values by name (README.md, 'Every variable': m0, l1, ... in SI units; also the FMU's solver
        parameters such as solver_tolerance).
    torques : None, array (6,), array (n, 7), array (steps, 6) or callable, optional
        The joint torques Gamma1..Gamma6 (N.m), held constant over each communication step:

        - None: zero;
        - an array of 6: constant;
        - a table of shape (n, 7), rows (time, Gamma1..Gamma6), times non-decreasing: zero-order
          hold, the step starting at t_k uses the last row with time <= t_k (the first row before
          the first time);
        - a table of shape (number of steps, 6): row k is held over the step [t_k, t_k+1);
        - a callable ``f(t, y) -> 6 torques``: a feedback law evaluated at every communication
          point t_k; ``y`` is a read-only mapping (:class:`biped7.fmu.OutputView`, used like a
          dict: ``y['q6']``; valid during the call, ``dict(y)`` keeps a copy) of all FMU outputs at t_k (the states q0.., dq0.. among them;
          the outputs that depend on the torques, ddq0.. and the wrenches, are those of the
          previous step's torques). A :class:`biped7.LQRController` is such a callable.
    step : float
        Communication step (s).
    fmu : str or Path, optional
        The FMU file (default: ``$BIPED7_FMU`` or the checkout's ``dist/Biped7.fmu``).
    contacts : list of (time, contact_left, contact_right), optional
        Mode switches: at the first communication point >= time, the tunable parameters
        contact_left/contact_right are set to these kinds (a contact added must be on the ground,
        else the FMU fails and SimulationError is raised).
    progress : bool, optional
        Show a tqdm progress bar; default: when stop_time > 2 s or there are more than 2000 steps.
    log : list, optional
        If given, receives the FMU's log messages of the run as (status, category, message) tuples
        (status 0 OK, 1 warning, 3 error), e.g. the projection of a start that violated the contacts.
    contact_auto : bool
        True: the FMU decides the contacts itself (parameter ``contact_auto``: unilateral heel and
        toe corners, touchdown/lift-off/roll-over events located inside each step, plastic impacts);
        contact_left/contact_right are then the initial modes only and ``contacts`` must be None.
        The columns ``mode_left``, ``mode_right`` (0 none, 1 flat, 2 heel, 3 toe), ``event_count``
        and ``last_event_time`` say what the feet do; the result is a :class:`SimulationResult`
        whose attribute ``events`` is the table of events (time, foot, corner, what, impulse, ...;
        see :func:`events_from_log`), also on ``SimulationError.result`` after a failure.

    Returns
    -------
    numpy structured array, one row per communication point t_k = k * step (and stop_time):
        column ``time`` (s), one column per FMU output (every variable with causality output, in
        the order of the modelDescription: states, accelerations, wrenches, CoP, th, CoM, sole
        corners, energies, constraint_error, contact_ok_L/R ...), and ``Gamma1``..``Gamma6`` (N.m):
        the torques applied from t_k on (at the last row: the last torques applied). The outputs
        in row k are computed with those torques (after a mode switch scheduled at t_k).

    Raises
    ------
    ValueError
        A bad argument (named in the message).
    SimulationError
        The FMU returned an error; ``.reason`` holds what it logged, ``.result`` the rows so far.
    """
    info = load(fmu)
    knee = _check.knee(knee)
    _check.contact(contact_left, "contact_left")
    _check.contact(contact_right, "contact_right")
    start = _check.start(start, info)
    params = _check.params(params, info)
    if contact_auto:
        if contacts is not None:
            raise ValueError("contacts: a mode-switch schedule cannot be combined with contact_auto=True "
                             "(the FMU decides the contacts itself)")
        if "contact_auto" not in info.parameters:
            raise ValueError(f"contact_auto=True: the FMU {info.path} has no parameter contact_auto")
        params["contact_auto"] = True
    times = _time_grid(stop_time, step)
    kind, source = _torque_source(torques, times)
    schedule = _schedule(contacts, times, float(step))
    n = len(times) - 1

    inst = Instance(info)
    real_names = inst._out_real
    reals = np.full((n + 1, len(real_names)), np.nan)
    bools = np.zeros((n + 1, len(inst._out_bool)), dtype=bool)
    ints = np.zeros((n + 1, len(inst._out_int)), dtype=np.int64)
    gam = np.zeros((n + 1, 6))
    show = progress if progress is not None else (times[-1] > PROGRESS_MIN_TIME or n > PROGRESS_MIN_STEPS)
    bar = None
    if show:
        from tqdm.auto import tqdm
        bar = tqdm(total=n, unit="step", desc="biped7.simulate", leave=False)
    k = 0
    try:
        inst.initialize(knee=knee, contact_left=contact_left, contact_right=contact_right, start=start,
                        params=params, inputs=source if kind == "const" else None)
        G = source if kind == "const" else None
        for k in range(n + 1):
            t = float(times[k])
            if k in schedule:
                inst.set_contacts(*schedule[k])
            if kind == "table":
                G = source[k]
                inst.set_inputs(G)
            elif kind == "feedback":
                y = inst.output_view()
                out = source(t, y)
                try:
                    G = np.asarray(out, dtype=float)
                except (TypeError, ValueError):
                    G = None
                # the full check (and its message) only on failure
                if G is None or G.shape != (6,) or not np.isfinite(G).all():
                    G = _check.gamma(out, f"torques returned by the feedback law at t = {t:g} s")
                inst.set_inputs(G)
            gam[k] = G
            inst.real_outputs(out=reals[k])
            b, i = inst.other_outputs()
            bools[k], ints[k] = b, i
            if k < n:
                inst.do_step(t, float(times[k + 1] - t))
                if bar is not None and (k % 50 == 49 or k == n - 1):
                    bar.update(k + 1 - bar.n)
    except SimulationError as e:
        e.result = _assemble(info, inst, times[:k], reals[:k], bools[:k], ints[:k], gam[:k])
        if contact_auto:
            e.result = _with_events(e.result, inst.log)
        raise
    finally:
        if bar is not None:
            bar.close()
        if log is not None:
            log.extend(inst.log)
        inst.free()
    result = _assemble(info, inst, times, reals, bools, ints, gam)
    return _with_events(result, inst.log) if contact_auto else result


def _assemble(info, inst, times, reals, bools, ints, gam):
    cols = {"time": times}
    cols.update(zip(inst._out_real, reals.T))
    cols.update(zip(inst._out_bool, bools.T))
    cols.update(zip(inst._out_int, ints.T))
    names = ["time"] + [n for n in info.outputs] + list(INPUT_NAMES)
    cols.update(zip(INPUT_NAMES, gam.T))
    dtype = [(nm, cols[nm].dtype) for nm in names]
    out = np.zeros(len(times), dtype=dtype)
    for nm in names:
        out[nm] = cols[nm]
    return out


def outputs_at_start(start=None, *, knee="RK", contact_left="flat", contact_right="flat", params=None,
                     torques=None, fmu=None):
    """Every FMU output right after its initialisation (t = 0), as a dict name -> value.

    The start is projected onto the contacts by the FMU, so the states q0.., dq0.. returned are the
    state the FMU actually starts from; ddq0.., the wrenches and the CoP are those at ``torques``
    (an array of 6, N.m; default zero). Same arguments as :func:`simulate`.
    """
    from .fmu import probe_instance
    info = load(fmu)
    knee = _check.knee(knee)
    _check.contact(contact_left, "contact_left")
    _check.contact(contact_right, "contact_right")
    G = np.zeros(6) if torques is None else _check.gamma(torques)
    inst = probe_instance(info)
    inst.initialize(knee=knee, contact_left=contact_left, contact_right=contact_right,
                    start=_check.start(start, info), params=_check.params(params, info), inputs=G)
    return inst.outputs()
