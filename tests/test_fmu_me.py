"""Model Exchange of dist/Biped7.fmu against independent references: the core's forward dynamics
(through the ctypes binding), an independent numpy Baumgarte formula, the Co-Simulation result,
analytic free fall, and fmpy's own ME solvers (CVode, Euler) next to a small scipy driver of ours."""
import numpy as np
import pytest

import biped7
from biped7.simulation import events_from_log
import fmu_support as S
import me_support as M

RNG = np.random.default_rng(8)
G = 9.81
ZH0 = 0.06 + 0.8 * np.cos(0.1)      # default hip height: straight legs, feet flat on the ground


def stand_torques():
    """Equilibrium torques of the default stand (the harness, by least squares on CS outputs)."""
    Gamma, residual = biped7.equilibrium_torques({}, knee="RK", contact_left="flat", contact_right="flat")
    assert np.max(np.abs(residual)) < 1e-9
    return {f"Gamma{i + 1}": float(g) for i, g in enumerate(Gamma)}


def states(res):
    return np.column_stack([res[n] for n in S.X_NAMES + S.XD_NAMES])


# ---- the model description -------------------------------------------------------------------
def test_validate_fmu_is_clean_for_both_interfaces():
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(S.fmu_path())) == []
    md = S.model_description()
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "Biped7"
    # one variable table: the ME states are the CS state outputs, their derivatives the outputs ddq*
    der = {u.variable.name: u.variable.derivative.name for u in md.derivatives}
    assert der == {**dict(zip(S.XD_NAMES, S.X_NAMES)), **dict(zip(S.XDD_NAMES, S.XD_NAMES))}


# ---- derivatives -----------------------------------------------------------------------------
def _on_contacts(c, X0, left, right, rng):
    """A random state on the contacts of the FMU's anchors (those of X0): positions perturbed and
    projected to round-off, velocities random and projected (impact map)."""
    anchors = [c.contact_rows(f, k, X0)[2][0] if k != "none" else 0.0 for f, k in (("left", left), ("right", right))]
    X = X0 + 0.05 * rng.standard_normal(9)
    if (left, right) != ("none", "none"):
        X = c.project_position(X, left, right, tuple(anchors), tol=1e-15)
    Xd = rng.standard_normal(9)
    Xd, _ = c.impact(X, Xd, left, right)
    return X, Xd, anchors


@pytest.mark.parametrize("knee,left,right", [("RK", "flat", "flat"), ("RK", "flat", "none"), ("CK", "heel", "toe"),
                                             ("CK", "none", "none"), ("RK", "toe", "flat")])
def test_derivatives_are_the_core_dynamics_on_the_contacts(knee, left, right):
    """On the contact manifold the Baumgarte terms vanish: fmi2GetDerivatives = [X', X''] of the
    core's b7_forward_dynamics (ctypes), to 1e-12, at random states and torques."""
    c = S.core(knee)
    X0 = S.consistent_start(c, left, right)
    me = M.ME()
    me.start(S.start_dict(X0), knee=knee, contact_left=left, contact_right=right)
    X0 = me.x()[:9]    # as the FMU placed it
    for _ in range(5):
        X, Xd, _ = _on_contacts(c, X0, left, right, RNG)
        Gamma = 5 * RNG.standard_normal(6)
        me.set(**{f"Gamma{i + 1}": g for i, g in enumerate(Gamma)})
        dx = me.f(0.3, np.concatenate([X, Xd]))
        Xdd, F, _ = c.forward_dynamics(X, Xd, Gamma, left, right)
        np.testing.assert_array_equal(dx[:9], Xd)
        assert np.max(np.abs(dx[9:] - Xdd)) <= 1e-12 * max(1.0, np.max(np.abs(Xdd))), (dx[9:], Xdd)
        # the outputs are the same numbers (derivative= of ddq*), the forces the core's multipliers
        np.testing.assert_array_equal(me.real(*S.XDD_NAMES), dx[9:])
        assert np.max(np.abs(me.real(*S.F_NAMES) - F)) <= 1e-10 * max(1.0, np.max(np.abs(F)))
    me.free()


