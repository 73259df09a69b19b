"""Bad input: each gives fmi2Error and one log line through the importer's logger carrying the
instance name and a reason that names the variable and the value; the previous value is kept.
And no NULL pointer from the importer crashes the FMU."""
import ctypes as C
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import fmu_support as S

fmi2OK, fmi2Warning, fmi2Discard, fmi2Error = 0, 1, 2, 3
NAME = "bad_input"


def expect_error(s, call, *words):
    """call() raises (fmi2Error); the last log line is an error of this instance naming words."""
    n = len(s.log)
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == fmi2Error
    new = s.log[n:]
    assert new, "nothing logged"
    instance, status, category, msg = new[-1]
    assert (instance, status, category) == (NAME, fmi2Error, "logStatusError"), new[-1]
    for w in words:
        assert w in msg, (w, msg)
    return msg


def start_of(name):
    v = next(v for v in S.model_description().modelVariables if v.name == name)
    return float(v.start) if v.type == "Real" else int(v.start)


def fresh(init=False, **kw):
    s = S.Slave(NAME)
    if init:
        s.start(**kw)
    return s


# ---- values -----------------------------------------------------------------------------
@pytest.mark.parametrize("value,text", [(math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf")])
def test_non_finite_input(value, text):
    s = fresh(init=True)
    s.set(Gamma3=1.5)
    expect_error(s, lambda: s.set(Gamma3=value), "Gamma3", text, "not a finite number")
    assert s.get("Gamma3") == 1.5
    s.free()


@pytest.mark.parametrize("name", ["m0", "l2", "solver_tolerance", "q1", "dzH"])
def test_non_finite_parameter_or_start_value(name):
    s = fresh()
    old = start_of(name)
    expect_error(s, lambda: s.set(**{name: math.nan}), name, "nan")
    assert s.get(name) == old
    s.free()
    s = fresh()
    s.fmu.setupExperiment()
    s.fmu.enterInitializationMode()
    expect_error(s, lambda: s.set(**{name: math.inf}), name, "inf")
    assert s.get(name) == old
    s.free()


@pytest.mark.parametrize("name,value,kind", [("contact_left", 4, "ContactKind"), ("contact_right", -1, "ContactKind"),
                                             ("knee", 0, "KneeType"), ("knee", 3, "KneeType")])
def test_enumeration_out_of_range(name, value, kind):
    s = fresh()
    old = start_of(name)
    expect_error(s, lambda: s.fmu.setInteger([s.vr[name]], [value]), f"{name} = {value}", kind, "not one of the values")
    assert s.get(name) == old
    s.free()


def test_enumeration_out_of_range_after_initialisation():
    s = fresh(init=True)
    expect_error(s, lambda: s.fmu.setInteger([s.vr["contact_right"]], [9]), "contact_right = 9", "ContactKind")
    assert s.get("contact_right") == 1
    s.free()


def test_set_call_is_all_or_nothing():
    s = fresh()
    vr = [s.vr["m0"], s.vr["m1"], s.vr["m2"]]
    expect_error(s, lambda: s.fmu.setReal(vr, [1.0, 2.0, math.nan]), "m2", "nan")
    assert s.real("m0", "m1", "m2").tolist() == [0.8, 3.0, 6.0]
    s.free()


@pytest.mark.parametrize("name,value,words", [
    ("lp", 0.25, ["parameter lp = 0.25", "Lp"]),
    ("r1", 0.5, ["parameter r1 = 0.5", "l1"]),
])
def test_parameter_rejected_by_the_core(name, value, words):
    s = fresh()
    s.set(**{name: value})
    s.fmu.setupExperiment()
    s.fmu.enterInitializationMode()
    expect_error(s, s.fmu.exitInitializationMode, "fmi2ExitInitializationMode", *words)
    s.free()


@pytest.mark.parametrize("name,value,words", [
    ("I0", -1.0, ["I0 = -1", "below its minimum 0"]),
    ("solver_tolerance", 1e-20, ["solver_tolerance = 1e-20", "minimum"]),
    ("solver_tolerance", 0.5, ["solver_tolerance = 0.5", "maximum"]),
    ("solver_max_step", 0.0, ["solver_max_step = 0", "below its minimum 1e-09"]),
    ("contact_tolerance", 0.0, ["contact_tolerance = 0", "below its minimum 1e-12"]),
    ("m0", 0.0, ["m0 = 0", "below its minimum 1e-06"]),          # the physical ranges are the declared min/max
    ("s3", 0.0, ["s3 = 0", "below its minimum 1e-06"]),
    ("g", 1e3, ["g = 1e+03", "above its maximum 1e+02"]),
])
def test_parameter_out_of_range_at_set(name, value, words):
    for init in ((False, True) if name.startswith(("solver", "contact")) else (False,)):
        s = fresh(init=init)
        old = start_of(name)
        expect_error(s, lambda: s.set(**{name: value}), *words)
        assert s.get(name) == old
        s.free()


def test_setup_experiment_tolerance_out_of_range():
    s = fresh()
    expect_error(s, lambda: s.fmu.setupExperiment(tolerance=1.0), "tolerance = 1", "solver_tolerance")
    s.free()


# ---- stepping ---------------------------------------------------------------------------
@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan, math.inf])
def test_bad_communication_step(h):
    s = fresh(init=True)
    s.step(1e-3)
    before = s.state()
    expect_error(s, lambda: s.fmu.doStep(currentCommunicationPoint=s.t, communicationStepSize=h),
                 "communicationStepSize", f"{h:g}")
    np.testing.assert_array_equal(s.state(), before)
    s.free()


def test_wrong_communication_point_and_stop_time():
    s = fresh(init=True)
    expect_error(s, lambda: s.fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=1e-3),
                 "currentCommunicationPoint = 0.5", "time 0")
    s.free()
    s = S.Slave(NAME)
    s.fmu.setupExperiment(startTime=0.0, stopTime=0.01)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    for _ in range(10):
        s.step(1e-3)
    expect_error(s, lambda: s.step(1e-3), "stop time")
    s.free()


