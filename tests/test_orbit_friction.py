"""The stance-foot guard of the periodic LQR (orbit.StanceGuard, lqr(friction_margin=...)): after a
backward trunk push the plain law's torques put the flat stance foot's ground force outside the
friction cone (checked with the FMU's own wrench and contact_ok_L, not the core the guard uses), the
guarded law's keep it on the cone's margin exactly, and the guarded law walks through a push the
plain one falls on."""
import numpy as np
import pytest

from biped7 import orbit
from biped7.fmu import X_NAMES, XD_NAMES
from biped7.simulation import outputs_at_start

from orbit_support import ci_gait, walk_steps  # noqa: F401  (ci_gait: session fixture)


@pytest.fixture(scope="module")
def laws(ci_gait):
    return orbit.lqr(ci_gait, friction_margin=None), orbit.lqr(ci_gait)


def _pushed_state(gait, s, dq6):
    _, X, Xd, _, _, _ = gait.sample(s=[s])
    Xd = Xd[0].copy()
    Xd[6] += dq6
    return X[0].copy(), Xd


def _fmu_wrench(gait, X, Xd, u):
    st = dict(zip(X_NAMES, X))
    st.update(zip(XD_NAMES, Xd))
    return outputs_at_start(st, knee=gait.knee, contact_left="flat", contact_right="none", params=gait.params,
                            torques=u)


def test_guard_brings_the_fmus_stance_force_back_onto_the_friction_cones_margin(ci_gait, laws):
    """Mid-step, trunk pushed back by 2 rad/s: the plain law's feedback asks |Fx| / Fz ~ 1.0 of the
    flat stance foot, past mu = 0.8 (the FMU says the contact is not possible); the guarded law
    scales the feedback by one alpha in (0, 1) (the torques on the segment between the schedule's
    feedforward and the plain command) to |Fx| / Fz = 0.9 mu exactly (the largest alpha: the bound
    is reached, not undercut), the centre of pressure still on the sole."""
    plain, guarded = laws
    mu = ci_gait.params["mu"]
    X, Xd = _pushed_state(ci_gait, 0.5, -2.0)
    u_plain = plain.law(0, X, Xd, (1, 0))
    u_guard = guarded.law(0, X, Xd, (1, 0))
    o_plain = _fmu_wrench(ci_gait, X, Xd, u_plain)
    o_guard = _fmu_wrench(ci_gait, X, Xd, u_guard)
    assert abs(o_plain["FxL"]) > mu * o_plain["FzL"] > 0
    assert not o_plain["contact_ok_L"]
    assert abs(abs(o_guard["FxL"]) / o_guard["FzL"] - 0.9 * mu) < 1e-9
    assert o_guard["contact_ok_L"]
    lp, Lp = ci_gait.params["lp"], ci_gait.params["Lp"]
    assert -0.95 * lp < o_guard["xCoPL"] - o_guard["xAnkleL"] < 0.95 * (Lp - lp)
    # one scale on the whole feedback: u_guard - u0 parallel to u_plain - u0
    law = guarded.law
    u0 = law.entry(law.index(float(law.c @ X[1:7])))[0]
    a = np.linalg.lstsq((u_plain - u0)[:, None], u_guard - u0, rcond=None)[0][0]
    assert 0.2 < a < 0.95
    assert np.abs(u0 + a * (u_plain - u0) - u_guard).max() < 1e-9 * np.abs(u_plain).max()


def test_guard_leaves_the_law_alone_where_the_foot_can_take_it(ci_gait, laws):
    """On the orbit, after a small push (the foot well inside the cone), and off the flat single
    stance (a corner, double support) the guarded law's torques are the plain law's, bit for bit."""
    plain, guarded = laws
    for s, d in ((0.2, 0.0), (0.5, 0.0), (0.5, -0.5), (0.3, 0.5)):
        X, Xd = _pushed_state(ci_gait, s, d)
        o = _fmu_wrench(ci_gait, X, Xd, plain.law(0, X, Xd, (1, 0)))
        assert abs(o["FxL"]) < 0.8 * 0.9 * ci_gait.params["mu"] * o["FzL"]
        assert np.array_equal(plain.law(0, X, Xd, (1, 0)), guarded.law(0, X, Xd, (1, 0)))
    X, Xd = _pushed_state(ci_gait, 0.5, -3.0)
    for kinds in ((2, 0), (3, 0), (1, 1)):
        assert np.array_equal(plain.law(0, X, Xd, kinds), guarded.law(0, X, Xd, kinds))
    assert not np.array_equal(plain.law(0, X, Xd, (1, 0)), guarded.law(0, X, Xd, (1, 0)))



def test_guarded_lqr_walks_through_a_backward_push_the_plain_lqr_falls_on(ci_gait, laws):
    """dq6 = -3 rad/s at mid-step 3 on the CI gait (push limits of examples/walk_orbit.py's bisection:
    plain -2.50, guarded -3.88 rad/s): the plain law slides the stance foot and falls, the guarded
    one walks 10 steps and is back on the orbit."""
    plain, guarded = laws
    push = (2.5 * ci_gait.period, {"dq6": -3.0})
    assert not walk_steps(ci_gait, plain, 10, push, final_error=1e-2)[0]
    ok, se = walk_steps(ci_gait, guarded, 10, push, final_error=1e-2)
    assert ok and se[-1] < 1e-4


@pytest.mark.parametrize("bad", [0.0, 1.5, float("nan")])
def test_friction_margin_checked(ci_gait, bad):
    with pytest.raises(ValueError, match="friction_margin"):
        orbit.lqr(ci_gait, friction_margin=bad)


def test_guarded_law_pickles(ci_gait, laws):
    """The guard holds ctypes bindings to the core: pickled by its arguments, the copy commands the
    same torques where it acts."""
    import pickle
    _, guarded = laws
    X, Xd = _pushed_state(ci_gait, 0.5, -2.0)
    law = pickle.loads(pickle.dumps(guarded.law))
    assert np.array_equal(law(0, X, Xd, (1, 0)), guarded.law(0, X, Xd, (1, 0)))
    assert law.guard is not guarded.law.guard
