"""contact_auto through the FMU (fmpy FMU2Slave): the variables, the event log lines, independence
of the communication step, state save/restore and serialisation across an event, reset, the
refusals (mode switches from outside, the work bound of one step, tiny and far steps), friction
warnings, the cascade error; and contact_auto = false unchanged (hashes of trajectories stored
before contact_auto existed)."""
import hashlib
import math
import re

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import fmu_support as S

EVENT_RE = re.compile(r"event: t = (\S+) s, foot = (\w+), corner = (\w+), what = ([\w-]+), impulse = (\S+) N\.s")


def lift_torques(knee="RK"):
    """Equilibrium torques of the default double support plus hip torques that unload a foot:
    the right heel lifts off (~0.075 s), the left toe (~0.076 s), well posed until ~0.1 s."""
    core = S.core(knee)
    X, Xd = core.default_state()
    G0 = core.inverse_dynamics(X, Xd, np.zeros(9), "flat", "flat")[0]
    return G0 + np.array([0.0, 0.0, 20.0, -20.0, 0.0, 0.0])


def auto_slave(G=None, params=None, start=None, **kw):
    s = S.Slave()
    p = {"contact_auto": True}
    p.update(params or {})
    s.start(start, params=p, **kw)
    if G is not None:
        s.set(**dict(zip(S.GAMMA, G)))
    return s


def events(s):
    return [(float(m[1]), m[2], m[3], m[4], float(m[5])) for (_, _, cat, msg) in s.log if cat == "logEvents"
            for m in [EVENT_RE.search(msg)] if m]


def test_variables_and_defaults():
    md = S.model_description()
    v = {x.name: x for x in md.modelVariables}
    assert (v["contact_auto"].type, v["contact_auto"].causality, v["contact_auto"].variability,
            v["contact_auto"].start) == ("Boolean", "parameter", "fixed", "false")
    assert (v["event_tolerance"].type, v["event_tolerance"].causality, float(v["event_tolerance"].start),
            v["event_tolerance"].unit) == ("Real", "parameter", 1e-10, "s")
    for n in ("mode_left", "mode_right", "event_count"):
        assert (v[n].type, v[n].causality) == ("Integer", "output"), n
    assert (v["last_event_time"].type, v["last_event_time"].causality, v["last_event_time"].unit) == \
        ("Real", "output", "s")


def test_modes_follow_the_manual_contacts_when_off():
    s = S.Slave()
    s.start(contact_right="none", start={"q3": 0.3, "q4": 0.2})
    assert (s.get("mode_left"), s.get("mode_right"), s.get("event_count")) == (1, 0, 0)
    s.step()
    assert s.get("last_event_time") == 0.0
    s.free()


COLS = list(S.X_NAMES + S.XD_NAMES) + ["FxL", "FzL", "MyL", "FxR", "FzR", "MyR", "constraint_error",
                                       "solver_steps", "solver_rejected"]
# sha256 of these columns of three runs: a change detector for the contact_auto = false path. First
# recorded with the FMU before contact_auto existed; re-recorded when the core's speed work (sincos,
# unrolled solves) changed the round-off, after checking that those runs and the new ones differ by
# 1.2e-14 / 1.8e-14 relative at most (gcc -O2, x86-64 glibc). Re-record only for such a change.
OFF_HASHES = ("d5e84220f6dc3c7984830f3188334acbc5a465f37855b0a5ebecfe55c6b0a508",
              "c1b91f9f48e18834b1094273ed31a39f896eabd078b2d4a6e2cc27d4e1c3f0bc",
              "5254cae1452b4256f476dbbbc3ff835f705ea49024b0c1f1f6772b4e9e1f5130")


def test_contact_auto_false_is_bit_identical_to_before():
    import biped7

    def h(r):
        return hashlib.sha256(np.ascontiguousarray(np.stack([r[n].astype(float) for n in COLS])).tobytes()).hexdigest()
    G = [0.5, -1.0, 2.0, -2.0, 1.0, -0.5]
    runs = (biped7.simulate(0.3, knee="RK", torques=G, step=1e-3),
            biped7.simulate(0.3, knee="CK", contact_left="flat", contact_right="none", start={"q3": 0.3, "q4": 0.2},
                            torques=G, step=2e-3),
            biped7.simulate(0.2, knee="RK", contact_left="flat", contact_right="none",
                            start={"q3": 0.1, "q4": 0.1, "q5": 0.0}, step=1e-3, contacts=[(0.1, "flat", "none")]))
    assert tuple(h(r) for r in runs) == OFF_HASHES


