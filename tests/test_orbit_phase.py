"""biped7.orbit's phase-indexed (transverse) LQR (issue 17, the push goal): the schedule read at
the state's phase reproduces the design anywhere along it (independent of the clock), its exact
derivative against central differences, the stance ankle's clip against the FMU's own centre of
pressure, and, on the FMU, a mid-step trunk push that the time-indexed LQR falls on is walked
through by the phase-indexed one. CI-size: the shipped CK gait, one short walk per law."""
import numpy as np
import pytest

from biped7 import orbit, outputs_at_start
from biped7.fmu import X_NAMES, XD_NAMES

from orbit_support import ci_gait, walk_steps  # noqa: F401  (ci_gait: session fixture)


@pytest.fixture(scope="module")
def laws(ci_gait):
    return orbit.lqr(ci_gait), orbit.lqr(ci_gait, index="time")


def _design_state(gait, t):
    """(X, X') of the design at time t (s) of the step, from the gait itself (not the schedule)."""
    _, X, Xd, _, _, _ = gait.sample(s=[t / gait.period])
    return X[0], Xd[0]


def test_phase_law_reads_the_design_at_the_state_not_at_the_clock(ci_gait, laws):
    """On the design at any time t of the step (between the schedule's nodes too), the phase law
    returns the design's torque of the interval starting at t (the gait's own torque at t + dt/2,
    to the spline's and the half-interval's accuracy), whatever sample index j it is called with;
    the time-indexed law called with the wrong j is far off."""
    phase, time_ = laws
    dt = phase.dt
    for t in (0.1037, 0.3011, 0.5523):
        X, Xd = _design_state(ci_gait, t)
        ref = ci_gait.sample(s=[(t + dt / 2) / ci_gait.period])[4][0]
        assert abs(phase.law.index(float(phase.law.c @ X[1:7])) - t / dt) < 1e-6
        for j in (0, int(t / dt), 300):
            u = phase.law(j, X, Xd, (1, 0))
            assert np.abs(u - ref).max() < 1e-3 * max(1.0, np.abs(ref).max())
        off = time_.law(int(t / dt) + 40, X, Xd, (1, 0))          # 80 ms off the clock
        assert np.abs(off - ref).max() > 1.0


def test_phase_law_jacobian_against_central_differences(ci_gait, laws):
    phase, _ = laws
    law = phase.law
    rng = np.random.default_rng(3)
    for t in (0.05, 0.4):
        X, Xd = _design_state(ci_gait, t)
        X[1:7] += 1e-3 * rng.standard_normal(6)
        Xd[1:7] += 1e-2 * rng.standard_normal(6)
        J = law.jacobian(X, Xd)
        Jfd = np.zeros((6, 12))
        h = 1e-6
        for c in range(12):
            dX, dXd = np.zeros(9), np.zeros(9)
            (dX if c < 6 else dXd)[1 + c % 6] = h
            Jfd[:, c] = (law(0, X + dX, Xd + dXd, (1, 0)) - law(0, X - dX, Xd - dXd, (1, 0))) / (2 * h)
        assert np.abs(J - Jfd).max() < 1e-7 * np.abs(Jfd).max()
        # the phase term is there: the derivative is not the gain alone
        s = law.index(float(law.c @ X[1:7]))
        assert np.abs(J + law.entry(s)[2]).max() > 1e-3 * np.abs(J).max()


def test_ankle_limits_put_the_fmus_centre_of_pressure_at_the_margin(ci_gait):
    """The clip's bounds, applied at design states with the design's other torques, put the FMU's
    own centre of pressure (xCoPL - xAnkleL) at 0.8 of the heel behind and of the toe ahead."""
    s = np.array([0.1, 0.5, 0.9])
    lim = orbit.ankle_limits(ci_gait, s, 0.8)
    _, X, Xd, _, Gm, _ = ci_gait.sample(s=s)
    p = ci_gait.params
    edges = (-0.8 * p["lp"], 0.8 * (p["Lp"] - p["lp"]))
    for k in range(len(s)):
        assert lim[k, 0] < Gm[k, 0] < lim[k, 1]
        for side in (0, 1):
            Gk = Gm[k].copy()
            Gk[0] = lim[k, side]
            st = dict(zip(X_NAMES, X[k]))
            st.update(zip(XD_NAMES, Xd[k]))
            o = outputs_at_start(st, knee=ci_gait.knee, contact_left="flat", contact_right="none",
                                 params=ci_gait.params, torques=Gk)
            assert abs(o["xCoPL"] - o["xAnkleL"] - edges[side]) < 1e-9
    with pytest.raises(ValueError, match="margin = 0"):
        orbit.ankle_limits(ci_gait, s, 0.0)


def test_stance_ankle_free_when_the_foot_is_not_flat(ci_gait, laws):
    phase, time_ = laws
    X, Xd = _design_state(ci_gait, 0.2)
    for c in laws:
        flat = c.law(100, X, Xd, (1, 0))
        for kinds in ((2, 0), (3, 0), (0, 0)):
            u = c.law(100, X, Xd, kinds)
            assert u[0] == 0.0 and np.allclose(u[1:], flat[1:])
    # a torque past the sole's edge is clipped to it
    X2 = X.copy()
    X2[1] += 0.05                                   # 50 mrad of stance shin: a large ankle correction
    lo, hi = phase.model["ankle_limits"][int(round(0.2 / phase.dt))]
    u = time_.law(int(round(0.2 / time_.dt)), X2, Xd, (1, 0))
    assert u[0] in (lo, hi)



def test_phase_lqr_walks_through_a_push_the_time_indexed_lqr_falls_on(ci_gait, laws):
    """A +1 rad/s trunk push at mid-step 3 (same weights, same design model): the time-indexed LQR
    falls (its push limit here is +0.25 rad/s: the swing leg keeps to the clock, the stance leg
    does not, and the landing comes heel-first where the design lands flat), the phase-indexed one
    walks 10 steps and is back on the orbit (its limit: +1.5 rad/s)."""
    phase, time_ = laws
    push = (2.5 * ci_gait.period, {"dq6": 1.0})
    ok_t, _ = walk_steps(ci_gait, time_, 10, push)
    ok_p, se = walk_steps(ci_gait, phase, 10, push)
    assert not ok_t
    assert ok_p and se[-1] < 1e-4
