"""The Model Exchange state machine of dist/Biped7.fmu (FMI 2.0 section 3.2.3): calls in the wrong
state or of the other interface refused with a reason naming the function and the state; NaN
continuous states refused naming the state; event iteration that settles; manual mode switches in
event mode; the FMU state in ME."""
import ctypes

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import fmu_support as S
import me_support as M

ZH0 = 0.06 + 0.8 * np.cos(0.1)


def last_error(inst):
    return [m for (_, st, _, m) in inst.log if st >= 3][-1]


def refused(inst, call, *words):
    with pytest.raises(FMICallException):
        call()
    msg = last_error(inst)
    for w in words:
        assert w in msg, (w, msg)
    return msg


def test_me_calls_in_the_wrong_state_are_refused_naming_function_and_state():
    me = M.ME()
    x = np.zeros(M.NX)
    refused(me, lambda: me.fmu.getDerivatives(M._ptr(x), M.NX), "fmi2GetDerivatives", "not allowed in state instantiated",
            "continuous-time mode")
    me.fmu.instantiate  # (still the same instance; the error state is left by fmi2Reset)
    me.fmu.reset()
    me.fmu.setupExperiment(startTime=0.0)
    me.fmu.enterInitializationMode()
    refused(me, lambda: me.fmu.newDiscreteStates(), "fmi2NewDiscreteStates", "not allowed in state initialization mode",
            "allowed in: event mode")
    me.fmu.reset()
    me.start()                                         # now in continuous-time mode
    refused(me, lambda: me.fmu.newDiscreteStates(), "fmi2NewDiscreteStates", "continuous-time mode")
    me.fmu.reset()
    me.start()
    refused(me, lambda: me.fmu.enterContinuousTimeMode(), "fmi2EnterContinuousTimeMode", "continuous-time mode")
    me.fmu.reset()
    me.start()
    me.fmu.enterEventMode()
    refused(me, lambda: me.fmu.setContinuousStates(M._ptr(me.x()), M.NX), "fmi2SetContinuousStates", "event mode")
    me.fmu.reset()
    me.start()
    refused(me, lambda: me.set(mu=0.5), "mu", "fixed parameter")
    me.fmu.reset()
    me.start()
    # in continuous-time mode only inputs; parameters in event mode
    refused(me, lambda: me.set(solver_tolerance=1e-8), "solver_tolerance", "continuous-time mode only inputs")
    me.fmu.reset()
    me.start()
    me.set(Gamma1=0.5)
    me.fmu.enterEventMode()
    me.set(baumgarte_alpha=5.0)
    assert me.get("baumgarte_alpha") == 5.0
    me.free()


def test_calls_of_the_other_interface_are_refused_naming_both():
    me = M.ME()
    me.start()
    lib = me.fmu.dll
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert lib.fmi2DoStep(me.fmu.component, 0.0, 1e-3, 1) == 3
    assert "fmi2DoStep" in last_error(me) and "Model Exchange" in last_error(me) and "Co-Simulation" in last_error(me)
    me.free()
    cs = S.Slave()
    cs.start()
    lib = cs.fmu.dll
    lib.fmi2GetDerivatives.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_size_t]
    x = np.zeros(M.NX)
    assert lib.fmi2GetDerivatives(cs.fmu.component, M._ptr(x), M.NX) == 3
    assert "fmi2GetDerivatives" in cs.errors()[-1] and "instantiated for Co-Simulation" in cs.errors()[-1]
    cs.free()


def test_nan_continuous_states_are_refused_naming_the_state():
    me = M.ME()
    me.start()
    x0 = me.x()
    x = x0.copy()
    x[12] = np.nan                                                # dq3
    msg = refused(me, lambda: me.set_x(0.0, x), "fmi2SetContinuousStates", "x[12] (dq3)", "not a finite number")
    assert "states kept" in msg
    np.testing.assert_array_equal(me.x(), x0)
    me.fmu.reset()
    me.start()
    refused(me, lambda: me.set_x(0.0, np.where(np.arange(M.NX) == 8, 1e9, x0)), "zH", "fmi2SetContinuousStates")
    me.fmu.reset()
    me.start()
    refused(me, lambda: me.fmu.setTime(float("nan")), "fmi2SetTime", "time = nan")
    me.fmu.reset()
    me.start()
    refused(me, lambda: me.fmu.getDerivatives(M._ptr(np.zeros(5)), 5), "fmi2GetDerivatives", "nx = 5", "18")
    me.free()