def test_event_lines_outputs_and_impulses():
    s = auto_slave(lift_torques())
    assert (s.get("mode_left"), s.get("mode_right")) == (1, 1)
    for _ in range(90):
        s.step()
    ev = events(s)
    print(ev)
    assert [e[1:4] for e in ev] == [("right", "heel", "roll-over"), ("left", "toe", "roll-over")]
    assert (s.get("mode_left"), s.get("mode_right")) == (2, 3)      # left on its heel, right on its toe
    assert s.get("event_count") == 2 and s.get("last_event_time") == pytest.approx(ev[-1][0], abs=1e-12)
    assert all(e[4] == 0 for e in ev)                                # lift-offs carry no impulse
    s.free()


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_results_do_not_depend_on_the_communication_step(knee):
    G = lift_torques(knee)
    finals, times = [], []
    stop = {"CK": 0.0735, "RK": 0.09}[knee]    # both events inside, before the state turns ill-posed
    for step in (1e-4, 1e-3, 1e-2):
        s = auto_slave(G, knee=knee)
        n = int(stop / step + 1e-9)
        for _ in range(n):
            s.step(step)
        if stop - n * step > 1e-12:
            s.step(stop - n * step)
        finals.append(s.state())
        times.append([e[0] for e in events(s)])
        s.free()
    print(knee, times, [np.max(np.abs(f - finals[1])) for f in finals])
    assert len(times[0]) >= 2 and times[0] and all(len(t) == len(times[0]) for t in times)
    for t in times[1:]:
        assert np.max(np.abs(np.array(t) - times[0])) <= 1e-9
    for f in finals[1:]:
        assert np.max(np.abs(f - finals[0])) <= 1e-8


def test_state_save_restore_and_serialize_across_an_event():
    G = lift_torques()
    s = auto_slave(G)
    for _ in range(60):
        s.step()
    saved = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(saved)
    t_saved = s.t

    def after():
        rows = []
        for _ in range(30):
            s.step()
            rows.append(np.concatenate([s.state(), s.real("FzL", "FzR", "last_event_time"),
                                        [s.get("mode_left"), s.get("mode_right"), s.get("event_count")]]))
        return np.array(rows)
    first = after()
    assert first[-1, -1] == 2                       # the two events happened after the save
    s.fmu.setFMUstate(saved)
    s.t = t_saved
    assert np.array_equal(after(), first)
    other = S.Slave("other")
    other.fmu.setupExperiment(startTime=0)
    other.fmu.enterInitializationMode()
    other.fmu.exitInitializationMode()
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
    other.t = t_saved
    s2, s = s, other
    assert np.array_equal(after(), first)
    s2.free()
    other.free()


def test_reset_restores_the_initial_modes():
    s = auto_slave(lift_torques())
    for _ in range(90):
        s.step()
    assert (s.get("mode_left"), s.get("mode_right")) != (1, 1)
    s.fmu.reset()
    s.start(params={"contact_auto": True})
    assert (s.get("mode_left"), s.get("mode_right"), s.get("event_count")) == (1, 1, 0)
    s.free()


def test_mode_switch_from_outside_is_refused():
    s = auto_slave()
    s.step()
    with pytest.raises(FMICallException):
        s.set(contact_right="none")
    assert any("contact_auto is on" in m for m in s.errors())
    s.free()


def test_drop_touchdown_time_and_log():
    core = S.core("RK")
    X, Xd = core.default_state()
    z, _ = core.corners(X)
    h = 0.01
    s = auto_slave(start={"zH": X[8] + h - z.min()}, contact_left="none", contact_right="none")
    assert (s.get("mode_left"), s.get("mode_right")) == (0, 0)
    for _ in range(50):
        s.step()
    ev = events(s)
    t = math.sqrt(2 * h / core.params["g"])
    assert len(ev) == 4 and all(abs(e[0] - t) <= 1e-9 and e[3] == "touchdown" and e[4] > 0 for e in ev)
    assert (s.get("mode_left"), s.get("mode_right")) == (1, 1)
    assert s.real("impulse_zL")[0] > 0 and s.real("impulse_zR")[0] > 0
    s.free()


def test_friction_exceeded_slides_and_says_so():
    """mu = 0.05 and hip torques that push the feet apart: the feet slide (Coulomb friction, issue 15)
    instead of sticking with a warning: slip_left/right say which way, vslip how fast (the x velocity
    of the ankle of a flat foot, here from the FMU's own ankle outputs by finite differences of 1 ms),
    and nothing is warned (the feet already slide in the initial mode: the start's mode selection)."""
    s = auto_slave(lift_torques(), params={"mu": 0.05})
    x0 = s.real("xAnkleL", "xAnkleR")
    for _ in range(20):
        x_prev = s.real("xAnkleL", "xAnkleR")
        s.step()
    x1 = s.real("xAnkleL", "xAnkleR")
    slips = (s.get("slip_left"), s.get("slip_right"))
    v = s.real("vslip_left", "vslip_right")
    print("slips", slips, "vslip", v, "ankles moved", x1 - x0)
    assert slips != (0, 0) and set(slips) <= {-1, 0, 1}
    for f in range(2):
        if slips[f]:
            assert np.sign(v[f]) == slips[f] and abs(x1[f] - x0[f]) > 1e-6
            assert v[f] == pytest.approx((x1[f] - x_prev[f]) / 1e-3, rel=0.05, abs=1e-4)
        else:
            assert v[f] == 0.0
    assert not [m for m in s.warnings() if "slide" in m]
    s.free()


