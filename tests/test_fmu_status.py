"""The status policy (issue 15 item 5, README_FMU.md "Status codes"): a condition the FMU handles by a
documented rule is logged through the logger (with the instance name, status fmi2Warning in category
logStatusWarning: a notice) and the call returns fmi2OK, so that importers that stop at any status
other than fmi2OK (Reference-FMUs fmusim) run on; fmi2Warning is returned only where the result is not
what was asked for: start values the FMU changed. Every call's status is read from fmpy's call log
(the return value of the C function), not from the log messages."""
from __future__ import annotations

import numpy as np
import pytest

import fmu_support as S


def watch(s):
    """Record (function, status) of every FMI call of s from now on (fmpy's call logger)."""
    calls = []

    def log(msg):
        if " -> " in msg and not msg.startswith("fmi2Instantiate"):
            calls.append((msg.split("(")[0], msg.rsplit(" -> ", 1)[1]))
    s.fmu.fmiCallLogger = log
    return calls


def notices(s, words):
    """The logger messages containing words: (instance, status, category) of each."""
    return [(i, st, cat) for (i, st, cat, m) in s.log if words in m]


def lift_torques(knee="RK"):
    """Equilibrium torques of the default double support plus hip torques that unload the feet."""
    core = S.core(knee)
    X, Xd = core.default_state()
    return core.inverse_dynamics(X, Xd, np.zeros(9), "flat", "flat")[0] + np.array([0.0, 0.0, 20.0, -20.0, 0.0, 0.0])


def vertical_legs():
    """Start values with both legs vertical, feet flat: dependent contact rows (minimum-norm forces)."""
    X, _ = S.core("RK").default_state()
    X[1:5] = 0
    X[8] = 0.06 + 0.8
    return S.start_dict(X)


def redundant():
    s = S.Slave("status")
    calls = watch(s)
    s.start(vertical_legs())
    return s, calls, 100, "forces are not unique"


def ill_posed():
    """contact_auto, CK, a limp drop of tilted feet with friction large enough to stick always (mu =
    100: with the default mu the feet slide instead): the contact events become ill-posed and the
    documented policy resolves them."""
    core = S.core("CK")
    X, _ = core.default_state()
    X[0] = X[5] = 0.05
    z, _ = core.corners(X)
    s = S.Slave("status")
    calls = watch(s)
    s.start({"zH": X[8] + 0.01 - z.min(), "q0": 0.05, "q5": 0.05}, params={"contact_auto": True, "mu": 100.0}, knee="CK",
            contact_left="none", contact_right="none")
    return s, calls, 300, "is ill-posed here"


@pytest.mark.parametrize("case", [redundant, ill_posed], ids=lambda f: f.__name__)
def test_handled_conditions_return_ok_and_are_logged(case):
    s, calls, n, words = case()
    for _ in range(n):
        s.step()
        s.real("FzL", "FzR")
        s.get("contact_ok_L")
    assert calls and {st for _, st in calls} == {"OK"}, [c for c in calls if c[1] != "OK"][:5]
    assert ("fmi2DoStep", "OK") in calls and ("fmi2ExitInitializationMode", "OK") in calls
    seen = notices(s, words)
    # the first of a stretch is the notice; later events of the stretch go to logEvents
    assert seen and seen[0] == ("status", 1, "logStatusWarning"), seen
    assert set(seen) <= {("status", 1, "logStatusWarning"), ("status", 0, "logEvents")}, seen
    s.free()


def test_sliding_feet_are_events_not_warnings():
    """contact_auto, mu = 0.05, hip torques that push the feet sideways: the feet slide (Coulomb
    friction: here from the start, the start's mode selection already finds the sticking forces outside
    the cone); every call returns fmi2OK and nothing of status fmi2Warning is logged (before friction,
    a "would slide" warning)."""
    s = S.Slave("status")
    calls = watch(s)
    s.start(params={"contact_auto": True, "mu": 0.05})
    s.set(**dict(zip(S.GAMMA, lift_torques())))
    slips = set()
    for _ in range(20):
        s.step()
        slips.add((s.get("slip_left"), s.get("slip_right")))
    assert calls and {st for _, st in calls} == {"OK"}, [c for c in calls if c[1] != "OK"][:5]
    assert any(a != 0 or b != 0 for a, b in slips), slips
    assert not [m for (i, st, cat, m) in s.log if st != 0], s.log
    s.free()


def test_model_exchange_handled_condition_returns_ok_and_is_logged():
    """The redundant double support in Model Exchange, integrated by the independent ME driver
    (me_support: scipy with the FMU's event indicators): every call fmi2OK, the notice logged once.
    (Not fmpy's simulate_fmu with a logger: that leaves fmpy's process-wide logger proxy pointing at a
    callback it frees.)"""
    import me_support as M
    me = M.ME("status")
    calls = watch(me)
    me.start(vertical_legs())
    M.integrate(me, 0.05, rtol=1e-8, atol=1e-8)
    for _ in range(3):
        me.fmu.completedIntegratorStep()
    names = {f for f, _ in calls}
    assert {"fmi2ExitInitializationMode", "fmi2NewDiscreteStates", "fmi2GetDerivatives", "fmi2GetEventIndicators",
            "fmi2CompletedIntegratorStep"} <= names, names
    assert {st for _, st in calls} == {"OK"}, [c for c in calls if c[1] != "OK"][:5]
    assert notices(me, "forces are not unique") == [("status", 1, "logStatusWarning")]
    me.free()


def test_start_values_the_fmu_changed_return_a_warning():
    """In doubt: the start positions violate the contacts and the FMU projected them, so the state
    simulated is not the one the importer set: fmi2ExitInitializationMode returns fmi2Warning (and
    logs what changed); the steps after it are fmi2OK."""
    s = S.Slave("status")
    calls = watch(s)
    s.start({"zH": S.core().default_state()[0][8] + 0.05})
    assert ("fmi2ExitInitializationMode", "WARNING") in calls
    assert [c for c in calls if c[1] != "OK"] == [("fmi2ExitInitializationMode", "WARNING")]
    seen = notices(s, "the start positions violate the contacts")
    assert seen == [("status", 1, "logStatusWarning")]
    del calls[:]
    for _ in range(10):
        s.step()
    assert {st for _, st in calls} == {"OK"}
    s.free()


def test_consistent_start_returns_ok():
    s = S.Slave("status")
    calls = watch(s)
    s.start()
    assert {st for _, st in calls} == {"OK"}
    s.free()