def test_baumgarte_terms_off_the_contacts_are_the_least_kinetic_norm_correction():
    """Off the manifold: X'' = X''_core + D^-1 A^T (A D^-1 A^T)^-1 (-(alpha A X' + beta phi)),
    formed here in numpy from the core's D, A_c and contact coordinates (independent of the C)."""
    c = S.core("RK")
    left, right = "flat", "heel"
    alpha, beta = 7.0, 60.0
    X0 = S.consistent_start(c, left, right)
    me = M.ME()
    me.start(S.start_dict(X0), contact_left=left, contact_right=right, baumgarte_alpha=alpha, baumgarte_beta=beta)
    X0 = me.x()[:9]
    hp = float(S.model_description().modelVariables[[v.name for v in S.model_description().modelVariables]
                                                     .index("hp")].start)
    for _ in range(4):
        X, Xd, anchors = _on_contacts(c, X0, left, right, RNG)
        X = X + 1e-4 * RNG.standard_normal(9)           # off the positions
        Xd = Xd + 1e-2 * RNG.standard_normal(9)         # and off the velocities
        Gamma = RNG.standard_normal(6)
        me.set(**{f"Gamma{i + 1}": g for i, g in enumerate(Gamma)})
        dx = me.f(0.0, np.concatenate([X, Xd]))
        Xdd, _, _ = c.forward_dynamics(X, Xd, Gamma, left, right)
        D, _, _ = c.dynamics_terms(X, Xd)
        A, phi = [], []
        for (foot, kind), ax in zip((("left", left), ("right", right)), anchors):
            Af, _, cf = c.contact_rows(foot, kind, X)
            target = [ax, hp, 0.0] if kind == "flat" else [ax, 0.0]
            A.append(Af)
            phi.append(cf - np.array(target))
        A, phi = np.vstack(A), np.concatenate(phi)
        DiAt = np.linalg.solve(D, A.T)
        mu = np.linalg.solve(A @ DiAt, -(alpha * A @ Xd + beta * phi))
        want = Xdd + DiAt @ mu
        assert np.max(np.abs(dx[9:] - want)) <= 1e-9 * max(1.0, np.max(np.abs(want))), (dx[9:] - want)
        assert np.max(np.abs(want - Xdd)) > 1e-3      # the terms are there and not negligible
        # and they act as designed: c'' = -alpha c' - beta phi (c'' = A X'' + A' X')
        adot = np.concatenate([c.contact_rows(f, k, X, Xd)[1] for f, k in (("left", left), ("right", right))])
        np.testing.assert_allclose(A @ dx[9:] + adot, -(alpha * A @ Xd + beta * phi), atol=1e-8)
    me.free()


