"""biped7.orbit: the step-to-step map of walking (issue 17): two independent routes to its Jacobian
(variational equation along the orbit + saltation of the landing, against finite differences of
whole steps walked on the FMU), the measured step-error ratio against the largest multiplier, the
periodic LQR (closed-loop multipliers), and walk()'s bad inputs. CI-size: one short gait, single
steps."""
import numpy as np
import pytest

from biped7 import gait as G
from biped7 import orbit

from orbit_support import ci_gait  # noqa: F401  (session fixture)


#: moderate weights (0.01 rad, 0.1 rad/s, 5 / 10 N.m): a closed loop whose largest multiplier (~0.02)
#: stands clear of the next (~0.007), so the measured step-error ratio converges to it within a few
#: steps, and the finite differences resolve it well
Q_MODERATE = np.array([1 / 0.01 ** 2] * 6 + [1 / 0.1 ** 2] * 6)
R_MODERATE = np.array([1 / 5.0 ** 2] + [1 / 10.0 ** 2] * 5)


@pytest.fixture(scope="module")
def ctrl(ci_gait):
    return orbit.lqr(ci_gait, Q=Q_MODERATE, R=R_MODERATE)


@pytest.fixture(scope="module")
def default_ctrl(ci_gait):
    return orbit.lqr(ci_gait)


def test_default_lqr_walks_with_the_trunk_mass_20_percent_off(ci_gait, default_ctrl):
    c = default_ctrl
    assert abs(c.multipliers[0]) < 0.5 and c.index == "phase"
    for f in (0.8, 1.2):
        r = G.walk(ci_gait, 4, controller=c, params={"m3": f * ci_gait.params["m3"]}, progress=False)
        se = G.step_errors(r, ci_gait)
        assert len(se) == 4 and se[-1, 1] < 1e-2


@pytest.fixture(scope="module")
def maps(ci_gait, ctrl):
    return (orbit.step_map(ci_gait, ctrl, method="variational"),
            orbit.step_map(ci_gait, ctrl, method="fd", h=2e-6))


def test_lqr_designed_multipliers_inside_half(ctrl):
    lam = np.abs(ctrl.multipliers)
    assert lam[0] < 0.5
    assert np.all(np.diff(lam) <= 1e-15)            # largest modulus first
    assert ctrl.K.shape[1:] == (6, 12) and ctrl.dt == 2e-3


def test_step_map_routes_agree(maps):
    """The variational route (exact linearisation along the FMU's own closed-loop orbit, RK4 of the
    sampled-data variational equation, then the landing differentiated through the C core's event
    resolution: friction, the Zeno rule, the rear foot's release, the second corner rolling the foot
    flat) and fourth-order central differences of 48 single steps walked on the FMU agree: J
    entry-wise to 1e-4 of its largest entry (measured 1e-5 at h = 2e-6; the finite differences'
    own spread between h = 1e-6 and 2e-6 is 9.6e-5; 2 h = 6e-6 starts the swing toe below the
    ground), the three dominant multipliers to 1e-4 relative (measured 3e-8, 2e-5, 1.5e-5)."""
    v, f = maps
    assert v.J.shape == (12, 12) == f.J.shape
    assert v.piece == f.piece
    assert np.abs(v.J - f.J).max() < 1e-4 * np.abs(f.J).max()
    lv, lf = np.abs(v.multipliers[:3]), np.abs(f.multipliers[:3])
    assert np.all(np.abs(lv - lf) < 1e-4 * lf)
    # the closed loop is stable
    assert lf[0] < 0.5


