"""Walking as a periodic orbit of the hybrid system (issue 17): the step-to-step (Poincare) map, its
Floquet multipliers, and a periodic LQR along the orbit.

**The section and its coordinates.** A step begins just after the touchdown of the swing foot
(the plastic impact, the rear foot released) and ends just after the next one. Its state is the
minimal state of the stance mode (stance foot flat): z = (p, p'), p = q1..q6 in the frame of the
stance foot (legs relabelled when the right foot stands, :func:`biped7.gait.relabel`), 12 numbers.
The step-to-step map P: z -> z_next; its Jacobian J at the orbit (deviations from the gait's
section state) and J's eigenvalues, the Floquet multipliers, say whether and how fast a walk
returns to the orbit: all inside the unit circle for a stable gait.

**The sampled closed loop.** The controllers are sampled-data laws (torques held over each
communication step dt, as the FMU takes them), and the walking loop (:class:`Walker`) restarts the
control grid at every touchdown: the FMU state is saved before each step, and when a step contains
the swing foot's touchdown it is taken again up to just after the touchdown (``SECTION_DELAY``
after the located event). So the step map is a map of the 12 numbers z alone (with a global grid
it would also depend on where the touchdown fell between two samples, and the walk would be
forced by that offset at every step).

**Two routes to J** (:func:`step_map`, ``method=``):

- ``'variational'``: the nominal step is walked on the FMU (communication steps of dt / (2 m),
  torques held over dt), the model is linearised at every recorded state with the torque held
  there (:func:`biped7.linearize_trajectory`: the FMU's exact directional derivatives), the
  variational equation is integrated with m RK4 steps per sample interval (the feedback closed
  with the law's own derivative at each sample: -K_j for the time-indexed LQR, the exact
  ``jacobian`` of the phase-indexed one at the walked state) up to just before the landing;
  the landing (:class:`LandingChain`: microseconds, a sequence of events) is differentiated
  through the C core's own event resolution (``b7_contact_resolve``, which the FMU runs: the
  frictional impact, the Zeno rule, the mode selection, the projection), the event times located
  by Newton, the flows between the events by RK4 of the core's dynamics in the mode (with the
  slip state), by central differences of that chain: the product of the events' saltation
  matrices and the short flows.
- ``'fd'``: fourth-order central differences of whole steps walked on the FMU with contact_auto,
  the FMU's integrator at a tight tolerance; perturbations along the tangent directions of the
  contacts, the realised (projected) start states read back and regressed on.

**The landing is a sequence of events, and the map is piecewise smooth there.** The gait lands its
swing foot flat, heel and toe together; on the sampled closed loop's orbit the FMU sees (Coulomb
friction, mu = 0.8): the toe touches first, a fraction of a microsecond before the heel, and its
sticking impulse would leave the friction cone (|Px| / Pz = 1.4), so it strikes sliding forward;
the impact holds the rear foot's toe (the Zeno rule: it would leave slower than 1 mm/s), the mode
selection releases the rear foot; then the heel comes down on the sliding toe (a roll-over toe ->
flat) and the foot sticks flat: the section (the walking loop takes it at that roll-over). Off the orbit the order can change
(heel or toe first, or both within the touch tolerance), and each order is a different smooth
piece (``PIECES``); :func:`step_map` returns the piece of the orbit's own sequence (the finite
differences every piece their steps found).
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass, field

import numpy as np

from . import core as _core
from .fmu import INPUT_NAMES, X_NAMES, XD_NAMES, Instance, load

#: s: the section state is taken this long after the located touchdown, the pre-impact state this
#: long before it (the FMU locates events to event_tolerance; a shorter step relocates it within a
#: few 1e-9 s at the default solver tolerance)
SECTION_DELAY = 1e-8
PRE_DELAY = 1e-7
_SWAP = np.array([5, 4, 3, 2, 1, 0, 6, 7, 8])
_P = np.arange(1, 7)


def minimal_state(X, Xd, stance="left"):
    """z = (p, p') (12) of the stance frame from X, X' (9 each): p = q1..q6 after relabelling for a
    right stance."""
    X, Xd = np.asarray(X, dtype=float), np.asarray(Xd, dtype=float)
    if stance == "right":
        X, Xd = X[..., _SWAP], Xd[..., _SWAP]
    return np.concatenate([X[..., 1:7], Xd[..., 1:7]], axis=-1)


# ---- the walking loop --------------------------------------------------------------------------

class WalkStopped(RuntimeError):
    """The walk left the gait: the swing foot did not land within ``max_step_time``."""


class Walker:
    """The FMU with contact_auto, stepped by a sampled walking law with the control grid restarted
    at every touchdown of the swing foot.

    The law is called as ``law(j, X, Xd, kinds)`` at every sample j of a step (time j dt since its
    section), with X, X' (9 each) in the stance frame and kinds = (stance mode, swing mode), and
    returns the torques (6, N.m) in that frame; it may have ``start_step()``. Its torques are held
    over dt (``substeps`` communication steps of the FMU).
    """

    def __init__(self, gait, *, fmu=None, params=None, dt=1e-3, substeps=1, tolerance=None):
        from . import _check
        self.info = info = load(fmu)
        self.gait = gait
        self.knee = gait.knee
        unknown = [k for k in gait.params if k not in info.parameters or k in ("knee", "contact_left", "contact_right")]
        if unknown:
            raise ValueError(f"gait.params[{unknown[0]!r}]: not a parameter of the FMU {info.path.name} (the gait was "
                             "designed for another model); its parameters are "
                             + ", ".join(q for q in info.parameters if q not in ("knee", "contact_left", "contact_right")))
        p = dict(gait.params, **(params or {}))
        p["contact_auto"] = True
        if tolerance is not None:
            p["solver_tolerance"] = float(tolerance)
            p["event_tolerance"] = min(1e-10, 1e-3 * float(tolerance))
        self.params = _check.params({k: v for k, v in p.items() if k != "contact_auto"}, info)
        self.params["contact_auto"] = True
        self.dt, self.substeps = float(dt), int(substeps)
        self.inst = inst = Instance(info)
        names = inst._out_real
        self.ix = np.array([names.index(n) for n in X_NAMES])
        self.ixd = np.array([names.index(n) for n in XD_NAMES])
        ints = inst._out_int
        self.i_mode = (ints.index("mode_left"), ints.index("mode_right"))
        self.i_count = ints.index("event_count")
        self._bind_fast_state()
        fns = inst.fmu._functions
        self._c_get_state, self._c_set_state = fns["fmi2GetFMUstate"], fns["fmi2SetFMUstate"]
        self._state = ctypes.c_void_p()
        self.max_step_time = 1.5 * gait.period
        # how far before / after an event the states are taken (the event located again in a
        # shorter step moves by about the integrator's error)
        self.pre_delay = PRE_DELAY if tolerance is None or tolerance > 1e-11 else 1e-10

    def start(self, start, t0=0.0, contacts=("flat", "none")):
        self.inst.initialize(knee=self.knee, contact_left=contacts[0], contact_right=contacts[1], start=start,
                             params=self.params, inputs=np.zeros(6), t0=t0)
        self.t = t0

    def _save(self):
        st = self._c_get_state(self.inst.fmu.component, ctypes.byref(self._state))
        if st > 1:
            raise self.inst._error("fmi2GetFMUstate", len(self.inst.log), st)

    def _restore(self):
        st = self._c_set_state(self.inst.fmu.component, self._state)
        if st > 1:
            raise self.inst._error("fmi2SetFMUstate", len(self.inst.log), st)

    def state(self):
        """(X, X', modes (left, right), the Real outputs, Boolean outputs, Integer outputs) now."""
        r = self.inst.real_outputs()
        b, i = self.inst.other_outputs()
        return r[self.ix], r[self.ixd], (int(i[self.i_mode[0]]), int(i[self.i_mode[1]])), r, b, i

    def _bind_fast_state(self):
        """Reading only the 18 states and 3 integers (modes, event count) per sample: two FMI calls
        into reused buffers (the full read of ~130 outputs is for recorded runs)."""
        from ctypes import POINTER, c_double, c_int, c_uint
        inst, info = self.inst, self.info
        self._vr18 = (c_uint * 18)(*[info.vr(n) for n in X_NAMES + XD_NAMES])
        self._vr3 = (c_uint * 3)(*[info.vr(n) for n in ("mode_left", "mode_right", "event_count")])
        self._b18 = np.zeros(18)
        self._b3 = np.zeros(3, dtype=np.int32)
        self._p18 = self._b18.ctypes.data_as(POINTER(c_double))
        self._p3 = self._b3.ctypes.data_as(POINTER(c_int))

    def fast_state(self):
        """(X, X', modes, (None, None, [mode_left, mode_right, event_count])) from the light read."""
        inst = self.inst
        comp = inst.fmu.component
        mark = len(inst.log)
        inst._check_status("fmi2GetReal", inst._c_get_real(comp, self._vr18, 18, self._p18), mark)
        inst._check_status("fmi2GetInteger", inst._c_get_int(comp, self._vr3, 3, self._p3), mark)
        b18, b3 = self._b18, self._b3
        return b18[:9].copy(), b18[9:].copy(), (int(b3[0]), int(b3[1])), None, None, b3

    @staticmethod
    def _event_time(log, foot, what, ta, tb):
        from .simulation import events_from_log
        ev = events_from_log(log)
        sel = ev[(ev["foot"] == foot) & (ev["what"] == what) & (ev["time"] >= ta) & (ev["time"] < tb)]
        return float(sel["time"][0]) if len(sel) else None

    def _touchdown_time(self, mark, foot, t0=-np.inf):
        """The first touchdown of ``foot`` logged since ``mark`` (after t0), or None."""
        from .simulation import events_from_log
        ev = events_from_log(self.inst.log[mark:])
        sel = ev[(ev["foot"] == foot) & (ev["what"] == "touchdown") & (ev["time"] >= t0)]
        return float(sel["time"][0]) if len(sel) else None

    def walk(self, law, *, stance="left", steps=None, stop_time=None, record=None, trace=None,
             push=None, keep_log=True, on_touchdown=None):
        """Walk from the current state. Stops after ``steps`` touchdowns or at ``stop_time``.

        record: a list receiving (t, Real outputs, Boolean, Integer, Gamma) at every sample;
        trace: a list receiving (step index, sample j, tau, X, X', Gamma held) at the start of every
        sample interval and at every communication point inside it (torque of that interval), and
        the pre-impact state at the end of each step;
        push: (time, dict of state increments) applied at the first sample at or after that time.
        Returns the list of (touchdown time, new stance, section state z (12)) of each step change;
        ``self.landings`` the corners of each landing in the order they touched, e.g. ('heel', 'toe')
        or ('flat',) when both touched together.
        """
        dt, sub = self.dt, self.substeps
        h = dt / sub
        T = self.gait.period
        inst = self.inst
        touchdowns = self._touchdowns = []
        self.landings = []
        self.pre_states = []
        j = 0
        t_sec = self.t
        step_no = 0
        start_step = getattr(law, "start_step", None)
        if start_step:
            start_step()
        read = self.state if (record is not None or trace is not None) else self.fast_state
        ic = self.i_count if read == self.state else 2
        X, Xd, modes, r, b, i = read()
        n_events = int(i[ic])
        while True:
            if push is not None and self.t >= push[0] - 1e-12:
                X, Xd, modes = self._push(X, Xd, modes, push[1])
                push = None
                X, Xd, modes, r, b, i = read()
                n_events = int(i[ic])
            if stance == "left":
                G = law(j, X, Xd, modes)
            else:
                G = law(j, X[_SWAP], Xd[_SWAP], (modes[1], modes[0]))[::-1]
            G = np.asarray(G, dtype=float)
            if G.shape != (6,) or not np.isfinite(G).all():
                from . import _check
                _check.gamma(G, f"torques returned by the walking law at t = {self.t:g} s")
            inst.set_inputs(G)
            if record is not None:
                record.append((self.t, r.copy(), b.copy(), i.copy(), G.copy()))
            if stop_time is not None and self.t >= stop_time - 1e-12:
                break
            n_trace = len(trace) if trace is not None else 0
            if trace is not None:
                trace.append((step_no, j, self.t - t_sec, X.copy(), Xd.copy(), G.copy(), 0))
            self._save()
            mark = len(inst.log)
            t0 = self.t
            for k in range(sub):
                inst.do_step(self.t, h)
                self.t = t0 + (k + 1) * h
                if trace is not None:
                    Xs, Xds = self.state()[:2]
                    trace.append((step_no, j, self.t - t_sec, Xs, Xds, G.copy(), 0))
            X, Xd, modes, r, b, i = read()
            swing = 1 if stance == "left" else 0
            t_td = None
            if i[ic] != n_events:
                n_events = int(i[ic])
                if self.t - t_sec > 0.3 * T:
                    t_td = self._touchdown_time(mark, "right" if stance == "left" else "left", t0)
            if t_td is not None:
                foot = "right" if stance == "left" else "left"
                ev_log = inst.log[mark:]
                del inst.log[mark:]
                self._restore()
                self.t = t0
                pre = t_td - self.pre_delay
                if trace is not None:
                    del trace[n_trace + 1:]
                    stance_foot = "left" if foot == "right" else "right"
                    t_lo = self._event_time(ev_log, stance_foot, "lift-off", t0, t_td)
                    d = self.pre_delay
                    # just after the lift-off: past a corner of the landing foot that the release
                    # brings to the ground within the FMU's touch tolerance (1e-9 m) too
                    t_up = t_lo + 5e-9 if t_lo is not None else None
                    pieces = [(t_lo - d, 0), (t_up, 1), (pre, 1)] if t_lo is not None else [(pre, 0)]
                    for t_goal, phase in pieces:
                        ta = self.t
                        nsub = 2 * max(1, int(np.ceil((t_goal - ta) / (2 * h) - 1e-9)))
                        if phase == 1 and t_goal == t_up:
                            nsub = 1            # the lift-off instant: one short step over it
                        hh = (t_goal - ta) / nsub
                        for k in range(nsub):
                            inst.do_step(self.t, hh)
                            self.t = ta + (k + 1) * hh
                            Xs, Xds = self.state()[:2]
                            trace.append((step_no, j, self.t - t_sec, Xs, Xds, G.copy(), phase))
                self.pre_states.append(self.state()[:2])
                mark = len(inst.log)
                if self.state()[2][swing] != 0:
                    raise RuntimeError(f"internal: the touchdown at t = {t_td!r} s happened before {self.t!r} s "
                                       "when the step was taken again")
                t_end = t_td + self.pre_delay
                for _ in range(8):     # the event relocated in a shorter step may lie a little later
                    inst.do_step(self.t, t_end - self.t)
                    self.t = t_end
                    if self.state()[2][swing] != 0:
                        break
                    t_end += 10 * SECTION_DELAY
                t_again = self._touchdown_time(mark, foot)
                if t_again is not None:
                    t_td = t_again          # the time the FMU located in the step it kept
                self._land_flat(swing, G, getattr(law, "land_hold", 0.05))
                self.landings.append(self._landing_corners(mark, foot))
                X, Xd, modes, r, b, i = read()
                n_events = int(i[ic])
                if not keep_log:
                    inst.log.clear()
                stance = foot
                t_sec = self.t
                j = 0
                step_no += 1
                touchdowns.append((t_td, stance, minimal_state(X, Xd, stance)))
                if on_touchdown is not None:
                    on_touchdown(t_td, stance, X, Xd)
                if start_step:
                    start_step()
                if steps is not None and len(touchdowns) >= steps:
                    if record is not None:
                        record.append((self.t, r.copy(), b.copy(), i.copy(), G.copy()))
                    break
            else:
                j += 1
                if self.t - t_sec > self.max_step_time:
                    raise WalkStopped(f"the swing foot did not land within {self.max_step_time:.3g} s of the "
                                      f"step that began at t = {t_sec:.6g} s (gait period {T:.3g} s): the "
                                      "robot left the gait")
        self.stance = stance
        return touchdowns

    def _land_flat(self, swing, G, limit=0.05):
        """After the first corner of the landing foot touched: step on with the same torques until
        its second corner touches too, to just after that (the foot flat: the section), for at most
        ``limit`` s (then the new step begins on that corner; the law's ``land_hold``, default 50 ms,
        at least one sample). The computed-torque law is designed for the flat stance and starting
        it on a foot still rolling down is worse than holding the torques for the few milliseconds
        of the roll; the LQR's laws leave a stance ankle on one corner free and start at once (held
        torques over a slow roll, a heel landing with the trunk 20 % heavier, drop the rear foot
        back onto the ground)."""
        inst = self.inst
        t_start = self.t
        for _ in range(int(limit / self.dt) + 1):
            if self.state()[2][swing] in (0, 1) or self.t - t_start > limit:
                return
            self._save()
            mark = len(inst.log)
            inst.do_step(self.t, self.dt)
            foot = "right" if swing == 1 else "left"
            t_flat = self._flat_time(mark, foot, self.t)
            if t_flat is None or self.state()[2][swing] != 1:
                self.t += self.dt   # not flat yet: keep this step
                continue
            del inst.log[mark:]
            self._restore()
            inst.do_step(self.t, t_flat + SECTION_DELAY - self.t)
            self.t = t_flat + SECTION_DELAY
            return

    def _flat_time(self, mark, foot, t0):
        """The first event of ``foot`` logged since ``mark`` (after t0) that leaves it flat: the second
        corner's touchdown, or the roll-over onto the sole of a foot that landed on one corner; or None."""
        from .simulation import events_from_log
        ev = events_from_log(self.inst.log[mark:])
        sel = ev[(ev["foot"] == foot) & (ev["mode_after"] == "flat") & (ev["time"] >= t0)]
        return float(sel["time"][0]) if len(sel) else None

    def _landing_corners(self, mark, foot):
        from .simulation import events_from_log
        ev = events_from_log(self.inst.log[mark:])
        ev = ev[(ev["foot"] == foot) & (ev["what"] == "touchdown")]
        if len(ev) >= 2 and ev["time"][0] == ev["time"][1]:
            return ("flat",)
        return tuple(str(c) for c in ev["corner"])

    def _push(self, X, Xd, modes, dx):
        r = self.inst.real_outputs()
        names = self.inst._out_real
        st = {n: float(r[names.index(n)]) for n in X_NAMES + XD_NAMES}
        for k, v in dx.items():
            st[k] += v
        kinds = ("none", "flat", "heel", "toe")
        self.start(st, t0=self.t, contacts=(kinds[modes[0]], kinds[modes[1]]))
        X, Xd, modes, _, _, _ = self.state()
        return X, Xd, modes


def _result(walker, record, touchdowns):
    """A :func:`biped7.simulate`-like result (structured array, attribute events, touchdowns)."""
    from .simulation import _assemble, _with_events
    inst = walker.inst
    if not record:
        raise ValueError("no samples recorded")
    times = np.array([r[0] for r in record])
    reals = np.array([r[1] for r in record])
    bools = np.array([r[2] for r in record])
    ints = np.array([r[3] for r in record])
    gam = np.array([r[4] for r in record])
    res = _with_events(_assemble(walker.info, inst, times, reals, bools, ints, gam), inst.log)
    res.touchdowns = [(t, s) for t, s, _ in touchdowns]
    return res


# ---- walking laws --------------------------------------------------------------------------------

class ComputedTorqueLaw:
    """The computed-torque controller (:class:`biped7.gait.GaitController`) as a walking law."""

    def __init__(self, gait, dt=1e-3, kp=900.0, kd=60.0, params=None):
        from .gait.control import GaitController
        self.ctrl = GaitController(gait, kp, kd, params, hold=dt)
        self.dt = float(dt)
        self.gait = gait
        # the grid restarts at every touchdown, so the phases of the samples repeat every step: the
        # design's p, p', p'' at them are kept (the Bernstein evaluation is most of the law's cost)
        cache = {}
        ref = self.ctrl.reference

        def cached(s):
            out = cache.get(s)
            if out is None:
                out = cache[s] = ref(s)
            return out
        self.ctrl.reference = cached

    def __call__(self, j, X, Xd, kinds):
        return self.ctrl.step_torque(j * self.dt, X, Xd, kinds)


class FeedforwardLaw:
    """Open loop: the designed torques at the middle of each sample interval (no feedback)."""

    def __init__(self, gait, dt=1e-3, s_max=1.3):
        self.dt, self.gait = float(dt), gait
        n = int(np.ceil(s_max * gait.period / dt)) + 1
        s = (np.arange(n) + 0.5) * dt / gait.period
        self.uff = gait.sample(s=s)[4]

    def __call__(self, j, X, Xd, kinds):
        return self.uff[min(j, len(self.uff) - 1)]


def _stance_ankle(u, kinds, ankle, j):
    """The stance ankle's torque u[0] kept where the flat stance foot can take it: with the foot not
    flat (on its heel or toe, or bounced off at a landing) the ankle is left free (0 N.m: the body's
    weight rolls the foot back flat; the gains, designed for the flat foot, would otherwise drive
    the foot itself and blow up); flat, u[0] clipped to ``ankle[j]`` = (lo, hi) N.m, the range that
    keeps the centre of pressure on the sole (:func:`ankle_limits`)."""
    if kinds[0] != 1:
        u[0] = 0.0
    elif ankle is not None:
        lo, hi = ankle[j if j < len(ankle) else -1]
        if u[0] < lo:
            u[0] = lo
        elif u[0] > hi:
            u[0] = hi
    return u


def ankle_limits(gait, s, margin=0.8):
    """(lo, hi) (len(s) x 2, N.m): the stance ankle torques that put the centre of pressure of the
    flat stance foot at ``margin`` of its sole behind / ahead of the ankle (heel lp behind, toe
    Lp - lp ahead), at the design's states and other torques at the phases s. The ground reaction
    (Fx, Fz, My about the ankle) is affine in the ankle torque (the C core's constrained forward
    dynamics at the torque and one N.m more), and the centre of pressure x_CoP = (My - hp Fx) / Fz
    (the FMU's xCoPL) is solved for the edge. Where the design has no load on the foot (Fz <= 0,
    past the schedule's end) the design's own torque +- 1 N.m."""
    if not 0 < margin <= 1:
        raise ValueError(f"margin = {margin}: the fraction of the sole the centre of pressure may use, in (0, 1]")
    s = np.atleast_1d(np.asarray(s, dtype=float))
    _, X, Xd, _, Gm, _ = gait.sample(s=s)
    p = gait.params
    core = _core.Core(gait.knee, {k: v for k, v in p.items() if k in _core.PARAM_NAMES})
    hp = float(p["hp"])
    edges = (-margin * float(p["lp"]), margin * (float(p["Lp"]) - float(p["lp"])))
    out = np.column_stack([Gm[:, 0] - 1.0, Gm[:, 0] + 1.0])
    e1 = np.zeros(6)
    e1[0] = 1.0
    for k in range(len(s)):
        try:
            F0 = core.forward_dynamics(X[k], Xd[k], Gm[k], "flat", "none")[1]
            F1 = core.forward_dynamics(X[k], Xd[k], Gm[k] + e1, "flat", "none")[1]
        except _core.CoreError:
            continue
        if F0[1] <= 0:
            continue
        dF = F1[:3] - F0[:3]
        for side, xe in enumerate(edges):
            # (My0 + a dMy) - hp (Fx0 + a dFx) = xe (Fz0 + a dFz)
            den = dF[2] - hp * dF[0] - xe * dF[1]
            if abs(den) > 1e-12:
                out[k, side] = Gm[k, 0] + (xe * F0[1] - F0[2] + hp * F0[0]) / den
    out.sort(axis=1)
    return out


class StanceGuard:
    """Keeps the commanded torques where the flat stance foot can take them: the ground wrench of
    the stance foot (Fx, Fz, My about the ankle) is affine in the torques at the current state (the
    C core's constrained forward dynamics with the stance foot flat, the swing foot free), so with
    Gamma(alpha) = u0 + alpha (u - u0), u0 the law's feedforward part and u its command, each of

        |Fx| <= mu_d Fz  (mu_d = ``friction_margin`` x the model's mu),
        x_CoP = (My - hp Fx) / Fz on ``cop_margin`` of the sole,   Fz >= 0

    is linear in alpha, and the largest alpha in [0, 1] that keeps all those the feedforward torques
    keep is exact (a constraint the feedforward already breaks: alpha only limited if the feedback
    makes it worse). A push that would have the feedback slide the foot or roll it onto an edge
    gets the part of the feedback the foot can take (the law designed for the sticking flat foot
    stays valid). Per sample one forward-dynamics call of the core (a few microseconds of C), a
    second one only where the command breaks a constraint; off the flat single stance (the foot on
    a corner, double support) nothing is done, nor at a state the core cannot resolve (the law's
    command is passed on)."""

    def __init__(self, gait, friction_margin=0.9, cop_margin=0.95, params=None):
        self._init = (gait, friction_margin, cop_margin, params)
        p = dict(gait.params, **(params or {}))
        self.core = _core.Core(gait.knee, {k: v for k, v in p.items() if k in _core.PARAM_NAMES})
        self.mu = float(friction_margin) * float(p["mu"])
        self.hp = float(p["hp"])
        m = 1.0 if cop_margin is None else float(cop_margin)
        self.edges = (-m * float(p["lp"]), m * (float(p["Lp"]) - float(p["lp"])))
        self.active = 0          # samples at which alpha < 1 (for studies)
        # the core's forward dynamics called straight into its work arrays (the Core method's argument
        # checks and copies cost more than the C)
        core = self.core
        self._r = _core._FD()
        self._F = np.frombuffer(self._r.F, dtype=float)
        w, wp = core._w, core._wp
        self._wX, self._wXd, self._wG = w["X"], w["Xd"], w["G"]
        self._fd = core._lib.b7_forward_dynamics
        self._args = (core._mref, wp["X"], wp["Xd"], wp["G"], _core.CONTACTS["flat"], _core.CONTACTS["none"],
                      ctypes.byref(self._r), core._reason, _core._REASON)

    def __reduce__(self):
        # pickled by its arguments (the ctypes bindings are rebuilt)
        return (StanceGuard, self._init)

    def wrench(self, X, Xd, u):
        """(Fx, Fz, My) (N, N, N.m about the ankle) of the flat left foot at (X, X') (9 each) and the
        torques u (6), the right foot free: the core's constrained forward dynamics."""
        self._wX[:] = X
        self._wXd[:] = Xd
        self._wG[:] = u
        st = self._fd(*self._args)
        if st != 0:
            raise _core.CoreError(st, self.core._reason.value.decode())
        F = self._F
        return float(F[0]), float(F[1]), float(F[2])

    def margins(self, F):
        """The constraints g(F) <= 0 (N): Fx - mu_d Fz, -Fx - mu_d Fz, CoP behind the toe edge and
        ahead of the heel edge (times Fz), -Fz."""
        fx, fz, my = F
        m = my - self.hp * fx
        lo, hi = self.edges
        return (fx - self.mu * fz, -fx - self.mu * fz, m - hi * fz, lo * fz - m, -fz)

    def __call__(self, u, u0, X, Xd, kinds):
        if kinds[0] != 1 or kinds[1] != 0:
            return u
        try:
            g1 = self.margins(self.wrench(X, Xd, u))
            if max(g1) <= 0.0:
                return u
            g0 = self.margins(self.wrench(X, Xd, u0))
        except _core.CoreError:
            return u
        alpha = 1.0
        for a, b in zip(g0, g1):
            if b > 0.0 and b > a:
                alpha = min(alpha, a / (a - b) if a < 0.0 else 0.0)
        if alpha < 1.0:
            self.active += 1
            u = u0 + alpha * (u - u0)
        return u


class GainScheduleLaw:
    """u_j = u_ff[j] - K[j] (z - z_ref[j]) with z = (p, p') of the stance frame: a time-varying
    linear law over precomputed buffers (one gather, one 6 x 12 product per sample; past the end of
    the schedule, a late touchdown, the last entry is held)."""

    #: s: how long :class:`Walker` holds the last torques after the landing foot's first corner
    #: touched, waiting for the second (the law runs from the next sample on: with the stance foot
    #: on one corner it leaves the ankle free, :func:`_stance_ankle`)
    land_hold = 0.0

    def __init__(self, uff, zref, K, dt, ankle=None, guard=None):
        self.guard = guard
        self.uff, self.zref, self.K, self.dt = np.asarray(uff), np.asarray(zref), np.asarray(K), float(dt)
        self.n = len(self.uff)
        self._z = np.empty(12)
        self.ankle = None if ankle is None else [tuple(map(float, a)) for a in np.asarray(ankle)[:self.n]]

    def __call__(self, j, X, Xd, kinds):
        jj = j if j < self.n else self.n - 1
        z = self._z
        z[:6] = X[1:7]
        z[6:] = Xd[1:7]
        z -= self.zref[jj]
        u = _stance_ankle(self.uff[jj] - self.K[jj] @ z, kinds, self.ankle, jj)
        if self.guard is not None:
            u = self.guard(u, _stance_ankle(self.uff[jj].copy(), kinds, self.ankle, jj), X, Xd, kinds)
        return u

    def gain(self, j, z=None):
        """d Gamma / d z at sample j (6 x 12)."""
        return -self.K[min(j, self.n - 1)]


class PhaseScheduleLaw:
    """u = u_ff(s) - K(s) (z - z_ref(s)) with the schedule's index s (fractional, in samples) read
    from the state, not from the clock: s is where the design's phase theta_ref reaches the
    measured theta = c . p (:func:`phase_vector`: the hip's horizontal position over the stance
    ankle, monotone over a step). A push that speeds the body up or slows it down moves it along
    the schedule, so the swing leg stays synchronised with the stance leg and lands where designed
    (the orbital / transverse idea of Shiriaev and Manchester); only deviations transverse to the
    orbit are fed back (the design: :func:`lqr` with ``index='phase'``).

    The schedule (nodes at the samples j dt, as in :class:`GainScheduleLaw`) is interpolated by
    cubic splines in s (C2, so the law is smooth on the orbit, which sits on the nodes, and whole
    steps can be differenced); theta_ref's spline is inverted by Newton from the linear guess. Per
    sample: a bisection in a list, a few float operations, one 4 x 90 product and one 6 x 12 one.
    Past the ends of the schedule (the state behind its start, or a late touchdown past its end)
    the end entries are held. The stance ankle as in :class:`GainScheduleLaw` (``ankle``)."""

    land_hold = 0.0      # as GainScheduleLaw's

    def __init__(self, uff, zref, K, dt, c, ankle=None, guard=None):
        import bisect
        self.guard = guard
        from scipy.interpolate import CubicSpline
        uff, zref, K = np.asarray(uff, dtype=float), np.asarray(zref, dtype=float), np.asarray(K, dtype=float)
        self.c = np.asarray(c, dtype=float)
        self.dt = float(dt)
        theta = zref[:, :6] @ self.c
        bad = np.where(np.diff(theta) <= 0)[0]
        n = int(bad[0]) + 1 if len(bad) else len(theta)
        if n < 4:
            raise ValueError("PhaseScheduleLaw: the phase c . p of the design is not increasing over its first "
                             f"samples (theta_ref = {theta[:4]}): choose another phase vector")
        self.n = n
        self.uff, self.zref, self.K = uff[:n], zref[:n], K[:n]
        tab = np.hstack([uff[:n], zref[:n], K[:n].reshape(n, 72)])
        knots = np.arange(n, dtype=float)
        # per segment i (s in [i, i + 1], u = s - i): value = [u^3, u^2, u, 1] @ coef[i]
        self._coef = np.ascontiguousarray(CubicSpline(knots, tab, axis=0).c.transpose(1, 0, 2))
        self._tc = [tuple(map(float, r)) for r in CubicSpline(knots, theta[:n]).c.T]
        self.theta = theta[:n]
        self._thl = list(map(float, theta[:n]))
        self._bisect = bisect.bisect_right
        self._z = np.empty(12)
        self._w = np.empty(4)
        self._w[3] = 1.0
        self._cl = list(map(float, self.c))
        self.ankle = None if ankle is None else [tuple(map(float, a)) for a in np.asarray(ankle)[:n]]

    def index(self, theta):
        """The fractional sample index s (-1 .. n-1, clamped) at which the design's phase is theta."""
        i = self._bisect(self._thl, theta) - 1
        if i >= self.n - 1:
            return float(self.n - 1)
        # behind the first node (a section state a little behind the design's: the orbit's own start
        # sits there) the first segment's cubic is extrapolated, down to one sample, so the law
        # stays smooth at the section
        i = max(i, 0)
        c3, c2, c1, c0 = self._tc[i]
        u = (theta - self._thl[i]) / (self._thl[i + 1] - self._thl[i])
        if u < -1.0:
            return -1.0
        for _ in range(3):
            u -= (c0 - theta + u * (c1 + u * (c2 + u * c3))) / (c1 + u * (2 * c2 + 3 * u * c3))
        return i + min(1.0, max(-1.0 if i == 0 else 0.0, u))

    def entry(self, s):
        """(u_ff, z_ref, K) of the schedule at the fractional index s."""
        i = min(int(s), self.n - 2) if s > 0 else 0
        u = s - i
        w = self._w
        w[2] = u
        w[1] = u * u
        w[0] = u * u * u
        a = w @ self._coef[i]
        return a[:6], a[6:18], a[18:].reshape(6, 12)

    def __call__(self, j, X, Xd, kinds):
        z = self._z
        z[:6] = X[1:7]
        z[6:] = Xd[1:7]
        c = self._cl
        theta = c[0] * z[0] + c[1] * z[1] + c[2] * z[2] + c[3] * z[3] + c[4] * z[4] + c[5] * z[5]
        sidx = self.index(theta)
        uff, zref, K = self.entry(sidx)
        ja = int(sidx + 0.5) if sidx > 0 else 0
        u = _stance_ankle(uff - K @ (z - zref), kinds, self.ankle, ja)
        if self.guard is not None:
            u = self.guard(u, _stance_ankle(uff.copy(), kinds, self.ankle, ja), X, Xd, kinds)
        return u

    def jacobian(self, X, Xd, kinds=(1, 0)):
        """d Gamma / d z (6 x 12) of the law at the state (X, X') of the stance frame, exact:
        -K(s) + (u_ff'(s) + K(s) z_ref'(s) - K'(s) (z - z_ref(s))) c~^T / theta_ref'(s), with s the
        state's index (primes: d/ds of the splines); held ends: -K; the stance ankle's row 0 where
        :func:`_stance_ankle` holds or clips it. The stance guard (:class:`StanceGuard`, inactive on
        and near the orbit) is not differentiated."""
        z = np.concatenate([np.asarray(X, dtype=float)[1:7], np.asarray(Xd, dtype=float)[1:7]])
        theta = float(self.c @ z[:6])
        s = self.index(theta)
        uff, zref, K = self.entry(s)
        out = -K.copy()
        if -1.0 < s < self.n - 1:
            i = min(int(s), self.n - 2) if s > 0 else 0
            u = s - i
            dw = np.array([3 * u * u, 2 * u, 1.0, 0.0])
            d = dw @ self._coef[i]
            dth = float(dw @ np.array(self._tc[i]))
            dK = d[18:].reshape(6, 12)
            ct = np.concatenate([self.c, np.zeros(6)])
            out += np.outer(d[:6] + K @ d[6:18] - dK @ (z - zref), ct) / dth
        u0 = (uff - K @ (z - zref))[0]
        if kinds[0] != 1:
            out[0] = 0.0
        elif self.ankle is not None:
            lo, hi = self.ankle[min(int(s + 0.5), len(self.ankle) - 1) if s > 0 else 0]
            if not lo <= u0 <= hi:
                out[0] = 0.0
        return out

    def _slope(self, j):
        """d(table)/ds and d(theta_ref)/ds at node j (the splines' derivatives)."""
        if j < self.n - 1:
            return self._coef[j, 2], self._tc[j][2]
        c = self._coef[-1]
        t = self._tc[-1]
        return 3 * c[0] + 2 * c[1] + c[2], 3 * t[0] + 2 * t[1] + t[2]

    def gain(self, j):
        """d Gamma / d z (6 x 12) on the orbit at node j: -K_j (I - z_ref' c~^T / theta') + u_ff' c~^T /
        theta' (primes: the splines' derivatives per sample at the node)."""
        j = min(max(int(j), 0), self.n - 1)
        d, dth = self._slope(j)
        ct = np.concatenate([self.c, np.zeros(6)])
        K = self.K[j]
        Pi = np.eye(12) - np.outer(d[6:18], ct) / dth
        return -K @ Pi + np.outer(d[:6], ct) / dth


def phase_vector(gait, s=0.5):
    """c (6): the gradient of the hip's horizontal position over the stance ankle (m) w.r.t. p =
    q1..q6 on the flat stance, at the design's phase s (the stance leg's geometry: for the CK
    knee ~(l1, l2, 0, 0, 0, 0) at small angles). theta = c . p is the phase of
    :class:`PhaseScheduleLaw`; its rate along the design is about the walking speed."""
    core = _core.Core(gait.knee, {k: v for k, v in gait.params.items() if k in _core.PARAM_NAMES})
    X = gait.sample(s=[s])[1][0].copy()
    X[0] = 0.0
    A, _, _ = core.contact_rows("left", "flat", X)
    return -A[0, 1:7]


def law_gain(law, j, X, Xd, N, M, h=1e-6):
    """The law's derivative d Gamma / d z (6 x 12) at sample j and the state (X, X') of the stance
    frame: exact for a gain schedule, else central differences of the law (a smooth function of
    the measured state) along the tangent directions of the flat stance (X += N dp, X' += N dp' +
    M dp)."""
    if isinstance(law, GainScheduleLaw):
        return law.gain(j)
    if isinstance(law, PhaseScheduleLaw):
        return law.jacobian(X, Xd)
    if isinstance(law, FeedforwardLaw):
        return np.zeros((6, 12))
    out = np.zeros((6, 12))
    for c in range(12):
        dX = h * N[:, c] if c < 6 else np.zeros(9)
        dXd = h * M[:, c] if c < 6 else h * N[:, c - 6]
        out[:, c] = (np.asarray(law(j, X + dX, Xd + dXd, (1, 0))) - np.asarray(law(j, X - dX, Xd - dXd, (1, 0)))) / (2 * h)
    return out


# ---- the step map ------------------------------------------------------------------------------

@dataclass
class StepMap:
    """The step-to-step map's Jacobian at the orbit (see :func:`step_map`).

    ``J`` (12 x 12): d z_next / d z at the section state ``z`` (deviations of (p, p') of the stance
    frame just after touchdown, rad and rad/s); ``multipliers``: its eigenvalues, largest modulus
    first; ``piece``: which piece of the piecewise-smooth map J is (``PIECES``: 'flat-heel' /
    'flat-toe' the foot lands flat, timed by its heel / toe; 'heel' / 'toe' that corner lands first,
    the other a moment later); ``pieces``: every piece the route found; ``period``: the step time (s)
    from that section state; ``method``; ``law``: the walking law; ``details``: by-products.
    """
    J: np.ndarray
    multipliers: np.ndarray
    method: str
    z: np.ndarray
    period: float
    piece: str
    pieces: dict
    law: object = None
    details: dict = field(default_factory=dict)

    @property
    def spectral_radius(self):
        """Largest modulus of the multipliers."""
        return float(np.abs(self.multipliers[0]))


def multipliers(J):
    """Eigenvalues of J, largest modulus first."""
    lam = np.linalg.eigvals(J)
    return lam[np.argsort(-np.abs(lam), kind="stable")]


def _law_for(gait, controller, dt):
    if controller is None:
        return FeedforwardLaw(gait, dt)
    if isinstance(controller, str):
        if controller == "computed-torque":
            return ComputedTorqueLaw(gait, dt)
        raise ValueError(f"controller = {controller!r}: must be None, 'computed-torque' or a controller object")
    return getattr(controller, "law", controller)


def _start_dict(X, Xd):
    st = dict(zip(X_NAMES, map(float, X)))
    st.update(zip(XD_NAMES, map(float, Xd)))
    return st


def fixed_point(gait, law, *, fmu=None, params=None, dt=1e-3, steps=8, tolerance=1e-12):
    """The section state (X, X' in the stance frame) of the sampled closed loop's periodic orbit:
    where the walk from the gait's start is after ``steps`` steps (a stable loop converges there
    geometrically); also the section states z of every step (steps x 12)."""
    w = Walker(gait, fmu=fmu, params=params, dt=dt, tolerance=tolerance)
    w.start(gait.start)
    last = {}

    def keep(t, stance, X, Xd):
        last["X"], last["Xd"], last["stance"] = X.copy(), Xd.copy(), stance
    td = w.walk(law, steps=steps, on_touchdown=keep, keep_log=False)
    w.inst.free()
    X, Xd = last["X"], last["Xd"]
    if last["stance"] == "right":
        X, Xd = X[_SWAP], Xd[_SWAP]
    return X, Xd, np.array([z for _, _, z in td])


def _first_corner(gait, X, Xd):
    """The corner of the landing (right) foot that reaches the ground first from the pre-impact state
    (X, X'): the smaller time to the ground z / -z' (the C core's corner rows)."""
    core = _core.Core(gait.knee, {k: v for k, v in gait.params.items() if k in _core.PARAM_NAMES})
    t = {}
    for c in ("heel", "toe"):
        A, _, pos = core.contact_rows("right", c, X, Xd)
        vz = A[1] @ Xd
        # a corner already at the ground (struck before, |z| within the FMU's touch tolerance) or not
        # coming down does not time the landing
        t[c] = max(pos[1], 0.0) / -vz if vz < -1e-2 else np.inf
    if np.isinf(min(t.values())):
        return "heel"
    return min(t, key=t.get)


def _walk_one(gait, law, X, Xd, *, fmu, params, dt, tolerance, substeps=1, trace=None):
    """One step from (X, X') (stance left): (z at the start as the FMU took it, z at the next
    section, touchdown time, landing corners)."""
    w = Walker(gait, fmu=fmu, params=params, dt=dt, substeps=substeps, tolerance=tolerance)
    try:
        w.start(_start_dict(X, Xd))
        z0 = minimal_state(*w.state()[:2])
        td = w.walk(law, steps=1, trace=trace)
        return z0, td[0][2], td[0][0], w.landings[0], _first_corner(gait, *w.pre_states[0])
    finally:
        w.inst.free()


PIECES = ("flat-heel", "flat-toe", "heel", "toe")


def step_map(gait, controller=None, *, fmu=None, params=None, dt=None, method="variational", piece=None,
             h=1e-6, rk4_steps=2, tolerance=1e-12, base=None, fixed_point_steps=8):
    """The Jacobian of the step-to-step map of walking ``gait`` with ``controller`` on the FMU (the
    section just after the landing foot is down, minimal coordinates z = (p, p') of the stance
    frame, deviations from the gait's section state), and its eigenvalues, the Floquet multipliers.
    See the module docstring for the section, the two routes and the two pieces of the map.

    Parameters
    ----------
    gait : Gait
    controller : None, 'computed-torque', or a controller from :func:`lqr` (anything with ``law``)
        None: open loop (the designed torques at the middle of each sample interval, the phase
        restarted at each touchdown); the orbit is then unstable and the map is taken at the gait's
        start. With a controller: at the fixed point of the sampled closed loop (:func:`fixed_point`).
    dt : float, optional
        Sample period (s); default the controller's ``dt``, else 1 ms.
    method : 'variational' or 'fd'
    piece : one of ``PIECES`` or None
        The piece of the map J belongs to (default: the one of the orbit's own landing sequence;
        every piece the route found is in ``pieces``).
    h : float
        Perturbation of the finite differences (rad, rad/s).
    rk4_steps : int
        RK4 steps of the variational equation per sample interval.
    tolerance : float
        The FMU's solver_tolerance for these walks.
    base : (X, X') of the stance frame, optional
        The section state to linearise at (default: see ``controller``).

    Returns
    -------
    StepMap
    """
    if method not in ("variational", "fd"):
        raise ValueError(f"method = {method!r}: must be 'variational' or 'fd'")
    if piece is not None and piece not in PIECES:
        raise ValueError(f"piece = {piece!r}: must be one of {', '.join(PIECES)} or None")
    if dt is None:
        dt = float(getattr(controller, "dt", 1e-3)) if controller is not None and not isinstance(controller, str) else 1e-3
    law = _law_for(gait, controller, dt)
    zs = None
    if controller is None:
        if method == "fd":
            raise ValueError("method = 'fd' needs a controller: the open-loop orbit is unstable (multipliers of "
                             "order 1e7), the FMU's open-loop step from the gait's start leaves the orbit before "
                             "the touchdown, so whole steps cannot be differenced; the variational route "
                             "linearises along the design")
        mdl = sampled_model(gait, dt, fmu=fmu, params=params, m=rk4_steps)
        Phi = np.eye(12)
        for P in mdl["Phi"]:
            Phi = P @ Phi
        pieces = {k: S @ Phi for k, S in mdl["S"].items()}
        return _finish(pieces, piece, "variational", _state_of_start(gait), gait.period, law, {"model": mdl})
    if base is not None:
        X0, Xd0 = (np.asarray(v, dtype=float) for v in base)
    elif controller is None:
        X0 = np.array([gait.start[n] for n in X_NAMES])
        Xd0 = np.array([gait.start[n] for n in XD_NAMES])
    else:
        X0, Xd0, zs = fixed_point(gait, law, params=params, fmu=fmu, dt=dt, tolerance=tolerance,
                                  steps=fixed_point_steps)
    route = _variational if method == "variational" else _finite_differences
    pieces, T, details = route(gait, law, X0, Xd0, fmu=fmu, params=params, dt=dt, tolerance=tolerance,
                               **({"m": rk4_steps} if method == "variational" else {"h": h}))
    details["section_states"] = zs
    return _finish(pieces, piece, method, minimal_state(X0, Xd0), T, law, details)


def _state_of_start(gait):
    return minimal_state([gait.start[n] for n in X_NAMES], [gait.start[n] for n in XD_NAMES])


def _finish(pieces, piece, method, z, T, law, details):
    if piece is None and details.get("landing_piece") in pieces:
        piece = details["landing_piece"]
    if piece is None:
        if not pieces:
            raise RuntimeError("step_map: no piece of the map found (every finite-difference column mixed "
                               "landings: a smaller h?)")
        # the flat landing (both corners within the FMU's touch tolerance) if found, else the
        # sequence found; of two candidates the less stable one
        cand = [k for k in ("flat-heel", "flat-toe") if k in pieces] or list(pieces)
        piece = max(cand, key=lambda k: np.abs(multipliers(pieces[k])[0]))
    elif piece not in pieces:
        raise ValueError(f"piece = {piece!r}: not found by this route (pieces: {sorted(pieces)})")
    J = pieces[piece]
    return StepMap(J=J, multipliers=multipliers(J), method=method, z=z, period=T, piece=piece, pieces=pieces,
                   law=law, details=details)


def _tangent(gait, X, Xd, params=None, fmu=None):
    """N, M (9 x 6) of the stance-flat chart at (X, X')."""
    from .linear import linearize_trajectory
    L = linearize_trajectory(X, Xd, np.zeros(6), knee=gait.knee, contact_left="flat", contact_right="none",
                             params=dict(gait.params, **(params or {})), fmu=fmu,
                             coordinates=["q1", "q2", "q3", "q4", "q5", "q6"])
    return L.N[0], L.M[0]


def _finite_differences(gait, law, X0, Xd0, *, fmu, params, dt, tolerance, h):
    """The pieces of J from differences of whole steps walked along +-h e_j and +-2 h e_j of each
    of the 12 directions. A column whose four steps land the same way (the map is smooth along it)
    is the fourth-order central difference (8 (f(h) - f(-h)) - (f(2h) - f(-2h))) / 12, given to that
    piece; otherwise each side whose two steps land the same way is a one-sided second-order
    difference (4 (f(h) - f(0)) - (f(2h) - f(0))) / 2, given to the piece of that side."""
    N, M = _tangent(gait, X0, Xd0, params, fmu)
    z0, zn0, t0, _, _ = _walk_one(gait, law, X0, Xd0, fmu=fmu, params=params, dt=dt, tolerance=tolerance)

    def run(c, a):
        X, Xd = X0.copy(), Xd0.copy()
        if c < 6:
            X += a * N[:, c]
            Xd += a * M[:, c]
        else:
            Xd += a * N[:, c - 6]
        za, zb, _, land, first = _walk_one(gait, law, X, Xd, fmu=fmu, params=params, dt=dt, tolerance=tolerance)
        return za - z0, zb - zn0, land, first
    cols, dzs = {}, {}
    firsts = []
    central = {}
    for c in range(12):
        side = {}
        for sgn in (1, -1):
            a1, b1, land1, f1 = run(c, sgn * h)
            a2, b2, land2, f2 = run(c, 2 * sgn * h)
            key1 = _piece_name(land1, f1)
            key = key1 if key1 == _piece_name(land2, f2) else "mixed"
            firsts.append((c, sgn, key))
            side[sgn] = (a1, b1, a2, b2, key)
            if key not in cols or c not in cols[key]:
                cols.setdefault(key, {})[c] = sgn * (4 * b1 - b2) / 2
                dzs.setdefault(key, {})[c] = sgn * (4 * a1 - a2) / 2
        (ap1, bp1, ap2, bp2, kp), (am1, bm1, am2, bm2, km) = side[1], side[-1]
        if kp == km != "mixed":
            cols[kp][c] = (8 * (bp1 - bm1) - (bp2 - bm2)) / 12
            dzs[kp][c] = (8 * (ap1 - am1) - (ap2 - am2)) / 12
            central[c] = kp
    pieces = {}
    for key in cols:
        if key == "mixed" or len(cols[key]) < 12:
            continue
        dZ = np.column_stack([dzs[key][c] for c in range(12)])
        dZn = np.column_stack([cols[key][c] for c in range(12)])
        pieces[key] = dZn @ np.linalg.inv(dZ)
    partial = {key: (dzs[key], cols[key]) for key in cols}
    return pieces, t0, {"sides": firsts, "central": central, "columns": partial, "walks": 48 + 1}


def _piece_name(landing, first):
    """'flat-heel' / 'flat-toe': both corners touched together (within the FMU's touch tolerance),
    timed by the first corner; 'heel' / 'toe': that corner first, the other after it."""
    if landing and landing[0] == "flat":
        return "flat-" + first
    return landing[0] if landing else "none"


def _impact_jac(core, X, Xd, contacts, h=1e-7):
    """D (18 x 18): derivative of the plastic impact map (X, X'-) -> (X, X'+) onto ``contacts``
    (central differences of the C core's impact)."""
    D = np.zeros((18, 18))
    D[:9, :9] = np.eye(9)
    for c in range(18):
        dX, dXd = np.zeros(9), np.zeros(9)
        (dX if c < 9 else dXd)[c % 9] = h
        p = core.impact(X + dX, Xd + dXd, *contacts)[0]
        m = core.impact(X - dX, Xd - dXd, *contacts)[0]
        D[9:, c] = (p - m) / (2 * h)
    return D


def _variational(gait, law, X0, Xd0, *, fmu, params, dt, tolerance, m, landing_h=1e-7):
    from .linear import linearize_trajectory
    allp = dict(gait.params, **(params or {}))
    trace = []
    _walk_one(gait, law, X0, Xd0, fmu=fmu, params=params, dt=dt, tolerance=tolerance, substeps=2 * m,
              trace=trace)
    js = np.array([r[1] for r in trace])
    tau = np.array([r[2] for r in trace])
    Xs = np.array([r[3] for r in trace])
    Xds = np.array([r[4] for r in trace])
    Gs = np.array([r[5] for r in trace])
    ph = np.array([r[6] for r in trace])
    kw = dict(knee=gait.knee, params=allp, fmu=fmu)
    st = np.where(ph == 0)[0]
    L = linearize_trajectory(Xs[st], Xds[st], Gs[st], contact_left="flat", contact_right="none",
                             coordinates=["q1", "q2", "q3", "q4", "q5", "q6"], outputs=("FzL",), **kw)
    li = {r: q for q, r in enumerate(st)}          # trace row -> index in L
    fl = np.where(ph == 1)[0]
    Lf = (linearize_trajectory(Xs[fl], Xds[fl], Gs[fl], contact_left="none", contact_right="none", **kw)
          if len(fl) else None)
    lf = {r: q for q, r in enumerate(fl)}
    Phi = np.eye(12)
    Phis = []
    samples = np.unique(js)
    for j in samples:
        Phis.append(Phi)
        rows = np.where(js == j)[0]
        r0 = rows[0]
        K = law_gain(law, int(j), Xs[r0], Xds[r0], L.N[li[r0]], L.M[li[r0]])
        srows = [r for r in rows if ph[r] == 0]
        if (len(srows) - 1) % 2:
            raise RuntimeError(f"internal: sample {j} has an odd number of stance sub-intervals")
        Y = np.eye(12)
        for r in srows[:-1:2]:
            a, b_, c = li[r], li[r + 1], li[r + 2]
            Y = _rk4_cl(Y, L.A[a], L.A[b_], L.A[c], L.B[a], L.B[b_], L.B[c], K, tau[r + 2] - tau[r])
        if j != samples[-1] or not len(fl):
            Phi = Y @ Phi
            continue
        # the stance foot lifts off before the touchdown: the lift-off event (FzL = 0) in full
        # coordinates, then the flight phase (18 states) up to the pre-impact state
        r_lo = srows[-1]
        q = li[r_lo]
        T_lo = _chart_matrix(L.N[q], L.M[q])
        f_st = np.concatenate([Xds[r_lo], L.Xdd[q]])
        frows = [r for r in rows if ph[r] == 1]
        r_up = frows[0]                            # just after the event
        core = _core.Core(gait.knee, {k: v for k, v in allp.items() if k in _core.PARAM_NAMES})
        jump = np.abs(Xds[r_up] - Xds[r_lo]).max()
        strike = None
        if jump > 1e-3:
            # not a plain lift-off: a corner of the landing foot struck the ground at that instant
            # (plastic impact, the rear foot released, the struck corner free again after it): the
            # event is that corner reaching the ground
            hts = {c: abs(core.contact_rows("right", c, Xs[r_lo])[2][1]) for c in ("heel", "toe")}
            strike = min(hts, key=hts.get)
            Xd_up = core.impact(Xs[r_lo], Xds[r_lo], "none", strike)[0]
            f_up = np.concatenate([Xd_up, linearize_trajectory(Xs[r_lo], Xd_up, Gs[r_lo], contact_left="none",
                                                               contact_right="none", **kw).Xdd[0]])
            D = _impact_jac(core, Xs[r_lo], Xds[r_lo], ("none", strike))
            A_c, _, _ = core.contact_rows("right", strike, Xs[r_lo])
            gam = np.concatenate([A_c[1], np.zeros(9)])
            S_lo = D + np.outer(f_up - D @ f_st, gam) / (gam @ f_st)
        else:
            f_fl = np.concatenate([Xds[r_lo], linearize_trajectory(Xs[r_lo], Xds[r_lo], Gs[r_lo], contact_left="none",
                                                                   contact_right="none", **kw).Xdd[0]])
            gam = L.extra[q, 0, :18]
            S_lo = np.eye(18) + np.outer(f_fl - f_st, gam) / (gam @ f_st)
        Yf = S_lo @ T_lo @ Y @ Phi                 # 18 x 12: full deviation per dz_0
        Kf = K @ Phi                               # the held torque's deviation per dz_0
        if (len(frows) - 1) % 2:
            raise RuntimeError("internal: an odd number of flight sub-intervals")
        # the few nanoseconds stepped over at the event: one explicit step of the flight field
        a = lf[r_up]
        Yf = Yf + (tau[r_up] - tau[r_lo]) * (Lf.A[a] @ Yf + Lf.B[a] @ Kf)
        for r in frows[:-1:2]:
            a, b_, c = lf[r], lf[r + 1], lf[r + 2]
            Yf = _rk4_cl(Yf, Lf.A[a], Lf.A[b_], Lf.A[c], Lf.B[a], Lf.B[b_], Lf.B[c], Kf, tau[r + 2] - tau[r])
        last = frows[-1]
        chain = LandingChain(gait, params)
        Jl, name, info = chain.jacobian(np.concatenate([Xs[last], Xds[last]]), Gs[last],
                                        (("none", "none"), (0, 0), (0.0, 0.0)), np.eye(18), h=landing_h)
        pieces = {name: Jl @ Yf + info["dz_dGamma"] @ Kf}
        details = {"Phi_samples": Phis, "trace": (js, tau, Xs, Xds, Gs, ph), "lin": L, "landing": info,
                   "landing_piece": name,
                   "liftoff": float(tau[r_lo]), "tau_impact": float(tau[-1]), "flight": True, "strike": strike}
        return pieces, float(tau[-1]), details
    q = li[len(trace) - 1]
    chain = LandingChain(gait, params)
    anchors = (chain.core.contact_rows("left", "flat", Xs[-1])[2][0], 0.0)
    Jl, name, info = chain.jacobian(np.concatenate([Xs[-1], Xds[-1]]), Gs[-1], (("flat", "none"), (0, 0), anchors),
                                    _chart_matrix(L.N[q], L.M[q]), h=landing_h)
    # the torque held over the landing is the last sample's: its deviation K dz_j (z_j at that sample)
    pieces = {name: Jl @ Phi + info["dz_dGamma"] @ K @ Phis[-1]}
    details = {"Phi": Phi, "Phi_samples": Phis, "trace": (js, tau, Xs, Xds, Gs, ph), "lin": L, "landing": info,
               "landing_jacobian": Jl, "tau_impact": float(tau[-1]), "flight": False, "landing_piece": name}
    return pieces, float(tau[-1]), details


def _chart_matrix(N, M):
    """(18 x 12): dz (stance-flat minimal) -> (dX, dX')."""
    T_in = np.zeros((18, 12))
    T_in[:9, :6] = N
    T_in[9:, :6] = M
    T_in[9:, 6:] = N
    return T_in


def _rk4_cl(Y, A0, A1, A2, B0, B1, B2, K, h):
    """One RK4 step of Y' = A(t) Y + B(t) K (a torque deviation K per column held over the step)."""
    k1 = A0 @ Y + B0 @ K
    k2 = A1 @ (Y + 0.5 * h * k1) + B1 @ K
    k3 = A1 @ (Y + 0.5 * h * k2) + B1 @ K
    k4 = A2 @ (Y + h * k3) + B2 @ K
    return Y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def landing_saltation(gait, Xm, Xdm, Gm, f_minus, T_in, *, fmu=None, params=None):
    """The saltation matrices of the landing at the pre-impact state (Xm, X'm) with the torque Gm
    held, for each piece (``PIECES``): dz of the next section per deviation d(X, X') = T_in dw just
    before the touchdown (T_in: 18 x m, e.g. the stance chart, :func:`_chart_matrix`); f_minus
    the vector field (X', X'') there.

    In full coordinates x = (X, X'): the first corner's event (plastic impact D1 onto it, the
    fixed-time saltation S1 = D1 + (f1 - D1 f-) g1^T / (g1^T f-), g1 its height), then at once the
    second corner's event and the section there: S2 = D2 (I - f1 g2^T / (g2^T f1)) (D2 the impact
    onto the flat foot). f- and f1 are the vector fields (X', X'') before and after the first impact,
    from the FMU; the impact maps' derivatives by central differences of the C core's impact.

    These are sticking impacts with the rear foot free: the design model of :func:`lqr` (the design
    lands flat, on the boundary of the pieces). What the FMU does at a landing, with friction, is
    :class:`LandingChain` (the variational route of :func:`step_map`)."""
    from .linear import linearize_trajectory
    allp = dict(gait.params, **(params or {}))
    core = _core.Core(gait.knee, {k: v for k, v in allp.items() if k in _core.PARAM_NAMES})
    rear = "none"
    P_out = np.zeros((12, 18))
    P_out[:6, :9] = np.eye(9)[_SWAP][1:7]
    P_out[6:, 9:] = np.eye(9)[_SWAP][1:7]

    def field(Xd_, kinds):
        Lc = linearize_trajectory(Xm, Xd_, Gm, knee=gait.knee, contact_left=kinds[0], contact_right=kinds[1],
                                  params=allp, fmu=fmu)
        return np.concatenate([Xd_, Lc.Xdd[0]])

    def height_grad(c):
        A, _, _ = core.contact_rows("right", c, Xm)
        return np.concatenate([A[1], np.zeros(9)])
    out = {}
    for first, second in (("heel", "toe"), ("toe", "heel")):
        Xd1 = core.impact(Xm, Xdm, rear, first)[0]
        f1 = field(Xd1, (rear, first))
        g1, g2 = height_grad(first), height_grad(second)
        D1 = _impact_jac(core, Xm, Xdm, (rear, first))
        D2 = _impact_jac(core, Xm, Xd1, (rear, "flat"))
        S1 = D1 + np.outer(f1 - D1 @ f_minus, g1) / (g1 @ f_minus)
        S2 = D2 @ (np.eye(18) - np.outer(f1, g2) / (g2 @ f1))
        out[first] = P_out @ S2 @ S1 @ T_in
    # both corners together (the FMU merges corners within its touch tolerance, 1e-9 m): one flat
    # impact, at the time the first corner reaches the ground; the section at that event
    Df = _impact_jac(core, Xm, Xdm, (rear, "flat"))
    for c in ("heel", "toe"):
        g = height_grad(c)
        out["flat-" + c] = P_out @ Df @ (np.eye(18) - np.outer(f_minus, g) / (g @ f_minus)) @ T_in
    return out


# ---- the landing as the C core resolves it ------------------------------------------------------

#: bit of each corner in the core's event trigger mask (left heel, left toe, right heel, right toe)
_CORNER_BIT = {("left", "heel"): 0, ("left", "toe"): 1, ("right", "heel"): 2, ("right", "toe"): 3}


class LandingChain:
    """The landing of the swing (right) foot as the FMU takes it, as a smooth map of the state at a
    fixed time just before it: the flow in the current mode to the first corner's touchdown (its
    time located by Newton), the C core's own event resolution there (``b7_contact_resolve``: the
    unilateral impact with Coulomb friction, the stick/slide and corner sets enumerated, the Zeno
    rule, the mode selection that releases the rear foot, the projection), the flow in the mode it
    left (e.g. on the sliding toe) to the second corner's touchdown, its resolution, and the section
    state z (12) of the new stance foot, flat, at that instant.

    The flows between the events last microseconds: RK4 of the core's forward dynamics in the
    mode, with the slip state (``b7_forward_dynamics_ct``). Differentiated by central differences
    (:meth:`jacobian`) this is the product of the events' saltation matrices and the short flows,
    with the jump maps of the model the FMU runs (a sticking plastic impact of the landing corner,
    as the saltation of the landing used to assume, is not what happens: the toe's sticking impulse
    leaves the friction cone, |Px| / Pz = 1.4 > mu = 0.8, so the toe strikes sliding, and the rear
    foot's toe is held in the impact by the Zeno rule before the rear foot is released)."""

    def __init__(self, gait, params=None):
        allp = dict(gait.params, **(params or {}))
        self.core = core = _core.Core(gait.knee, {k: v for k, v in allp.items() if k in _core.PARAM_NAMES})
        self._fd = core._lib.b7_forward_dynamics_ct     # the forward dynamics with the slip state (core.py's table)
        self._res = _core._FD()

    # the mode: (kinds (2), slips (2), anchors (2))
    def contacts(self, mode):
        kinds, slips, anchors = mode
        ct = self.core._contacts(kinds[0], kinds[1], anchors)
        ct.slip[0], ct.slip[1] = int(slips[0]), int(slips[1])
        return ct

    def field(self, x, G, mode):
        """(X', X'') in the mode."""
        X, Xd = np.ascontiguousarray(x[:9]), np.ascontiguousarray(x[9:])
        G = np.ascontiguousarray(G, dtype=float)
        ct = self.contacts(mode)
        self.core._call(self._fd, _core._ptr(X), _core._ptr(Xd), _core._ptr(G), ctypes.byref(ct),
                        ctypes.byref(self._res))
        return np.concatenate([Xd, np.frombuffer(self._res.Xdd, dtype=float)])

    def flow(self, x, G, mode, tau, h_max=1e-6):
        n = max(1, int(np.ceil(abs(tau) / h_max)))
        h = tau / n
        for _ in range(n):
            k1 = self.field(x, G, mode)
            k2 = self.field(x + 0.5 * h * k1, G, mode)
            k3 = self.field(x + 0.5 * h * k2, G, mode)
            k4 = self.field(x + h * k3, G, mode)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def height(self, x, corner):
        z, vz = self.core.corners(x[:9], x[9:])
        i = _CORNER_BIT[("right", corner)]
        return z[i], vz[i]

    def locate(self, x, G, mode, corner, tau=None):
        """The time (s, from x) at which ``corner`` of the right foot reaches the ground in the mode
        (Newton on its height), and the state there."""
        if tau is None:
            z, vz = self.height(x, corner)
            tau = -z / vz
        for _ in range(30):
            y = self.flow(x, G, mode, tau)
            z, vz = self.height(y, corner)
            if not vz < 0:
                raise RuntimeError(f"LandingChain: the right {corner} does not come down (vz = {vz:g} m/s)")
            step = -z / vz
            tau += step
            if abs(step) < 1e-15 or abs(z) < 1e-15:
                return tau, self.flow(x, G, mode, tau)
        raise RuntimeError(f"LandingChain: the touchdown of the right {corner} was not located (last height "
                           f"{z:.3g} m, time {tau:.6g} s, step {step:.3g} s)")

    def resolve(self, x, G, mode, corner):
        """The core's event resolution at x with ``corner`` of the right foot touching down:
        (state after, mode after, impulses (6))."""
        X, Xd = x[:9].copy(), x[9:].copy()
        G = np.ascontiguousarray(G, dtype=float)
        ct = self.contacts(mode)
        ev = _core._Event()
        self.core._call(self.core._lib.b7_contact_resolve, ctypes.c_double(0.0), _core._ptr(X), _core._ptr(Xd),
                        _core._ptr(G), ctypes.byref(ct), ctypes.c_int(1 << _CORNER_BIT[("right", corner)]),
                        ctypes.byref(ev))
        kinds = tuple(_core.CONTACT_NAMES[k] for k in ct.kind)
        return (np.concatenate([X, Xd]), (kinds, (int(ct.slip[0]), int(ct.slip[1])), tuple(ct.anchor_x)),
                np.array(ev.impulse))

    def __call__(self, x, G, mode, first, taus=(None, None)):
        """z (12) of the section from the state x (18) at a fixed time before the landing, in the
        mode; ``first`` the corner that touches first. Also the sequence (modes after each event,
        the event times from x)."""
        other = "heel" if first == "toe" else "toe"
        t1, y = self.locate(x, G, mode, first, taus[0])
        y, mode1, _ = self.resolve(y, G, mode, first)
        seq = [mode1[:2]]
        t2 = None
        if mode1[0][1] != "flat":
            if mode1[0][1] != first:
                raise RuntimeError(f"LandingChain: after the {first} touchdown the right foot is {mode1[0][1]!r}")
            t2, y = self.locate(y, G, mode1, other, taus[1])
            y, mode2, _ = self.resolve(y, G, mode1, other)
            seq.append(mode2[:2])
            if mode2[0][1] != "flat":
                raise RuntimeError(f"LandingChain: after both touchdowns the right foot is {mode2[0][1]!r}")
            mode1 = mode2
        y = self.flow(y, G, mode1, SECTION_DELAY)       # the section as the walking loop takes it
        return minimal_state(y[:9], y[9:], "right"), tuple(seq), (t1, t2), y

    def first_corner(self, x):
        """The corner of the right foot nearer to the ground in time (height / descent rate)."""
        t = {}
        for c in ("heel", "toe"):
            z, vz = self.height(x, c)
            t[c] = max(z, 0.0) / -vz if vz < 0 else np.inf
        return min(t, key=t.get)

    def jacobian(self, x, G, mode, T_in, h=1e-7, h_min=1e-10):
        """dz / dw (12 x m) of the section state per deviation dx = T_in dw at x (central differences
        along T_in's columns, each scaled to a step of h; h divided by 10, down to h_min, while a
        step changes the landing's sequence: the orbit near a boundary of two pieces), the piece's
        name ('heel' / 'toe': that corner first, the other a moment later; 'flat-heel' / 'flat-toe':
        both in one event, timed by that corner) and the nominal sequence. (h = 1e-7: at 1e-9 the
        round-off of the event location and projections shows, 1e-4 of J's largest entry on RK.)"""
        first = self.first_corner(x)
        z0, seq, taus, y = self(x, G, mode, first)
        J = np.zeros((12, T_in.shape[1]))
        for c in range(T_in.shape[1]):
            v = T_in[:, c]
            hc = h
            while True:
                s = hc / np.abs(v).max()
                zp, sp, _, _ = self(x + s * v, G, mode, first, taus)
                zm, sm, _, _ = self(x - s * v, G, mode, first, taus)
                if sp == seq and sm == seq:
                    break
                if hc / 10 < h_min:
                    raise RuntimeError(f"LandingChain: column {c}: the landing changes its sequence ({sp}, {sm} vs "
                                       f"{seq}) within a difference step of {hc:g}: the orbit is on a boundary of two "
                                       "pieces")
                hc /= 10
            J[:, c] = (zp - zm) / (2 * s)
        # the torques held over the landing (the flows between the events depend on them)
        JG = np.zeros((12, 6))
        for c in range(6):
            e = np.zeros(6)
            e[c] = 1e-3
            JG[:, c] = (self(x, G + e, mode, first, taus)[0] - self(x, G - e, mode, first, taus)[0]) / 2e-3
        name = first if len(seq) == 2 else "flat-" + first
        return J, name, {"sequence": seq, "event_times": taus, "z": z0, "state": y, "dz_dGamma": JG}


def _rk4(Y, A0, A1, A2, B0, B1, B2, h):
    """One RK4 step of Y' = A(t) Y + [0 | B(t)] over h with A, B at the start, middle and end."""
    def f(A, B, Yv):
        out = A @ Yv
        out[:, 12:] += B
        return out
    k1 = f(A0, B0, Y)
    k2 = f(A1, B1, Y + 0.5 * h * k1)
    k3 = f(A1, B1, Y + 0.5 * h * k2)
    k4 = f(A2, B2, Y + h * k3)
    return Y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


# ---- periodic LQR along the orbit ----------------------------------------------------------------

#: default weights of :func:`lqr` (Bryson's rule): deviations of 3 mrad per coordinate p, 0.15 rad/s per
#: rate, torques of 10 N.m (the stance ankle 5 N.m: it moves the centre of pressure). Chosen by
#: measurement (examples/walk_orbit.py's push bisection on the CI gaits, CK and RK at 0.3-0.5 m/s):
#: the earlier 1 mrad / 0.03 rad/s answered a 0.5 rad/s trunk push with ~100 N.m at the stance ankle
#: and hips and tipped the stance foot; 10 mrad / 0.1 rad/s lose forward pushes at RK 0.5 m/s
LQR_SCALES = {"angle": 0.003, "rate": 0.15, "torque": 10.0, "ankle_torque": 5.0}


class OrbitLQR:
    """A periodic LQR along the gait, for ``walk(gait, steps, controller=...)`` (from :func:`lqr`).

    The law: Gamma = u_ff[s] - K[s] (z - z_ref[s]) with z = (p, p') of the stance frame and s the
    schedule's index: read from the state's phase (``index == 'phase'``, :class:`PhaseScheduleLaw`,
    the default) or the sample j of the step, time j dt after its section (``'time'``,
    :class:`GainScheduleLaw`); the end entries held past the schedule's end (a late touchdown).
    The stance ankle's torque kept where the flat foot can take it (:func:`_stance_ankle`), and the
    feedback scaled down where it would make the flat stance foot slide or roll (``law.guard``,
    :class:`StanceGuard`; ``lqr(friction_margin=...)``).

    Attributes
    ----------
    K : ndarray (n, 6, 12)
        The gains (N.m per rad, per rad/s).
    uff : ndarray (n, 6)
        Feedforward torques (the design's, at the middle of each interval, N.m).
    zref : ndarray (n, 12)
        The design's z at each sample.
    dt : float
        Sample period (s).
    multipliers : ndarray (12,)
        Closed-loop Floquet multipliers of the designed model (largest modulus first).
    P0 : ndarray (12, 12)
        The periodic Riccati solution at the section.
    Q, R : the weights (per second: the stage cost of a sample is dt (z^T Q z + u^T R u)).
    """

    def __init__(self, gait, law, K, uff, zref, dt, multipliers, P0, Q, R, model):
        self.gait, self.law, self.K, self.uff, self.zref = gait, law, K, uff, zref
        self.dt, self.multipliers, self.P0, self.Q, self.R = float(dt), multipliers, P0, Q, R
        self.model = model

    @property
    def spectral_radius(self):
        return float(np.abs(self.multipliers[0]))

    @property
    def index(self):
        """'phase' or 'time': how the law reads its schedule."""
        return self.model.get("index", "time")

    def __repr__(self):
        return (f"OrbitLQR({self.gait.knee} {self.gait.speed:g} m/s, indexed by {self.index}, dt = {self.dt:g} s, "
                f"{len(self.K)} samples, "
                f"largest closed-loop multiplier {self.spectral_radius:.3g})")


def sampled_model(gait, dt, *, fmu=None, params=None, m=1, s_max=1.3):
    """The sampled linear model along the design: for each sample interval j of one step (the last
    one partial, ending at the touchdown), Phi_j, Psi_j (z_{j+1} = Phi_j z_j + Psi_j u_j, z = dev. of
    (p, p'), u = dev. of the torques held over the interval) from :func:`biped7.linearize_trajectory`
    at the design's states (m RK4 steps per interval), the saltation of the landing (both pieces),
    the design's z_ref and u_ff (sampled up to s_max for late touchdowns)."""
    from .linear import linearize_trajectory
    T = gait.period
    n_full = int(np.floor(T / dt + 1e-9))
    ends = [(j * dt, min((j + 1) * dt, T)) for j in range(n_full)]
    if T - n_full * dt > 1e-9:
        ends.append((n_full * dt, T))
    ts = []
    for a, b in ends:
        ts += list(a + (b - a) * np.arange(2 * m + 1) / (2 * m))
    ts = np.array(ts)
    s = ts / T
    _, X, Xd, Xdd, _, _ = gait.sample(s=s)
    n_ext = int(np.ceil(s_max * T / dt)) + 1
    smid = (np.arange(n_ext) + 0.5) * dt / T
    uff = gait.sample(s=smid)[4]
    # the last (partial) interval: the design's torque at its own middle
    uff_int = uff[:len(ends)].copy()
    a, b = ends[-1]
    uff_int[-1] = gait.sample(s=[0.5 * (a + b) / T])[4][0]
    G = np.repeat(uff_int, 2 * m + 1, axis=0)
    L = linearize_trajectory(X, Xd, G, knee=gait.knee, contact_left="flat", contact_right="none",
                             params=dict(gait.params, **(params or {})), fmu=fmu,
                             coordinates=["q1", "q2", "q3", "q4", "q5", "q6"])
    Phis, Psis = [], []
    per = 2 * m + 1
    for j in range(len(ends)):
        Y = np.hstack([np.eye(12), np.zeros((12, 6))])
        base = j * per
        for r in range(base, base + 2 * m, 2):
            Y = _rk4(Y, L.A[r], L.A[r + 1], L.A[r + 2], L.B[r], L.B[r + 1], L.B[r + 2], ts[r + 2] - ts[r])
        Phis.append(Y[:, :12])
        Psis.append(Y[:, 12:])
    S = landing_saltation(gait, X[-1], Xd[-1], G[-1], np.concatenate([Xd[-1], L.Xdd[-1]]),
                          _chart_matrix(L.N[-1], L.M[-1]), fmu=fmu, params=params)
    pd, dpd, _ = gait.reference(np.arange(n_ext) * dt / T)
    zref = np.hstack([pd, dpd])
    return {"Phi": np.array(Phis), "Psi": np.array(Psis), "S": S, "h": np.array([b - a for a, b in ends]),
            "zref": zref, "uff": uff, "uff_intervals": uff_int, "n": len(ends)}


def lqr(gait, *, Q=None, R=None, dt=2e-3, fmu=None, params=None, piece="mean", tol=1e-10, max_periods=200,
        index="phase", cop_margin=0.95, scales=None, friction_margin=0.9):
    """A periodic LQR along the gait's orbit, designed with python-control on the sampled linear
    model along the orbit (:func:`sampled_model`), for ``walk(gait, steps, controller=...)``.

    The model over one step is the periodic discrete-time system z_{j+1} = Phi_j z_j + Psi_j u_j
    (j = 0..n-1, the last interval ending at the touchdown) closed by the landing's saltation S:
    z_0(next step) = S z_n. Why this design: the FMU takes torques held over each communication
    step, so a law designed on the sampled model is exact for what the FMU does (a continuous
    design sampled at 5 ms would not be), and the periodic Riccati equation of the sampled system
    gives the optimal time-varying gains through the impact in one backward sweep, repeated until
    the solution at the section, P0, is periodic (``tol``); python-control holds the closed-loop
    step map (``model['lifted']``).

    **Indexed by phase (default) or by time.** ``index='phase'``: the transverse (orbital) LQR. The
    schedule is read at the state's phase theta = c . p (:func:`phase_vector`, the hip's horizontal
    position over the stance ankle), not at the clock (:class:`PhaseScheduleLaw`); the design is
    the same Riccati recursion on the transverse linearisation: the deviation after each interval
    projected along the orbit's flow f_j onto the phase's hyperplane, Pi_j = I - f_j c~^T / (c~^T f_j)
    (Phi_j -> Pi_{j+1} Phi_j, Psi_j -> Pi_{j+1} Psi_j, S -> Pi_0 S): a shift along the orbit, which
    the phase-indexed schedule absorbs, is neither weighted nor fed back. After a push the swing leg
    stays synchronised with the stance leg and lands where designed. ``index='time'``: the gains
    K_j applied at sample j of the step (:class:`GainScheduleLaw`, the law before issue 17's push
    study). The multipliers are those of the design model closed with the law's own derivative.

    Parameters
    ----------
    gait : Gait
    Q : array (12,) or (12, 12), optional
        Weight on z = (p, p') per second (default: Bryson's rule, ``LQR_SCALES``).
    R : scalar, array (6,) or (6, 6), optional
        Weight on the torques per second.
    dt : float
        Sample period (s): the communication step the controller walks with.
    piece : 'heel', 'toe' or 'mean'
        Which saltation of the landing the design uses (the map is piecewise smooth there).
    index : 'phase' or 'time'
        How the walking law reads its schedule (above).
    cop_margin : float in (0, 1] or None
        The stance ankle's torque is clipped to keep the centre of pressure on this fraction of the
        sole (:func:`ankle_limits`; None: no clip). With the stance foot not flat the ankle is left
        free (0 N.m) by both laws.
    friction_margin : float in (0, 1] or None
        The stance foot kept sticking and flat (:class:`StanceGuard`): where the law's command would
        put the ground force of the flat stance foot outside the friction cone |Fx| <= mu_d Fz, mu_d
        = friction_margin x the model's mu (the FMU's parameter), or the centre of pressure off
        ``cop_margin`` of the sole, the feedback is scaled down to the largest part the foot can
        take (exact: the wrench is affine in the torques). Inactive on the orbit. Default 0.9 (the
        10 % covers the state's change over the sample the torque is held; measured over 0.7 .. 1.0
        on the push study of examples/walk_orbit.py); None: off (the law before the guard).
    scales : dict, optional
        Overrides of ``LQR_SCALES`` for the default Q and R (Bryson's rule): 'angle' (rad), 'rate'
        (rad/s), 'torque', 'ankle_torque' (N.m).

    Returns
    -------
    OrbitLQR (``multipliers``: the closed-loop Floquet multipliers of the designed model).
    """
    import control
    from . import _check
    dt = _check.finite(dt, "dt")
    if not 1e-4 <= dt <= 0.05:
        raise ValueError(f"dt = {dt}: must be in [1e-4, 0.05] s")
    if piece not in ("heel", "toe", "mean"):
        raise ValueError(f"piece = {piece!r}: must be 'heel', 'toe' or 'mean'")
    if scales is not None:
        if not isinstance(scales, dict):
            raise ValueError(f"scales = {scales!r}: must be a dict, keys among {', '.join(LQR_SCALES)}")
        for k, v in scales.items():
            if k not in LQR_SCALES:
                raise ValueError(f"scales[{k!r}]: unknown; the scales are {', '.join(LQR_SCALES)}")
            v = _check.finite(v, f"scales[{k!r}]")
            if not v > 0:
                raise ValueError(f"scales[{k!r}] = {v}: must be > 0")
    if cop_margin is not None:
        cop_margin = _check.finite(cop_margin, "cop_margin")
        if not 0 < cop_margin <= 1:
            raise ValueError(f"cop_margin = {cop_margin}: the fraction of the sole the centre of pressure may use, "
                             "in (0, 1] (or None)")
    if friction_margin is not None:
        friction_margin = _check.finite(friction_margin, "friction_margin")
        if not 0 < friction_margin <= 1:
            raise ValueError(f"friction_margin = {friction_margin}: the fraction of the friction coefficient mu the "
                             "stance foot's ground force may use, in (0, 1] (or None)")
    sc = dict(LQR_SCALES, **(scales or {}))
    if Q is None:
        Qm = np.diag([1 / sc["angle"] ** 2] * 6 + [1 / sc["rate"] ** 2] * 6)
    else:
        Qm = np.asarray(Q, dtype=float)
        Qm = np.diag(Qm) if Qm.shape == (12,) else Qm
        if Qm.shape != (12, 12) or not np.all(np.isfinite(Qm)):
            raise ValueError(f"Q must be finite, of shape (12,) or (12, 12) (weights on p, p'), got {np.shape(Q)}")
    if R is None:
        Rm = np.diag([1 / sc["ankle_torque"] ** 2] + [1 / sc["torque"] ** 2] * 5)
    else:
        Rm = np.asarray(R, dtype=float)
        Rm = float(Rm) * np.eye(6) if Rm.ndim == 0 else (np.diag(Rm) if Rm.shape == (6,) else Rm)
        if Rm.shape != (6, 6) or not np.all(np.isfinite(Rm)):
            raise ValueError(f"R must be finite, a scalar or of shape (6,) or (6, 6), got {np.shape(R)}")
    if np.any(np.linalg.eigvalsh((Qm + Qm.T) / 2) < -1e-12) or np.any(np.linalg.eigvalsh((Rm + Rm.T) / 2) <= 0):
        raise ValueError("Q must be positive semi-definite and R positive definite")
    if index not in ("phase", "time"):
        raise ValueError(f"index = {index!r}: must be 'phase' (the schedule read from the state's phase) or 'time'")
    mdl = sampled_model(gait, dt, fmu=fmu, params=params)
    Phi, Psi, hs, n = mdl["Phi"], mdl["Psi"], mdl["h"], mdl["n"]
    S = (mdl["S"]["heel"] + mdl["S"]["toe"]) / 2 if piece == "mean" else mdl["S"][piece]
    c = None
    if index == "phase":
        # the transverse linearisation: at each node the deviation is projected along the orbit's
        # flow onto the hyperplane of the node's phase (c~ . dz = 0); a shift along the orbit is
        # what the phase-indexed schedule absorbs, so only the transverse part is weighted and fed back
        c = phase_vector(gait)
        ct = np.concatenate([c, np.zeros(6)])
        tn = np.concatenate([np.arange(n) * dt, [gait.period]])
        pd, dpd, ddpd = gait.reference(tn / gait.period)
        flows = np.hstack([dpd, ddpd])
        Pis = np.array([np.eye(12) - np.outer(f, ct) / (ct @ f) for f in flows])
        Phi_d = np.einsum("jab,jbc->jac", Pis[1:], Phi)
        Psi_d = np.einsum("jab,jbc->jac", Pis[1:], Psi)
        S_d = Pis[0] @ S
        mdl["projections"] = Pis
    else:
        Phi_d, Psi_d, S_d = Phi, Psi, S
    K, P0, period = _periodic_riccati(Phi_d, Psi_d, S_d, hs, Qm, Rm, tol, max_periods)
    n_ext = len(mdl["uff"])
    K_ext = np.concatenate([K, np.repeat(K[-1:], n_ext - n, axis=0)])
    uff = mdl["uff"].copy()
    uff[n - 1] = mdl["uff_intervals"][n - 1]
    ankle = None
    if cop_margin is not None:
        # the range at each node (the design's ground reaction there), widened where needed to hold the
        # design's own torque with 1 N.m to spare (a design whose centre of pressure passes the margin
        # is walked as designed: the clip is for pushes, not for the orbit)
        ankle = ankle_limits(gait, np.arange(n_ext) * dt / gait.period, cop_margin)
        ankle[:, 0] = np.minimum(ankle[:, 0], uff[:, 0] - 1.0)
        ankle[:, 1] = np.maximum(ankle[:, 1], uff[:, 0] + 1.0)
    mdl["ankle_limits"] = ankle
    guard = None
    if friction_margin is not None:
        guard = StanceGuard(gait, friction_margin, cop_margin, params)
    if index == "phase":
        law = PhaseScheduleLaw(uff, mdl["zref"], K_ext, dt, c, ankle, guard)
        gains = [law.gain(j) for j in range(n)]
    else:
        law = GainScheduleLaw(uff, mdl["zref"], K_ext, dt, ankle, guard)
        gains = [-K[j] for j in range(n)]
    # the closed loop of the design model with the law's own derivative (for the phase-indexed law:
    # -K_j on the transverse part plus the schedule's slope along the phase), lifted over one step;
    # python-control holds it as a discrete-time system with the step as its sample time
    Jcl = np.eye(12)
    for j in range(n):
        Jcl = (Phi[j] + Psi[j] @ gains[j]) @ Jcl
    Jcl = S @ Jcl
    mdl["riccati_periods"] = period
    mdl["lifted"] = control.ss(Jcl, np.zeros((12, 1)), np.eye(12), np.zeros((12, 1)), dt=gait.period)
    mdl["J_closed"] = Jcl
    mdl["index"] = index
    return OrbitLQR(gait, law, K_ext, uff, mdl["zref"], dt, multipliers(Jcl), P0, Qm, Rm, mdl)


def _periodic_riccati(Phi, Psi, S, hs, Qm, Rm, tol, max_periods):
    """The periodic Riccati equation of z_{j+1} = Phi_j z_j + Psi_j u_j closed by z_0 = S z_n, stage
    cost h_j (z^T Q z + u^T R u): backward sweeps over the step, closed through the landing (P at
    the end of the step = S^T P0 S), repeated until P0 is periodic. (K (n, 6, 12), P0, sweeps)."""
    n = len(Phi)
    P0 = np.zeros((12, 12))
    K = np.zeros((n, 6, 12))
    err = np.inf
    for period in range(max_periods):
        P = S.T @ P0 @ S
        for j in range(n - 1, -1, -1):
            w = hs[j]
            Rj = w * Rm + Psi[j].T @ P @ Psi[j]
            K[j] = np.linalg.solve(Rj, Psi[j].T @ P @ Phi[j])
            Acl = Phi[j] - Psi[j] @ K[j]
            P = w * Qm + K[j].T @ (w * Rm) @ K[j] + Acl.T @ P @ Acl
            P = (P + P.T) / 2
        err = np.abs(P - P0).max() / max(1e-300, np.abs(P).max())
        P0 = P
        if err < tol:
            return K, P0, period + 1
    raise RuntimeError(f"lqr: the periodic Riccati recursion did not converge in {max_periods} periods "
                       f"(last relative change {err:.2g}): the orbit may not be stabilisable with these weights")