def test_baumgarte_holds_the_drift_of_a_long_cvode_run():
    """A pushed stand for 6 s with fmpy's CVode at a loose tolerance: constraint_error stays small
    with the default gains and grows without them."""
    from fmpy import simulate_fmu

    start = dict(stand_torques(), dq6=0.4, dq2=0.3)

    def run(alpha, beta):
        r = simulate_fmu(str(S.fmu_path()), fmi_type="ModelExchange", solver="CVode", stop_time=6.0,
                         relative_tolerance=1e-6, output_interval=1e-2, output=["constraint_error", "q6"],
                         start_values=dict(start, baumgarte_alpha=alpha, baumgarte_beta=beta))
        return r["constraint_error"]

    held, free = run(20.0, 100.0), run(0.0, 0.0)
    print(f"constraint_error over 6 s: Baumgarte max {held.max():.2e}, none max {free.max():.2e}")
    half = len(held) // 2
    assert held.max() < 20 * 1e-6                       # at the order of the solver's tolerance (1e-6)
    assert held[half:].max() <= 1.5 * held[:half].max()  # and bounded: no growth in the second half
    assert free.max() > 100 * held.max()
    assert free[-1] > 10 * free[len(free) // 10]        # without the terms the drift grows


# ---- against Co-Simulation --------------------------------------------------------------------
def _cs_and_me(stop, start_values, solver="CVode", interval=1e-3, **kw):
    """CS and ME runs sampled every interval (fmpy's ME Euler takes one step per output interval)."""
    from fmpy import simulate_fmu

    out = S.X_NAMES + S.XD_NAMES
    cs = simulate_fmu(str(S.fmu_path()), fmi_type="CoSimulation", stop_time=stop, output_interval=interval,
                      output=out, start_values=start_values, **kw)
    me = simulate_fmu(str(S.fmu_path()), fmi_type="ModelExchange", solver=solver, stop_time=stop,
                      relative_tolerance=1e-11 if solver == "CVode" else None, step_size=interval,
                      output_interval=interval, output=out, start_values=start_values, **kw)
    return cs, me


def test_cvode_equals_cs_on_the_pushed_default_stand():
    cs, me = _cs_and_me(1.0, dict(stand_torques(), dq6=0.3))
    assert np.array_equal(cs["time"], me["time"])
    err = np.max(np.abs(states(cs) - states(me)))
    print(f"default stand, push dq6 = 0.3: max |ME - CS| over 1 s = {err:.2e}")
    assert err < 1e-6
    assert np.max(np.abs(states(cs)[:, 6] - states(cs)[0, 6])) > 1e-2     # it did move


def test_euler_keeps_the_stand_at_rest_and_converges_to_cs_at_first_order():
    """fmpy's explicit Euler on the stand held by its equilibrium torques: the derivatives are zero
    there (Baumgarte terms included), so Euler keeps the state, as CS does. Pushed, Euler converges
    to the CS result at first order: halving the step halves the error."""
    cs, me = _cs_and_me(0.5, stand_torques(), solver="Euler", interval=1e-3)
    assert np.max(np.abs(states(cs) - states(me))) < 1e-9
    assert np.max(np.abs(states(me) - states(me)[0])) < 1e-9
    errs = []
    for h in (2e-4, 1e-4):
        cs, me = _cs_and_me(0.1, dict(stand_torques(), dq6=0.3), solver="Euler", interval=h)
        errs.append(np.max(np.abs(states(cs) - states(me))))
    print(f"Euler: max |ME - CS| {errs[0]:.2e} (h = 2e-4), {errs[1]:.2e} (h = 1e-4)")
    assert errs[1] < 1e-3
    assert 1.7 < errs[0] / errs[1] < 2.3


def test_one_foot_push_with_the_lqr_equals_cs():
    """The harness's LQR on one flat foot, a push dq6 = 0.5: CS (biped7.simulate, torques held over
    each 1 ms step) against ME driven by our own loop (torques set at each 1 ms point, then
    solve_ivp DOP853 over the step on fmi2GetDerivatives)."""
    from scipy.integrate import solve_ivp

    from harness_util import mode, pose

    start = pose("one_leg", "RK")
    m = mode("one_leg", "RK")
    ctrl = biped7.lqr(start, **m)
    push = dict(start, dq6=0.5)
    T, h = 0.4, 1e-3
    cs = biped7.simulate(T, start=push, torques=ctrl, progress=False, **m)
    me = M.ME()
    me.start(push, knee=m["knee"], contact_left=m["contact_left"], contact_right=m["contact_right"])
    xs = [me.x()]
    names = S.X_NAMES + S.XD_NAMES
    for k in range(int(round(T / h))):
        t0 = k * h
        y = dict(zip(names, xs[-1]))
        me.set(**{f"Gamma{i + 1}": g for i, g in enumerate(ctrl(t0, y))})
        sol = solve_ivp(me.f, (t0, t0 + h), xs[-1], method="DOP853", rtol=1e-12, atol=1e-12)
        me.set_x(t0 + h, sol.y[:, -1])
        me.fmu.completedIntegratorStep()
        xs.append(sol.y[:, -1])
    me.free()
    X_cs = states(cs)
    err = np.max(np.abs(np.array(xs) - X_cs))
    print(f"LQR one-foot push: max |ME - CS| over {T} s = {err:.2e}; peak q6 deviation "
          f"{np.max(np.abs(X_cs[:, 6] - X_cs[0, 6])):.3f}")
    assert len(xs) == len(X_cs)
    assert err < 1e-6
    assert np.max(np.abs(X_cs[:, 6] - X_cs[0, 6])) > 1e-2


def _events(log):
    return events_from_log([(st, cat, msg) for (_, st, cat, msg) in log])


def _drop(start, stop):
    """CS and ME (fmpy's CVode on the FMU's event indicators) of one run: results and event tables."""
    from fmpy import simulate_fmu

    res, evs = {}, {}
    for kind in ("CoSimulation", "ModelExchange"):
        log = []

        def logger(env, name, status, category, message, log=log):
            log.append(("", status, category.decode(), message.decode().replace("%%", "%")))

        extra = dict(solver="CVode", relative_tolerance=1e-11, record_events=False) if kind == "ModelExchange" else {}
        res[kind] = simulate_fmu(str(S.fmu_path()), fmi_type=kind, stop_time=stop, output_interval=1e-3,
                                 output=S.X_NAMES + S.XD_NAMES + ["mode_left", "mode_right", "event_count"],
                                 start_values=start, debug_logging=True, logger=logger, **extra)
        evs[kind] = _events(log)
    return res["CoSimulation"], res["ModelExchange"], evs["CoSimulation"], evs["ModelExchange"]


def test_flat_drop_with_contact_auto_same_events_and_states_as_cs():
    """A drop from 3 cm, feet level, no torques, contact_auto: the four corners touch down at once at
    sqrt(2 h / g), the plastic impact, then the robot sinks in double support: ME = CS."""
    cs, me, ev_cs, ev_me = _drop(dict(zH=ZH0 + 0.03, contact_auto=True, contact_left=0, contact_right=0), 0.4)
    assert len(ev_cs) == len(ev_me) == 4 and set(ev_me["what"]) == {"touchdown"}
    np.testing.assert_allclose(ev_me["time"], ev_cs["time"], atol=1e-6)
    assert abs(ev_me["time"][0] - np.sqrt(2 * 0.03 / G)) < 1e-6
    np.testing.assert_allclose(ev_me["impulse"], ev_cs["impulse"], rtol=1e-6)
    err = np.max(np.abs(states(cs) - states(me)))
    print(f"flat drop: max |ME - CS| {err:.2e}")
    assert err < 1e-6
    assert np.array_equal(cs["mode_left"], me["mode_left"]) and np.array_equal(cs["event_count"], me["event_count"])


def test_tilted_drop_first_events_as_cs():
    """Feet tilted, no torques: toe touchdown, roll-overs, lift-offs; the first events (before the
    limp robot starts rocking on its feet, where event sequences become chaotic) at the same times
    and of the same kind in ME and CS, and the states equal up to there."""
    cs, me, ev_cs, ev_me = _drop(dict(zH=ZH0 + 0.03, q0=0.03, q5=-0.03, contact_auto=True, contact_left=0,
                                      contact_right=0), 0.1)
    k = 8
    print("CS events:", [(round(float(e["time"]), 9), str(e["foot"]), str(e["corner"]), str(e["what"])) for e in ev_cs[:k]])
    assert len(ev_cs) >= k and len(ev_me) >= k
    assert {"touchdown", "lift-off"} <= set(ev_cs["what"][:k])
    np.testing.assert_allclose(ev_me["time"][:k], ev_cs["time"][:k], atol=1e-6)
    assert list(ev_me["what"][:k]) == list(ev_cs["what"][:k]) and list(ev_me["foot"][:k]) == list(ev_cs["foot"][:k])
    upto = cs["time"] < ev_cs["time"][k - 1] - 1e-3
    near = np.zeros(len(cs), bool)
    for t in ev_cs["time"][:k]:
        near |= np.abs(cs["time"] - t) < 1.5e-3      # the two interfaces sample an event instant differently
    err = np.max(np.abs(states(cs) - states(me))[upto & ~near])
    print(f"tilted drop: max |ME - CS| before event {k} {err:.2e}")
    assert err < 1e-6


# ---- an independent ME driver -----------------------------------------------------------------
@pytest.mark.parametrize("h0", [0.02, 0.1])
def test_own_driver_finds_the_free_fall_touchdown(h0):
    """scipy's solve_ivp with event functions on fmi2GetEventIndicators: the robot at rest h0 above
    the ground falls freely and touches down with all four corners at sqrt(2 h0 / g)."""
    me = M.ME()
    me.start(dict(zH=ZH0 + h0), contact_left="none", contact_right="none", contact_auto=True)
    np.testing.assert_allclose(me.indicators()[:4], h0, atol=1e-12)  # the four corner heights
    np.testing.assert_array_equal(me.indicators()[4:], 1.0)          # free feet: no friction event
    M.integrate(me, np.sqrt(2 * h0 / G) + 0.01)
    t_td, changed = me.events[0]
    print(f"touchdown at {t_td:.12f} s, analytic {np.sqrt(2 * h0 / G):.12f} s")
    assert abs(t_td - np.sqrt(2 * h0 / G)) < 1e-6
    assert changed                                 # the impact re-initialised the velocities
    assert (me.get("mode_left"), me.get("mode_right")) == (1, 1)
    assert me.get("event_count") >= 1 and me.get("last_event_time") == pytest.approx(t_td, abs=1e-12)
    z = me.indicators()
    assert np.all(z > 0)                           # now the corners' normal forces, all pushing
    me.free()