def test_event_iteration_settles_and_reinitialises_the_states():
    """At a touchdown the event iteration ends (newDiscreteStatesNeeded false) within a few calls,
    says the continuous states changed, and a repeated call at the same instant changes nothing."""
    me = M.ME()
    me.start({"zH": ZH0 + 0.01}, contact_left="none", contact_right="none", contact_auto=True)
    t = np.sqrt(2 * 0.01 / 9.81)
    x = me.x()
    x[8] -= 0.01 + 1e-12                 # at the ground, falling (as an integrator would bring it)
    x[17] = -9.81 * t
    me.set_x(t, x)
    z = me.indicators()
    assert np.all(z[:4] < 0) and np.all(z[4:] == 1.0)   # the corners below the ground; free feet: no friction event
    me.fmu.enterEventMode()
    n, changed = me.event_iteration(max_iter=M.NX)
    assert n <= 8 and changed
    assert (me.get("mode_left"), me.get("mode_right")) == (1, 1)
    assert abs(me.x()[17]) < 1e-9       # the plastic impact stopped the fall
    needed, _, _, values_changed, _, _ = me.fmu.newDiscreteStates()
    assert not needed and not values_changed
    me.fmu.enterContinuousTimeMode()
    assert np.all(me.indicators() > 0)
    me.free()


def test_manual_mode_switch_in_event_mode():
    """contact_auto false: contact_right = flat set in event mode anchors the foot, applies the impact
    map and fmi2NewDiscreteStates reports the states changed; in continuous-time mode it is refused."""
    c = S.core("RK")
    X = S.consistent_start(c, "flat", "flat")
    me = M.ME()
    me.start(S.start_dict(X, np.r_[np.zeros(8), 0.0]), contact_left="flat", contact_right="none")
    x = me.x()
    x[9 + 5] = 0.2                       # the right foot turning
    me.set_x(0.0, x)
    refused(me, lambda: me.set(contact_right="flat"), "contact_right", "continuous-time mode")
    me.fmu.reset()
    me.start(S.start_dict(X), contact_left="flat", contact_right="none")
    x = me.x()
    x[9 + 5] = 0.2
    me.set_x(0.0, x)
    me.fmu.enterEventMode()
    me.set(contact_right="flat")
    assert me.get("mode_right") == 1
    n, changed = me.event_iteration()
    assert changed and n == 1
    assert abs(me.x()[9 + 5]) < 1e-12    # the foot stopped by the plastic contact
    me.fmu.enterContinuousTimeMode()
    me.free()


def test_fmu_state_in_model_exchange():
    """fmi2GetFMUstate / fmi2SetFMUstate and serialisation in continuous-time mode; a CS blob is
    refused by an ME instance (its machine state belongs to the other interface)."""
    me = M.ME()
    me.start({"dq6": 0.3})
    x0 = me.x()
    st = me.fmu.getFMUstate()
    blob = me.fmu.serializeFMUstate(st)
    d0 = me.f(0.0, x0)
    me.set_x(0.5, x0 + 0.01)
    assert not np.array_equal(me.dx(), d0)
    me.fmu.setFMUstate(st)
    np.testing.assert_array_equal(me.x(), x0)
    np.testing.assert_array_equal(me.dx(), d0)
    other = M.ME("other")
    other.start()
    st2 = other.fmu.deSerializeFMUstate(blob)
    other.fmu.setFMUstate(st2)
    np.testing.assert_array_equal(other.dx(), d0)
    other.free()
    cs = S.Slave()
    cs.start()
    cs_blob = cs.fmu.serializeFMUstate(cs.fmu.getFMUstate())
    cs.free()
    refused(me, lambda: me.fmu.deSerializeFMUstate(cs_blob), "fmi2DeSerializeFMUstate", "Model Exchange instance")
    me.free()


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_fmu_state_of_a_contact_auto_run_whose_mode_left_its_initial_one(interface):
    """contact_auto: contact_left/right are only the initial modes; a saved state whose mode differs
    from them (here: contacts none given, the feet on the ground at rest: the model puts them flat)
    restores, serialised or not."""
    inst = S.Slave() if interface == "CoSimulation" else M.ME()
    inst.start(contact_left="none", contact_right="none", contact_auto=True)
    assert (inst.get("mode_left"), inst.get("mode_right")) == (1, 1)
    st = inst.fmu.getFMUstate()
    blob = inst.fmu.serializeFMUstate(st)
    inst.fmu.setFMUstate(st)
    inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(blob))
    assert (inst.get("mode_left"), inst.get("mode_right")) == (1, 1)
    assert not [m for (_, s, _, m) in inst.log if s >= 3]
    inst.free()
