"""Bad harness input raises ValueError naming it, before the FMU runs."""
import re

import numpy as np
import pytest

import biped7
from harness_util import needs_fmu

pytestmark = needs_fmu

BAD_SIMULATE = [
    (dict(contact_left="foot"), "contact_left"),
    (dict(contact_right=2), "contact_right"),
    (dict(knee="XK"), "knee"),
    (dict(knee="ck"), "knee"),
    (dict(torques=np.zeros(5)), "torques"),
    (dict(torques=np.zeros((3, 6))), "torques"),
    (dict(torques=[1, 2, 3, 4, 5, np.nan]), "torques"),
    (dict(torques=np.array([[0.0, 1, 2, 3, 4, 5, np.inf]])), "torques"),
    (dict(torques=np.array([[0.1] + [0] * 6, [0.0] + [0] * 6])), "time column"),
    (dict(torques=lambda t, y: np.zeros(5)), "torques returned"),
    (dict(torques=lambda t, y: [np.nan] * 6), "torques returned"),
    (dict(start={"q1": np.nan}), "start['q1']"),
    (dict(start={"q9": 0.1}), "start['q9']"),
    (dict(start={"ddq1": 0.1}), "start['ddq1']"),
    (dict(start={"xCoM": 0.1}), "start['xCoM']"),
    (dict(start={"q1": "a"}), "start['q1']"),
    (dict(params={"m0": np.nan}), "params['m0']"),
    (dict(params={"mass": 1.0}), "params['mass']"),
    (dict(params={"knee": 1}), "params['knee']"),
    (dict(params={"l1": float("inf")}), "params['l1']"),
    (dict(contacts=[(0.005, "flat", "hover")]), "contacts[0] contact_right"),
    (dict(contacts=[(0.005, "flat")]), "contacts[0]"),
    (dict(contacts=[(1.0, "flat", "flat")]), "contacts[0] time"),
    (dict(contacts=[(0.005, "flat", "flat"), (0.002, "flat", "flat")]), "contacts[1] time"),
    (dict(step=0.0), "step"),
    (dict(step=np.nan), "step"),
]


@pytest.mark.parametrize("kwargs, name", BAD_SIMULATE)
def test_simulate_rejects(kwargs, name):
    with pytest.raises(ValueError, match=re.escape(name)):
        biped7.simulate(0.01, **kwargs)


def test_simulate_rejects_bad_stop_time():
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="stop_time"):
            biped7.simulate(bad)


MODE = dict(knee="RK", contact_left="flat", contact_right="flat")


@pytest.mark.parametrize("fn", ["equilibrium_torques", "linearize", "lqr"])
def test_linear_tools_reject(fn):
    f = getattr(biped7, fn)
    extra = (np.zeros(6),) if fn == "linearize" else ()
    with pytest.raises(ValueError, match="contact_left"):
        f({}, *extra, knee="RK", contact_left="hover", contact_right="flat")
    with pytest.raises(ValueError, match="knee"):
        f({}, *extra, knee="SK", contact_left="flat", contact_right="flat")
    with pytest.raises(ValueError, match=r"start\['q3'\]"):
        f({"q3": np.nan}, *extra, **MODE)
    with pytest.raises(ValueError, match=r"start\['foo'\]"):
        f({"foo": 0.0}, *extra, **MODE)
    with pytest.raises(ValueError, match=r"params\['g'\]"):
        f({}, *extra, params={"g": np.nan}, **MODE)
    with pytest.raises(ValueError, match=r"params\['gravity'\]"):
        f({}, *extra, params={"gravity": 9.81}, **MODE)
    with pytest.raises(ValueError, match=r"start\['dq1'\]"):
        f({"dq1": 1.0}, *extra, **MODE)


def test_linearize_rejects_bad_gamma_dt_and_basis():
    with pytest.raises(ValueError, match="Gamma"):
        biped7.linearize({}, np.zeros(7), **MODE)
    with pytest.raises(ValueError, match="Gamma"):
        biped7.linearize({}, [0, 0, 0, 0, 0, np.nan], **MODE)
    with pytest.raises(ValueError, match="dt"):
        biped7.linearize({}, np.zeros(6), dt=-0.1, **MODE)
    with pytest.raises(ValueError, match="basis"):
        biped7.linearize({}, np.zeros(6), basis="qr", **MODE)
    with pytest.raises(ValueError, match="basis"):
        biped7.linearize({}, np.zeros(6), basis=["q1", "q2"], **MODE)


@pytest.mark.parametrize("params, words", [
    ({"m1": -1.0}, "m1 = -1"),                      # below the FMU's declared minimum
    ({"r1": 0.5}, "r1 = 0.5"),                      # rejected by the core: r1 >= l1
    ({"lp": 0.3}, "lp = 0.3"),                      # the heel off the sole
])
def test_values_the_fmu_refuses_are_value_errors(params, words):
    """Finite values that only the FMU (its bounds or the core's checks) can refuse still come
    back as ValueError, with the FMU's reason naming the parameter and value."""
    with pytest.raises(ValueError, match=re.escape(words)) as exc:
        biped7.simulate(0.01, params=params)
    assert isinstance(exc.value, biped7.SimulationError) and words in exc.value.reason


def test_fmu_reasons_reach_the_harness_after_an_fmpy_run_with_its_own_logger(capsys):
    """fmpy's logger proxy keeps one process-wide pointer to the last Python logger given to
    simulate_fmu(logger=...) and frees that callback when the run ends. The harness does not go through
    it: after such a run its cached instance's messages still reach it (the reason in the exception),
    fmpy's default logger prints nothing and nothing calls the freed callback (which crashed the process)."""
    from fmpy import simulate_fmu
    from biped7 import fmu
    inst = fmu.probe_instance(fmu.load())          # the harness's instance exists before fmpy's run
    seen = []
    simulate_fmu(str(fmu.default_fmu_path()), stop_time=0.01, debug_logging=True,
                 logger=lambda env, name, status, category, message: seen.append(message))
    assert seen
    capsys.readouterr()
    with pytest.raises(biped7.SimulationError) as exc:
        inst.initialize(knee="CK", contact_left="flat", contact_right="flat", params={"lp": 0.3})
    assert "lp = 0.3" in exc.value.reason
    assert capsys.readouterr().out == ""