def test_singular_dynamics_name_mode_and_pose():
    """Both legs vertical on flat feet (dependent ankle-z rows) with the legs' rates asking
    different ankle-z accelerations: no solution."""
    for knee in ("CK", "RK"):
        s = fresh()
        start = dict(q1=0.0, q2=0.0, q3=0.0, q4=0.0, zH=0.06 + 0.8, dq1=1.0, dq2=-1.0)
        s.set(knee=knee, **start)
        s.fmu.setupExperiment()
        s.fmu.enterInitializationMode()
        msg = expect_error(s, s.fmu.exitInitializationMode, "singular", "mode (left flat, right flat)",
                           "q0=0 q1=0 q2=0 q3=0 q4=0", "zH=0.86")
        assert "fmi2ExitInitializationMode" in msg
        s.free()


def test_state_becoming_non_finite():
    s = fresh(init=True, contact_left="none", contact_right="none")
    before = s.state()
    s.set(Gamma1=1e300)
    expect_error(s, s.step, "fmi2DoStep", "non-finite")
    np.testing.assert_array_equal(s.state(), before)
    s.free()


# ---- calls in the wrong state -----------------------------------------------------------
def test_do_step_before_initialisation():
    s = fresh()
    expect_error(s, s.step, "fmi2DoStep", "not allowed in state instantiated", "step complete")
    s.free()
    s = fresh()
    s.fmu.setupExperiment()
    s.fmu.enterInitializationMode()
    expect_error(s, s.step, "fmi2DoStep", "initialization mode")
    s.free()