def tilted_drop_slave(h=0.05):
    """CK, zero torques, both feet tilted 0.05 rad, lowest corner h above the ground, nearly sticking feet
    (mu = 100): a limp drop that becomes ill-posed for sticking contact (the policy's and the guard's case;
    with mu = 0.8 the feet slide and the Zeno rule settles it in tens of events)."""
    core = S.core("CK")
    X, Xd = core.default_state()
    X[0] = X[5] = 0.05
    z, _ = core.corners(X)
    return auto_slave(start={"zH": X[8] + h - z.min(), "q0": 0.05, "q5": 0.05}, knee="CK",
                      contact_left="none", contact_right="none", params={"mu": 100.0})


def test_cascade_is_an_error_naming_foot_corner_time_and_count():
    s = tilted_drop_slave()
    with pytest.raises(FMICallException):
        for _ in range(10):
            s.step(0.1)
    msg = s.errors()[-1]
    print(msg)
    assert re.search(r"contact event cascade at t = \S+: 1001 events in one communication step \(the (left|right) "
                     r"(heel|toe)", msg)
    assert "B7_MAX_EVENTS_PER_CALL = 1000" in msg
    s.free()


def test_ill_posed_policy_is_warned_once_per_stretch():
    s = tilted_drop_slave(0.01)
    for _ in range(300):
        s.step()
    w = [m for m in s.warnings() if "no consistent contact mode" in m or "no set of non-negative" in m]
    n_policy = sum(1 for (_, _, cat, m) in s.log if cat == "logEvents" and "contact_auto:" in m) + len(w)
    print(len(w), "warnings for", s.get("event_count"), "events;", w[0])
    assert w and re.match(r"t = \S+: contact_auto, (left|right) (heel|toe): no (consistent contact mode|set of "
                          r"non-negative)", w[0])
    assert len(w) < s.get("event_count") / 2 and n_policy >= len(w)
    s.free()


# ---- issue 10 items 2 and 5: the work of one step, tiny and far steps -------------------------------
def test_a_step_no_physical_use_needs_is_refused_up_front():
    s = S.Slave()
    s.start()
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e6)
    assert any("B7_MAX_STEPS_PER_CALL" in m for m in s.errors())
    s.free()


def test_huge_torques_hit_the_internal_step_bound():
    s = S.Slave()
    s.start(contact_left="none", contact_right="none")
    s.set(Gamma2=1e10, Gamma3=-1e10)
    with pytest.raises(FMICallException):
        s.step(1e-3)
    assert any("B7_MAX_STEPS_PER_CALL" in m for m in s.errors())
    s.free()


@pytest.mark.parametrize("auto", [False, True])
def test_tiny_and_far_steps(auto):
    s = auto_slave() if auto else S.Slave().start()
    s.step(1e-3)
    s.step(1e-15)
    s.step(1e-3)
    assert s.get("constraint_error") <= 1e-12
    s.free()
    far = S.Slave()
    far.start(t0=1e10, params={"contact_auto": auto})
    for _ in range(5):
        far.step(1e-3)
    assert far.get("time") == pytest.approx(1e10 + 5e-3, abs=1e-5)
    far.free()


def test_denormal_max_step_is_refused_at_set_time():
    s = S.Slave()
    s.fmu.setupExperiment(startTime=0)
    with pytest.raises(FMICallException):
        s.set(solver_max_step=5e-324)
    assert any("solver_max_step = 5e-324" in m and "below its minimum 1e-09" in m for m in s.errors())   # declared min
    s.free()


def test_a_free_corner_starting_below_the_ground_is_an_error_naming_it():
    s = S.Slave()
    s.fmu.setupExperiment(startTime=0)
    s.set(contact_auto=True, contact_right="none", q5=0.3)     # the right heel turns 2.6 cm into the ground
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert any(re.search(r"the right heel starts 0\.0\d+ m below the ground \(contact_right = none", m)
               for m in s.errors()), s.errors()
    s.free()


def test_initial_mode_is_the_consistent_one():
    """contact_left = none on the ground at rest: the FMU finds the foot flat (it would otherwise
    fall into the ground); a foot set flat whose toe would pull is put on its heel."""
    s = auto_slave(contact_left="none")
    assert (s.get("mode_left"), s.get("mode_right")) == (1, 1)
    s.free()
    s = S.Slave()
    s.fmu.setupExperiment(startTime=0)
    s.set(contact_auto=True, Gamma1=-30.0)          # the left ankle torque would make the left toe pull
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    assert s.get("mode_left") == 2 and s.get("FzL") > 0
    s.free()