def test_landing_model_follows_the_fmu(ci_gait, ctrl, maps):
    """The landing as the variational route models it is the one the FMU walks: the same first corner,
    then (if the foot is not flat at once) the other corner a moment later, the foot sticking flat;
    the first corner sticks or slides as Coulomb's law says (the sticking impulse inside or outside
    the cone |Px| <= mu Pz); the section state of that chain from the pre-impact state matches the
    FMU's own to 1e-9."""
    v, _ = maps
    info = v.details["landing"]
    seq = info["sequence"]
    X0, Xd0, _ = orbit.fixed_point(ci_gait, ctrl.law, dt=ctrl.dt)
    z0, zn, _, landing, _ = orbit._walk_one(ci_gait, ctrl.law, X0, Xd0, fmu=None, params=None, dt=ctrl.dt,
                                            tolerance=1e-12)
    first = seq[0][0][1]
    assert seq[-1][0][1] == "flat" and seq[-1][1][1] == 0
    if first != "flat":
        assert landing[0] == first and len(seq) == 2 and 0 < info["event_times"][1] < 1e-5
    assert np.abs(info["z"] - zn).max() < 1e-9 * np.abs(zn).max()
    core = orbit.LandingChain(ci_gait).core
    Xm, Xdm = v.details["trace"][2][-1], v.details["trace"][3][-1]
    imp = core.impact(Xm, Xdm, "none", first)[1]
    sliding = seq[0][1][1] != 0
    assert sliding == (abs(imp[3]) > ci_gait.params["mu"] * imp[4])


def test_variational_flow_matches_the_fmu_inside_the_step(ci_gait, ctrl, maps):
    """Before any event: the sampled closed loop's state transition over the first 100 samples
    (0.5 s) against central differences of the FMU's trace at that sample."""
    v, _ = maps
    X0, Xd0 = orbit.fixed_point(ci_gait, ctrl.law, dt=ctrl.dt)[:2]
    N, M = orbit._tangent(ci_gait, X0, Xd0)

    def z100(dX, dXd):
        tr = []
        z0 = orbit._walk_one(ci_gait, ctrl.law, X0 + dX, Xd0 + dXd, fmu=None, params=None, dt=ctrl.dt,
                             tolerance=1e-12, trace=tr)[0]
        row = next(r for r in tr if r[1] == 100)
        return z0, orbit.minimal_state(row[3], row[4])
    h = 1e-6
    dZ, dZ100 = np.zeros((12, 12)), np.zeros((12, 12))
    for c in range(12):
        dX = h * N[:, c] if c < 6 else np.zeros(9)
        dXd = h * M[:, c] if c < 6 else h * N[:, c - 6]
        (a0, a1), (b0, b1) = z100(dX, dXd), z100(-dX, -dXd)
        dZ[:, c], dZ100[:, c] = a0 - b0, a1 - b1
    J100 = dZ100 @ np.linalg.inv(dZ)
    P100 = v.details["Phi_samples"][100]
    assert np.abs(P100 - J100).max() < 1e-6 * np.abs(J100).max()


def test_measured_step_error_ratio_approaches_the_largest_multiplier(ci_gait, default_ctrl):
    """With the default weights the largest multiplier (~0.018, real) stands clear of the next
    (~1e-4), so the measured ratio converges to it within a few steps (the moderate weights' phase
    law has a complex pair on top, whose ratio does not converge)."""
    ctrl = default_ctrl
    v = orbit.step_map(ci_gait, ctrl)
    assert abs(v.multipliers[0].imag) < 1e-12 and abs(v.multipliers[1]) < 0.1 * abs(v.multipliers[0])
    X0, Xd0, _ = orbit.fixed_point(ci_gait, ctrl.law, dt=ctrl.dt)
    w = orbit.Walker(ci_gait, dt=ctrl.dt, tolerance=1e-12)
    st = orbit._start_dict(X0, Xd0)
    st["dq6"] += 1e-4                     # a trunk-rate perturbation (rad/s)
    w.start(st)
    td = w.walk(ctrl.law, steps=4, keep_log=False)
    err = [np.linalg.norm(z - v.z) for _, _, z in td]
    ratios = np.array(err[1:]) / np.array(err[:-1])
    lam = abs(v.multipliers[0])
    assert abs(ratios[-1] - lam) < 0.1 * lam
    assert abs(ratios[-1] - lam) < abs(ratios[0] - lam) + 1e-3 * lam     # approaches it