@pytest.mark.parametrize("name,value,words", [
    ("m0", 1.0, ["m0", "fixed parameter", "before fmi2ExitInitializationMode"]),
    ("knee", 1, ["knee", "fixed parameter"]),
    ("q1", 0.2, ["q1", "state", "before fmi2ExitInitializationMode"]),
    ("dxH", 0.2, ["dxH", "state"]),
])
def test_fixed_parameter_or_state_after_initialisation(name, value, words):
    s = fresh(init=True)
    old = s.get(name)
    expect_error(s, lambda: s.set(**{name: value}), *words)
    assert s.get(name) == old
    s.free()


@pytest.mark.parametrize("init", [False, True])
def test_computed_outputs_and_time_cannot_be_set(init):
    for name, words in (("ddq0", ["ddq0", "computed"]), ("Ekin", ["Ekin", "computed"]), ("time", ["time", "independent"])):
        s = fresh(init=init)
        expect_error(s, lambda: s.set(**{name: 1.0}), *words)
        s.free()
    s = fresh(init=init)
    expect_error(s, lambda: s.fmu.setBoolean([s.vr["contact_ok_L"]], [False]), "contact_ok_L", "computed")
    s.free()


def test_other_calls_in_the_wrong_state():
    s = fresh()
    expect_error(s, lambda: s.fmu.getReal([s.vr["q1"]]), "fmi2GetReal", "not allowed in state instantiated")
    s.free()
    s = fresh()
    expect_error(s, s.fmu.exitInitializationMode, "fmi2ExitInitializationMode", "instantiated")
    s.free()
    s = fresh(init=True)
    expect_error(s, s.fmu.enterInitializationMode, "fmi2EnterInitializationMode", "step complete")
    s.free()
    s = fresh(init=True)
    expect_error(s, lambda: s.fmu.setupExperiment(startTime=1.0), "fmi2SetupExperiment", "step complete")
    s.free()
    s = fresh(init=True)
    s.fmu.terminate()
    assert s.get("q1") == 0.1                         # values readable after terminate
    expect_error(s, s.step, "fmi2DoStep", "terminated")
    s.free()


def test_error_state_allows_only_get_reset_setstate_free():
    s = fresh(init=True)
    saved = s.fmu.getFMUstate()
    expect_error(s, lambda: s.set(Gamma1=math.nan), "Gamma1")
    assert s.get("Gamma1") == 0.0                    # get works
    expect_error(s, lambda: s.set(Gamma1=1.0), "not allowed in state error")
    expect_error(s, s.fmu.getFMUstate, "fmi2GetFMUstate", "error")
    s.fmu.setFMUstate(saved)                          # back to the saved state
    s.set(Gamma1=1.0)
    s.step()
    s.fmu.freeFMUstate(saved)
    s.free()


# ---- value references and types --------------------------------------------------------
def test_unknown_value_reference():
    for call, words in (
        (lambda s: s.fmu.getReal([999]), ["fmi2GetReal", "unknown value reference 999"]),
        (lambda s: s.fmu.setReal([4242], [1.0]), ["fmi2SetReal", "unknown value reference 4242"]),
        (lambda s: s.fmu.getInteger([77]), ["fmi2GetInteger", "unknown value reference 77"]),
        (lambda s: s.fmu.setBoolean([299], [True]), ["fmi2SetBoolean", "unknown value reference 299"]),
        (lambda s: s.fmu.getString([12345]), ["fmi2GetString", "unknown value reference 12345"]),
    ):
        s = fresh(init=True)
        expect_error(s, lambda: call(s), *words)
        s.free()


