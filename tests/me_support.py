"""Model Exchange helpers of tests/test_fmu_me*.py: an ME instance of the FMU with variables by name
and the log captured (fmpy's FMU2Model low-level calls), and an independent ME driver (scipy's
solve_ivp with event functions on fmi2GetEventIndicators, the event instant handled as the FMI 2.0
standard describes it)."""
from __future__ import annotations

import ctypes

import numpy as np
from scipy.integrate import solve_ivp

import fmu_support as S

NX = 18
NZ = 6   # the four corners, then the two feet's friction indicators
_P = ctypes.POINTER(ctypes.c_double)


def _ptr(a):
    return a.ctypes.data_as(_P)


class ME:
    """An FMI 2.0 Model Exchange instance (fmpy FMU2Model), the log in self.log."""

    def __init__(self, name="biped_me", logging=True):
        from fmpy.fmi2 import FMU2Model

        md = S.model_description()
        self._callbacks()
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=str(S.extracted()),
                             modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._cb, loggingOn=logging)
        self.t = 0.0
        self.events = []    # (time, values changed) of every event instant that changed the states

    _callbacks = S.Slave._callbacks
    set = S.Slave.set
    real = S.Slave.real
    get = S.Slave.get
    errors = S.Slave.errors

    def start(self, start=None, params=None, t0=0.0, **kw):
        """Initialisation (as the CS slave's) and the initial event iteration; ends in continuous-time mode."""
        S.Slave.start(self, start, params, t0, **kw)
        self.event_iteration()
        self.fmu.enterContinuousTimeMode()
        return self

    def event_iteration(self, max_iter=20):
        """fmi2NewDiscreteStates until newDiscreteStatesNeeded is false: (iterations, values changed)."""
        changed = False
        for k in range(1, max_iter + 1):
            needed, terminate, _, values_changed, _, _ = self.fmu.newDiscreteStates()
            assert not terminate
            changed = changed or values_changed
            if not needed:
                return k, changed
        raise AssertionError(f"the event iteration did not settle in {max_iter} iterations")

    def x(self):
        x = np.zeros(NX)
        self.fmu.getContinuousStates(_ptr(x), NX)
        return x

    def set_x(self, t, x):
        self.fmu.setTime(float(t))
        x = np.ascontiguousarray(x, dtype=float)
        self.fmu.setContinuousStates(_ptr(x), NX)

    def dx(self):
        dx = np.zeros(NX)
        self.fmu.getDerivatives(_ptr(dx), NX)
        return dx

    def indicators(self):
        z = np.zeros(NZ)
        self.fmu.getEventIndicators(_ptr(z), NZ)
        return z

    def f(self, t, x):
        self.set_x(t, x)
        return self.dx()

    def z(self, t, x):
        self.set_x(t, x)
        return self.indicators()

    def free(self):
        self.fmu.freeInstance()


def integrate(me, t_end, *, rtol=1e-12, atol=1e-12, max_step=np.inf, on_step=None):
    """An independent ME driver: scipy's DOP853 from me.t to t_end with the event indicators as
    terminal event functions (a root: fmi2EnterEventMode, the event iteration, continue from the
    states the FMU re-initialised). Returns (times, states) of the accepted points, events in me.events."""
    ts, xs = [me.t], [me.x()]
    while me.t < t_end - 1e-15:
        x0 = me.x()
        z0 = me.z(me.t, x0)
        funcs = []
        for c in range(NZ):
            def g(t, x, c=c):
                return me.z(t, x)[c]
            g.terminal = True
            g.direction = -1 if z0[c] > 0 else 1
            funcs.append(g)
        sol = solve_ivp(me.f, (me.t, t_end), x0, method="DOP853", rtol=rtol, atol=atol, max_step=max_step,
                        events=funcs, dense_output=False)
        assert sol.status >= 0, sol.message
        ts.extend(sol.t[1:])
        xs.extend(sol.y.T[1:])
        t1, x1 = sol.t[-1], sol.y[:, -1]
        me.set_x(t1, x1)
        me.fmu.completedIntegratorStep()
        me.t = t1
        if sol.status == 1:     # an indicator crossed zero
            me.fmu.enterEventMode()
            _, changed = me.event_iteration()
            me.fmu.enterContinuousTimeMode()
            me.events.append((t1, changed))
            ts.append(t1)
            xs.append(me.x())
        if on_step:
            on_step(me)
    return np.array(ts), np.array(xs)