def test_open_loop_orbit_is_unstable(ci_gait):
    """Open loop (the designed torques, no feedback) single support falls over: the largest
    multiplier along the design is huge (the instability grows ~25 1/s over the ~0.7 s step)."""
    o = orbit.step_map(ci_gait, None, dt=1e-3)
    assert abs(o.multipliers[0]) > 1e3
    with pytest.raises(ValueError, match="needs a controller"):
        orbit.step_map(ci_gait, None, method="fd")


def test_walk_with_the_lqr_returns_to_the_orbit(ci_gait, ctrl):
    r = G.walk(ci_gait, 6, controller=ctrl, progress=False, start={"dq6": ci_gait.start["dq6"] + 1e-3})
    se = G.step_errors(r, ci_gait)
    assert len(se) == 6
    # a 1e-3 rad/s push decays below 1e-6 rad within a few steps (multiplier ~0.02 per step, plus the
    # offset of the sampled orbit from the design, ~1e-5)
    assert se[0, 1] < 1e-3 and se[-1, 1] < 5e-5
    periods = np.diff([0.0] + [t for t, _ in r.touchdowns])
    assert np.all(np.abs(periods - ci_gait.period) < 1e-3)


@pytest.mark.parametrize("kw,match", [
    ({"steps": 0.5}, r"steps = 0.5: must be a whole number"),
    ({"steps": float("nan")}, r"steps = nan: must be a whole number"),
    ({"steps": 0}, r"steps = 0: must be a whole number"),
    ({"steps": 1, "push": (99, {"dq6": 0.1})}, r"push time = 99.0 s: must be inside the walk"),
    ({"steps": 1, "push": (-1, {"dq6": 0.1})}, r"push time = -1.0 s: must be inside the walk"),
    ({"steps": 1, "push": (0.3, {"bogus": 1})}, r"push increments\['bogus'\]: unknown state name"),
    ({"steps": 1, "push": (0.3, {"dq6": float("nan")})}, r"push increments\['dq6'\]"),
    ({"steps": 1, "step": -1e-3}, r"step = -0.001"),
])
def test_walk_bad_inputs_fail_before_any_work(ci_gait, kw, match):
    steps = kw.pop("steps")
    with pytest.raises(ValueError, match=match):
        G.walk(ci_gait, steps, **kw)


def test_walk_refuses_a_controller_of_another_gait_and_a_foreign_knee(ci_gait, ctrl):
    import dataclasses
    other = dataclasses.replace(ci_gait, period=ci_gait.period * 1.1)
    with pytest.raises(ValueError, match="controller: designed for another gait"):
        G.walk(other, 1, controller=ctrl)
    with pytest.raises(ValueError, match="gait.knee = 'XK'"):
        G.walk(dataclasses.replace(ci_gait, knee="XK"), 1)
    with pytest.raises(ValueError, match=r"params\['bogus'\]"):
        G.walk(dataclasses.replace(ci_gait, params=dict(ci_gait.params, bogus=1.0)), 1)
    with pytest.raises(ValueError, match="step = 0.001: the controller was designed"):
        G.walk(ci_gait, 1, controller=ctrl, step=1e-3)


def test_lqr_bad_inputs(ci_gait):
    with pytest.raises(ValueError, match="dt = 0.5"):
        orbit.lqr(ci_gait, dt=0.5)
    with pytest.raises(ValueError, match="Q must be finite"):
        orbit.lqr(ci_gait, Q=np.full(12, np.nan))
    with pytest.raises(ValueError, match="R must be positive definite|R must be finite|positive definite"):
        orbit.lqr(ci_gait, R=-1.0)
    with pytest.raises(ValueError, match="index = 'clock'"):
        orbit.lqr(ci_gait, index="clock")
    with pytest.raises(ValueError, match=r"cop_margin = 1.5"):
        orbit.lqr(ci_gait, cop_margin=1.5)
    with pytest.raises(ValueError, match=r"scales\['bogus'\]"):
        orbit.lqr(ci_gait, scales={"bogus": 1.0})
    with pytest.raises(ValueError, match=r"scales\['rate'\] = -0.1"):
        orbit.lqr(ci_gait, scales={"rate": -0.1})