def test_wrong_type():
    cases = [
        (lambda s: s.fmu.setReal([s.vr["knee"]], [1.0]), ["knee", "Integer, not Real"]),
        (lambda s: s.fmu.setReal([s.vr["contact_left"]], [0.0]), ["contact_left", "Integer, not Real"]),
        (lambda s: s.fmu.setInteger([s.vr["m0"]], [1]), ["m0", "Real, not Integer"]),
        (lambda s: s.fmu.setBoolean([s.vr["Gamma1"]], [True]), ["Gamma1", "Real, not Boolean"]),
        (lambda s: s.fmu.getBoolean([s.vr["q0"]]), ["q0", "Real, not Boolean"]),
        (lambda s: s.fmu.getReal([s.vr["contact_ok_L"]]), ["contact_ok_L", "Boolean, not Real"]),
        (lambda s: s.fmu.getReal([s.vr["solver_steps"]]), ["solver_steps", "Integer, not Real"]),
        (lambda s: s.fmu.setString([s.vr["m0"]], ["1"]), ["m0", "not String"]),
        (lambda s: s.fmu.getString([s.vr["knee"]]), ["knee", "not String"]),
    ]
    for call, words in cases:
        s = fresh(init=True)
        expect_error(s, lambda: call(s), *words)
        assert s.get("m0") == 0.8 and s.get("knee") == 2 and s.get("Gamma1") == 0.0
        s.free()


# ---- NULL pointers ----------------------------------------------------------------------
def fn(s, name, restype, *argtypes):
    f = s.fmu.dll[name]          # a fresh function object: fmpy's own stay untouched
    f.restype = restype
    f.argtypes = list(argtypes)
    return f


V, P, Z, I, D = C.c_void_p, C.c_void_p, C.c_size_t, C.c_int, C.c_double


def test_null_component_everywhere():
    s = fresh(init=True)
    calls = [
        ("fmi2SetDebugLogging", (I, Z, P), (1, 0, None)),
        ("fmi2SetupExperiment", (I, D, D, I, D), (0, 0.0, 0.0, 0, 0.0)),
        ("fmi2EnterInitializationMode", (), ()), ("fmi2ExitInitializationMode", (), ()),
        ("fmi2Terminate", (), ()), ("fmi2Reset", (), ()),
        ("fmi2GetReal", (P, Z, P), (None, 0, None)), ("fmi2GetInteger", (P, Z, P), (None, 0, None)),
        ("fmi2GetBoolean", (P, Z, P), (None, 0, None)), ("fmi2GetString", (P, Z, P), (None, 0, None)),
        ("fmi2SetReal", (P, Z, P), (None, 0, None)), ("fmi2SetInteger", (P, Z, P), (None, 0, None)),
        ("fmi2SetBoolean", (P, Z, P), (None, 0, None)), ("fmi2SetString", (P, Z, P), (None, 0, None)),
        ("fmi2GetFMUstate", (P,), (None,)), ("fmi2SetFMUstate", (P,), (None,)), ("fmi2FreeFMUstate", (P,), (None,)),
        ("fmi2SerializedFMUstateSize", (P, P), (None, None)), ("fmi2SerializeFMUstate", (P, P, Z), (None, None, 0)),
        ("fmi2DeSerializeFMUstate", (P, Z, P), (None, 0, None)),
        ("fmi2GetDirectionalDerivative", (P, Z, P, Z, P, P), (None, 0, None, 0, None, None)),
        ("fmi2SetRealInputDerivatives", (P, Z, P, P), (None, 0, None, None)),
        ("fmi2GetRealOutputDerivatives", (P, Z, P, P), (None, 0, None, None)),
        ("fmi2DoStep", (D, D, I), (0.0, 1e-3, 0)), ("fmi2CancelStep", (), ()),
        ("fmi2GetStatus", (I, P), (0, None)), ("fmi2GetRealStatus", (I, P), (2, None)),
        ("fmi2GetIntegerStatus", (I, P), (0, None)), ("fmi2GetBooleanStatus", (I, P), (3, None)),
        ("fmi2GetStringStatus", (I, P), (0, None)),
    ]
    for name, types, args in calls:
        assert fn(s, name, I, V, *types)(None, *args) == fmi2Error, name
    fn(s, "fmi2FreeInstance", None, V)(None)
    s.step()                                          # the real instance is untouched
    s.free()


