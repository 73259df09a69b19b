"""simulate(..., contact_auto=True): the mode columns, the events table (documented in the
docstring and README), errors, and that contact_auto=False keeps the plain structured array."""
import math

import numpy as np
import pytest

import biped7
from biped7.core import Core


def dropped_start(h=0.01, tilt=0.0, knee="RK"):
    core = Core(knee)
    X, _ = core.default_state()
    X[0] = X[5] = tilt
    z, _ = core.corners(X)
    X[8] += h - z.min()
    return {n: float(v) for n, v in zip(biped7.X_NAMES, X)}


def test_drop_gives_modes_and_the_events_table():
    h = 0.01
    r = biped7.simulate(0.1, contact_left="none", contact_right="none", start=dropped_start(h), contact_auto=True)
    assert isinstance(r, biped7.SimulationResult) and isinstance(r, np.ndarray)
    t_td = math.sqrt(2 * h / 9.81)
    before, after = r["time"] < t_td - 1e-3, r["time"] > t_td + 1e-3
    assert np.all(r["mode_left"][before] == 0) and np.all(r["mode_right"][before] == 0)
    assert np.all(r["mode_left"][after] == 1) and np.all(r["mode_right"][after] == 1)
    ev = r.events
    assert ev.dtype == biped7.EVENT_DTYPE and len(ev) == 4
    assert set(zip(ev["foot"], ev["corner"])) == {("left", "heel"), ("left", "toe"), ("right", "heel"), ("right", "toe")}
    assert np.all(np.abs(ev["time"] - t_td) <= 1e-9) and np.all(ev["what"] == "touchdown")
    assert np.all(ev["impulse"] > 0) and np.all(ev["Ekin_after"] < ev["Ekin_before"])
    assert np.all(r["event_count"][after] == 1)
    # the table survives slicing of the result
    assert len(r[10:20].events) == 4


def test_contact_auto_false_returns_the_plain_array_and_modes_are_the_contacts():
    r = biped7.simulate(0.01, contact_right="toe", start={"q5": -0.3})
    assert type(r) is np.ndarray
    assert np.all(r["mode_left"] == 1) and np.all(r["mode_right"] == 3) and np.all(r["event_count"] == 0)


def test_a_schedule_with_contact_auto_is_refused():
    with pytest.raises(ValueError, match="contact_auto"):
        biped7.simulate(0.01, contact_auto=True, contacts=[(0.005, "flat", "none")])


def test_the_events_of_a_failed_run_are_kept():
    """A passive heel-first drop on nearly sticking feet (mu = 100) chatters (the policy of the ill-posed
    cases) faster than B7_MAX_EVENTS_PER_CALL allows in one 20 ms step: SimulationError, with the rows and
    the events of the steps before."""
    start = dropped_start(0.05, 0.05, "CK")
    with pytest.raises(biped7.SimulationError) as err:
        biped7.simulate(1.0, knee="CK", contact_left="none", contact_right="none", start=start,
                        contact_auto=True, step=0.02, params={"mu": 100.0})
    assert "B7_MAX_EVENTS_PER_CALL" in err.value.reason
    res = err.value.result
    assert isinstance(res, biped7.SimulationResult) and len(res) >= 2
    # the first touchdown: not before the free fall of the lowest corner (5 cm), and before that of the
    # highest (the passive feet turn while falling, the sole spans 1 cm of height)
    assert len(res.events) > 0 and res.events["what"][0] == "touchdown"
    assert math.sqrt(2 * 0.05 / 9.81) <= res.events["time"][0] <= math.sqrt(2 * 0.06 / 9.81)
    assert np.all(res.events["time"] <= res["time"][-1] + 0.02)