def test_null_arguments_with_a_real_component():
    calls = [
        ("fmi2GetReal", (P, Z, P), (None, 1, None), fmi2Error),
        ("fmi2SetReal", (P, Z, P), (None, 2, None), fmi2Error),
        ("fmi2SetReal", (P, Z, P), (None, 0, None), fmi2OK),        # nothing to set
        ("fmi2GetInteger", (P, Z, P), (None, 1, None), fmi2Error),
        ("fmi2SetBoolean", (P, Z, P), (None, 1, None), fmi2Error),
        ("fmi2GetString", (P, Z, P), (None, 1, None), fmi2Error),
        ("fmi2SetString", (P, Z, P), (None, 1, None), fmi2Error),
        ("fmi2SetDebugLogging", (I, Z, P), (1, 2, None), fmi2Error),
        ("fmi2GetFMUstate", (P,), (None,), fmi2Error),
        ("fmi2SetFMUstate", (P,), (None,), fmi2Error),
        ("fmi2FreeFMUstate", (P,), (None,), fmi2Error),
        ("fmi2SerializedFMUstateSize", (P, P), (None, None), fmi2Error),
        ("fmi2SerializeFMUstate", (P, P, Z), (None, None, 100), fmi2Error),
        ("fmi2DeSerializeFMUstate", (P, Z, P), (None, 100, None), fmi2Error),
        ("fmi2GetRealStatus", (I, P), (2, None), fmi2Discard),
        ("fmi2GetBooleanStatus", (I, P), (3, None), fmi2Discard),
    ]
    for name, types, args, expected in calls:
        s = fresh(init=True)
        assert fn(s, name, I, V, *types)(s.fmu.component, *args) == expected, name
        if expected == fmi2Error:
            assert s.log[-1][1] == fmi2Error and s.log[-1][0] == NAME, name
        s.free()
    # a vr array with a NULL value array
    s = fresh(init=True)
    vr = (C.c_uint * 1)(s.vr["q1"])
    assert fn(s, "fmi2GetReal", I, V, P, Z, P)(s.fmu.component, C.cast(vr, P), 1, None) == fmi2Error
    s.free()
    # the serialisation with a real state but NULL buffers
    s = fresh(init=True)
    st = s.fmu.getFMUstate()
    assert fn(s, "fmi2SerializedFMUstateSize", I, V, P, P)(s.fmu.component, st, None) == fmi2Error
    s.free()
    s = fresh(init=True)
    st = s.fmu.getFMUstate()
    assert fn(s, "fmi2SerializeFMUstate", I, V, P, P, Z)(s.fmu.component, st, None, 10**6) == fmi2Error
    s.free()
    # freeing a NULL state is fine
    s = fresh(init=True)
    null_state = C.c_void_p(None)
    assert fn(s, "fmi2FreeFMUstate", I, V, P)(s.fmu.component, C.byref(null_state)) == fmi2OK
    s.free()


def test_instantiate_rejects_bad_arguments_without_crashing():
    s = fresh()
    inst = fn(s, "fmi2Instantiate", V, C.c_char_p, I, C.c_char_p, C.c_char_p, P, I, I)
    free = fn(s, "fmi2FreeInstance", None, V)
    guid = S.model_description().guid.encode()
    cb = C.byref(s._cb)
    n = len(s.log)
    assert inst(None, 1, guid, None, cb, 0, 0) is None                       # no name
    assert inst(b"", 1, guid, None, cb, 0, 0) is None                        # empty name
    assert inst(b"x", 7, guid, None, cb, 0, 0) is None                       # no such fmuType
    assert inst(b"x", 1, None, None, cb, 0, 0) is None                       # no GUID
    assert inst(b"x", 1, b"{not-the-guid}", None, cb, 0, 0) is None          # another build
    msgs = [m for (_, st, _, m) in s.log[n:] if st == fmi2Error]
    assert len(msgs) == 5
    assert "missing instance name" in msgs[0] and "fmuType = 7" in msgs[2] and "Model Exchange" in msgs[2]
    assert "{not-the-guid}" in msgs[4]
    # NULL callbacks: allowed (calloc/free, no logger)
    c = inst(b"x", 1, guid, None, None, 0, 1)
    assert c is not None
    free(c)
    s.free()
