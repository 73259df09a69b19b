"""Issue 15 items 3 and 4: Coulomb friction with stick/slip events, and the Zeno rule (contact_auto).

Checked against independent expectations: a robot held rigid by stiff joint feedback sliding on both
flat feet decelerates at mu g (Newton: the friction is mu times the weight); with mu large the results
equal those of the sticking-only model (tests/data/sticking_reference.json, computed before friction
existed); the energy never grows beyond the actuators' work (friction only dissipates); the 5 cm drop
settles in tens of events and gives the same events and final state with 1 ms and 10 ms steps."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fmu_support as S
from biped7.core import Core

TH = [f"th{i}" for i in range(1, 7)]
DTH = [f"dth{i}" for i in range(1, 7)]
REF = json.loads((Path(__file__).parent / "data" / "sticking_reference.json").read_text())


SKIS = {"Lp": 1.6, "lp": 0.8}   # feet 1.6 m long, the ankle at the middle: the robot cannot tip at mu <= 1


def sliding_torques(knee, mu, params, v0, g=9.81):
    """Joint torques of the rigid slide (every body at v0, decelerating at mu g, both flat feet sliding
    forward, friction -mu Fz at the sole: the ankle wrench (Fx, Fz, My + hp Fx)), from the core's D, H, Q,
    B and contact rows by numpy: D X'' + H + Q = B Gamma + sum_f [A_z - mu (A_x + hp A_angle)]^T Fz_f +
    A_angle^T My_f. The one free split between the feet is chosen for the largest smallest corner force
    (statics only: the deceleration is measured from the FMU). Returns (Gamma, smallest corner force N)."""
    c = Core(knee, params)
    X, _ = c.default_state()
    Xd = np.zeros(9)
    Xd[7] = v0
    D, H, Q = c.dynamics_terms(X, Xd)
    A = np.vstack([c.contact_rows(f, "flat", X)[0] for f in ("left", "right")])
    hp = c.params["hp"]
    M = np.zeros((9, 10))
    M[:, :6] = c.input_matrix()
    for f in range(2):
        M[:, 6 + 2 * f] = A[3 * f + 1] - mu * (A[3 * f] + hp * A[3 * f + 2])
        M[:, 7 + 2 * f] = A[3 * f + 2]
    Xdd = np.zeros(9)
    Xdd[7] = -mu * g
    rhs = D @ Xdd + H + Q
    sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
    null = np.linalg.svd(M)[2][-1]

    def smallest(x):
        return min(min(c.corner_forces(X, f, "flat", [-mu * x[6 + 2 * i], x[6 + 2 * i], x[7 + 2 * i] - hp * mu * x[6 + 2 * i]]))
                   for i, f in enumerate(("left", "right")))
    sol = max((sol + t * null for t in np.linspace(-2000, 2000, 801)), key=smallest)
    assert np.abs(M @ sol - rhs).max() < 1e-9
    return sol[:6], smallest(sol)


def held_slide(mu, knee, v0=1.0, T=0.08, h=1e-3, Kp=3000.0, Kd=60.0, params=SKIS):
    """Default double support moving forward at v0 (every body), contact_auto, joints held at the start
    pose by PD on th (1 ms sample and hold) around the rigid slide's torques (sliding_torques, also the
    start's inputs). Returns times, dxCoM, slips, the energy/work records."""
    Gff, _ = sliding_torques(knee, mu, params, v0)
    s = S.Slave(logging=True)
    s.start({"dxH": v0, **{f"Gamma{i + 1}": float(g) for i, g in enumerate(Gff)}},
            params={"contact_auto": True, "mu": mu, "knee": knee, **params})
    th0 = s.real(*TH)
    ts, vs, slips, rows = [], [], [], []
    for _ in range(int(round(T / h))):
        th, dth = s.real(*TH), s.real(*DTH)
        G = Gff - Kp * (th - th0) - Kd * dth
        s.set(**{f"Gamma{i + 1}": float(g) for i, g in enumerate(G)})
        E0, c0 = s.get("Ekin") + s.get("Epot"), s.get("event_count")
        ts.append(s.t)
        vs.append(s.get("dxCoM"))
        slips.append((s.get("slip_left"), s.get("slip_right")))
        s.step(h)
        rows.append((E0, s.get("Ekin") + s.get("Epot"), float(np.dot(G, s.real(*TH) - th)), c0, s.get("event_count")))
    s.free()
    return np.array(ts), np.array(vs), slips, rows


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_the_default_feet_cannot_carry_a_rigid_slide_beyond_mu_0_17(knee):
    """Why the mu g check uses long feet: a rigid robot decelerating at mu g needs its centre of pressure
    mu z_CoM = 0.83 mu m ahead of its CoM (moments about the CoM), and the joint torques leave one
    internal force between the feet: with the default feet (front toe 0.22 m ahead, rear toe 0.06 m) no
    torques keep all four corners pushing beyond mu ~ 0.17. There the robot tips over a toe, as it did at
    mu >= 0.2 with the PD alone, whose 1 ms sample and hold then destabilised the lifted light foot
    (Kd h / I_foot = 60 * 1e-3 / 0.0066 = 9 > 2: the integrator failure at h = 2e-9 s; physics and the
    controller, not the sliding dynamics). With 1.6 m feet the slide is feasible up to mu = 0.8."""
    assert sliding_torques(knee, 0.1, {}, 1.0)[1] > 30
    assert sliding_torques(knee, 0.2, {}, 1.0)[1] < -10
    assert sliding_torques(knee, 0.8, SKIS, 1.0)[1] > 5


@pytest.mark.parametrize("mu", [0.1, 0.2, 0.4, 0.6, 0.8])
@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_a_rigid_robot_sliding_on_both_feet_decelerates_at_mu_g(knee, mu):
    ts, vs, slips, rows = held_slide(mu, knee)
    assert all(sl == (1, 1) for sl in slips[1:]), slips[:5]          # both feet slide forward throughout
    a = np.polyfit(ts, vs, 1)[0]
    print(knee, mu, "deceleration / mu g", -a / (mu * 9.81))
    assert -a == pytest.approx(mu * 9.81, rel=0.01)
    # friction never does positive work: the energy changes by at most the actuators' work (within the
    # integrator's 1e-10 tolerance and the sample-and-hold torques' exact work Gamma . dth)
    for E0, E1, W, c0, c1 in rows:
        assert E1 - E0 <= W + 1e-7 * max(1.0, abs(E0)), (E0, E1, W)
    # and it does dissipate: mu M g v per second
    loss = sum(W - (E1 - E0) for E0, E1, W, _, _ in rows)
    assert loss > 0.5 * mu * 9.81 * S.core(knee).total_mass * np.mean(vs) * ts[-1]


@pytest.mark.parametrize("run", REF["runs"], ids=lambda r: f"{r['knee']}-tilt{r['tilt']}")
def test_with_mu_large_the_results_are_the_sticking_ones(run):
    """mu = 100: the flat 5 cm drops of the sticking-only model (impact, double support), bit for bit in
    the events and to 1e-12 in the state."""
    core = Core(run["knee"], {"mu": 100.0})
    X, Xd = core.default_state()
    X[0] = X[5] = run["tilt"]
    z, _ = core.corners(X)
    X[8] += 0.05 - z.min()
    sim = core.simulator(X, Xd, "none", "none", contact_auto=True)
    for _ in range(int(round(run["T"] / run["h"]))):
        sim.step(run["h"])
    assert sim.event_count == run["event_count"] and list(sim.modes) == run["modes"]
    assert [e["time"] for e in sim.events] == run["event_times"]
    np.testing.assert_allclose(np.r_[sim.X, sim.Xd], np.r_[run["X"], run["Xd"]], rtol=0, atol=1e-12)


def case_start(case, knee="RK"):
    """The issue's two runs (zero torques, contact_auto, both feet free at the start): "drop", the default
    pose with its lowest corner 5 cm up; "tilted", RK, zH = 0.9, q0 = 0.05, q5 = -0.03, dxH = 0.2."""
    if case == "drop":
        core = S.core(knee)
        X, _ = core.default_state()
        z, _ = core.corners(X)
        return {"zH": X[8] + 0.05 - z.min()}
    return {"zH": 0.9, "q0": 0.05, "q5": -0.03, "dxH": 0.2}


def drop_5cm(h, knee="RK", T=1.0, case="drop"):
    """One of the issue's runs (case_start) over T s of CS steps h through the FMU. Returns the final
    state, the events table (harness parser), the count and the slip states."""
    from biped7.simulation import events_from_log
    s = S.Slave(logging=True)
    s.start(case_start(case, knee), params={"contact_auto": True, "knee": knee},
            contact_left="none", contact_right="none")
    for _ in range(int(round(T / h))):
        s.step(h)
    ev = events_from_log([(st, cat, msg) for (_, st, cat, msg) in s.log])
    out = s.state(), ev, s.get("event_count"), (s.get("slip_left"), s.get("slip_right"))
    s.free()
    return out


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_the_5cm_drop_settles_in_tens_of_events_the_same_with_1_and_10_ms_steps(knee):
    """The drop that made ~450 events (thousands in drop_and_stand.py) and depended on the step size
    after a burst of micro-impacts: now a landing, the feet sliding apart, roll-overs and sticking again,
    the same events (1e-6 s) and final state (1e-6) over the whole second with 1 ms and 10 ms steps."""
    y1, ev1, n1, sl1 = drop_5cm(1e-3, knee)
    y10, ev10, n10, sl10 = drop_5cm(1e-2, knee)
    print(knee, n1, "events;", [(round(float(t), 6), str(f), str(c), str(w)) for t, f, c, w in
                                zip(ev1["time"], ev1["foot"], ev1["corner"], ev1["what"])])
    assert n1 == n10 and n1 < 50
    assert len(ev1) == len(ev10) and list(ev1["what"]) == list(ev10["what"]) and list(ev1["foot"]) == list(ev10["foot"])
    np.testing.assert_allclose(ev1["time"], ev10["time"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(y1, y10, rtol=0, atol=1e-6)
    assert "slip" in set(ev1["what"]) and "stick" in set(ev1["what"])   # the feet slid apart and stuck again


def me_drop_5cm(rtol, knee="RK", T=1.0, case="drop"):
    """One of the issue's runs (case_start) in Model Exchange under fmpy's CVode (rtol): the final state
    and the logged events."""
    from fmpy import simulate_fmu
    from biped7.simulation import events_from_log
    log = []

    def logger(*args):
        msg = args[-1].decode() if isinstance(args[-1], bytes) else str(args[-1])
        cat = args[-2].decode() if isinstance(args[-2], bytes) else str(args[-2])
        log.append((args[-3] if len(args) >= 3 else 0, cat, msg))

    r = simulate_fmu(str(S.fmu_path()), fmi_type="ModelExchange", solver="CVode", relative_tolerance=rtol,
                     start_values={"contact_auto": True, "contact_left": 0, "contact_right": 0,
                                   "knee": 2 if knee == "RK" else 1, **case_start(case, knee)},
                     stop_time=T, output_interval=1e-3, output=S.X_NAMES + S.XD_NAMES, logger=logger,
                     debug_logging=True)
    y = np.array([r[n][-1] for n in S.X_NAMES + S.XD_NAMES])
    return y, events_from_log(log)


def test_the_tilted_rk_run_gives_the_same_events_with_1_and_10_ms_steps():
    """The issue's second run (RK, zH = 0.9, q0 = 0.05, q5 = -0.03, dxH = 0.2, zero torques): toe landings,
    lift-offs, roll-overs, slips and sticks, the same with 1 ms and 10 ms CS steps over the whole second."""
    y1, ev1, n1, _ = drop_5cm(1e-3, case="tilted")
    y10, ev10, n10, _ = drop_5cm(1e-2, case="tilted")
    print(n1, "events, final |1 ms - 10 ms|", np.abs(y1 - y10).max())
    assert n1 == n10 and len(ev1) == len(ev10) > 20
    assert list(ev1["what"]) == list(ev10["what"]) and list(ev1["foot"]) == list(ev10["foot"])
    np.testing.assert_allclose(ev1["time"], ev10["time"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(y1, y10, rtol=0, atol=1e-6)
    assert {"touchdown", "lift-off", "roll-over", "slip", "stick"} <= set(ev1["what"])


# the CVode tolerance at which each run meets the done-when figure (1e-6 in the events and the final state)
ME_RTOL = {"drop": 1e-10, "tilted": 1e-11}


@pytest.mark.parametrize("case", ["drop", "tilted"])
def test_model_exchange_gives_the_events_and_final_state_of_co_simulation(case):
    """The issue's two runs under fmpy's CVode at rtol 1e-7 .. 1e-12: every one runs the whole second (at
    1e-10 the drop used to stop at 0.4952 s, and at 1e-7 and 1e-11 at 0.5774 s, the tilted run at 1e-10,
    with an event iteration that did not settle: a corner released at the ground counted as touching down
    at the same instant) with the event instants of CS; at ME_RTOL the instants to 1e-6 s and the final
    state to 1e-6. What is left between ME and CS is CVode's global error: it falls with rtol (a model
    disagreement would not), by a factor of ~500 from 1e-8 to 1e-11."""
    y_cs, ev_cs, _, _ = drop_5cm(1e-3, case=case)
    t_cs = np.unique(np.round(ev_cs["time"], 7))
    err = {}
    for rtol in (1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
        y_me, ev_me = me_drop_5cm(rtol, case=case)
        t_me = np.unique(np.round(ev_me["time"], 7))
        assert len(t_me) == len(t_cs), (rtol, t_me, t_cs)
        err[rtol] = np.abs(y_me - y_cs).max()
        print(f"{case}: rtol {rtol:g}: final |ME - CS| {err[rtol]:.1e}, events |dt| {np.abs(t_me - t_cs).max():.1e}")
        if rtol <= ME_RTOL[case]:
            np.testing.assert_allclose(t_me, t_cs, rtol=0, atol=1e-6)
            assert err[rtol] < 1e-6
    assert err[1e-8] > 100 * err[1e-11] and err[1e-7] > err[1e-8] > err[1e-9] > err[1e-10] > err[1e-11]


def me_driven_by_scipy(rtol, method, case):
    """One of the issue's runs in Model Exchange through the suite's independent ME driver (scipy's
    solve_ivp with the event indicators as event functions, me_support.integrate), with the absolute
    tolerance the FMI 2.0 standard suggests, nominal * tolerance * 0.01 (every nominal is 1): the final
    state and the event instants."""
    import inspect
    import me_support as M
    src = inspect.getsource(M.integrate).replace('method="DOP853"', "method=METHOD")
    ns = dict(vars(M), METHOD=method)
    exec(src, ns)
    me = M.ME()
    try:
        me.start(case_start(case), params={"contact_auto": True, "knee": "RK"},
                 contact_left="none", contact_right="none")
        _, xs = ns["integrate"](me, 1.0, rtol=rtol, atol=0.01 * rtol)
        return xs[-1], np.unique(np.round([t for t, changed in me.events if changed], 7))
    finally:
        me.free()


@pytest.mark.parametrize("case", ["drop", "tilted"])
def test_model_exchange_at_rtol_1e8_equals_co_simulation_under_an_implicit_runge_kutta(case):
    """The done-when's figure at the issue's tolerance 1e-8: the FMU's Model Exchange equations, integrated
    by an L-stable implicit Runge-Kutta method (scipy's Radau, order 5) at rtol 1e-8, give CS's events to
    1e-6 s and its final state to 1e-6 on both runs. fmpy's CVode (a BDF method) does not at 1e-8 (drop
    2.5e-5, tilted 1.9e-4: the test above), and neither does scipy's BDF through the same driver (printed):
    the gap at 1e-8 is the BDF family's global error over a second of impacts, not a difference between
    the two interfaces' equations."""
    y_cs, ev_cs, _, _ = drop_5cm(1e-3, case=case)
    t_cs = np.unique(np.round(ev_cs["time"], 7))
    y, t = me_driven_by_scipy(1e-8, "Radau", case)
    y_bdf, _ = me_driven_by_scipy(1e-8, "BDF", case)
    print(f"{case}: rtol 1e-8: Radau final |ME - CS| {np.abs(y - y_cs).max():.1e}, "
          f"events |dt| {np.abs(t - t_cs).max() if len(t) == len(t_cs) else np.inf:.1e}; "
          f"scipy BDF final |ME - CS| {np.abs(y_bdf - y_cs).max():.1e}")
    assert len(t) == len(t_cs) > 5
    np.testing.assert_allclose(t, t_cs, rtol=0, atol=1e-6)
    assert np.abs(y - y_cs).max() < 1e-6


def test_model_exchange_at_the_fmus_default_tolerance_equals_co_simulation():
    """A tool that integrates Model Exchange with no tolerance of its own takes the modelDescription's
    DefaultExperiment tolerance (fmpy: otherwise 1e-5): it is the CS solver's, 1e-10, at which fmpy's CVode
    gives the drop's events to 1e-6 s and final state to 1e-6 of CS (at fmpy's 1e-5 the final state is 1.3e-2 off)."""
    from fmpy import read_model_description, simulate_fmu
    md = read_model_description(str(S.fmu_path()))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(md.defaultExperiment.tolerance) == float(start["solver_tolerance"]) == 1e-10
    y_cs, ev_cs, _, _ = drop_5cm(1e-3)
    r = simulate_fmu(str(S.fmu_path()), fmi_type="ModelExchange", solver="CVode",
                     start_values={"contact_auto": True, "contact_left": 0, "contact_right": 0, "knee": 2,
                                   **case_start("drop")},
                     stop_time=1.0, output_interval=1e-3, output=S.X_NAMES + S.XD_NAMES)
    y = np.array([r[n][-1] for n in S.X_NAMES + S.XD_NAMES])
    print(f"drop, ME at the default tolerance: final |ME - CS| {np.abs(y - y_cs).max():.1e}")
    assert np.abs(y - y_cs).max() < 1e-6


# ---- the shipped gaits: they stick at mu = 0.8, and slip (and the FMU says so) at mu = 0.05 --------
GAITS = Path(__file__).resolve().parents[1] / "examples" / "data"


def walk_at(knee, mu, steps=3):
    """A shipped gait (examples/data/gait_<knee>_0.4.npz) walked by biped7.gait.walk with the FMU's mu
    set; the result, or the rows up to a failure (the error's .result) and the error."""
    from biped7 import gait as G
    from biped7.errors import SimulationError
    from biped7.orbit import WalkStopped
    g = G.load(GAITS / f"gait_{knee}_0.4.npz")
    try:
        return G.walk(g, steps, params=dict(g.params, mu=mu), progress=False), None
    except (SimulationError, WalkStopped) as e:
        return e.result, e


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_the_shipped_gaits_stick_at_mu_0_8_as_without_friction(knee):
    """mu = 0.8: every foot sticks (slip outputs 0, no slip/stick event) and the steps are those of mu = 100
    (the sticking-only contact): the same feet touch down at the same instants to 1e-5 s (1 % of a
    communication step), positions within 1e-3 rad. (Not to round-off: at each touchdown the trailing
    toe's sticking impulse leaves the cone of mu = 0.8 and the frictional impact lets it go at once
    instead of microseconds later; the IPOPT gaits shipped since stop 14 land heel first and the next
    touchdowns move by 3e-9 s (CK) and 6.6e-6 s (RK); the Bezier gaits before them moved < 1e-9 s.)"""
    r, err = walk_at(knee, 0.8)
    ref, err_ref = walk_at(knee, 100.0)
    assert err is None and err_ref is None
    assert np.all(r["slip_left"] == 0) and np.all(r["slip_right"] == 0)
    assert np.all(r["vslip_left"] == 0) and np.all(r["vslip_right"] == 0)
    assert not {"slip", "stick"} & set(r.events["what"]) and "touchdown" in set(r.events["what"])
    assert len(r.touchdowns) == len(ref.touchdowns) >= 3
    np.testing.assert_allclose([t for t, _ in r.touchdowns], [t for t, _ in ref.touchdowns], rtol=0, atol=1e-5)
    assert [f for _, f in r.touchdowns] == [f for _, f in ref.touchdowns]
    assert max(np.abs(r[n] - ref[n]).max() for n in S.X_NAMES) < 1e-3


def test_at_mu_0_05_a_shipped_gait_slips_and_the_fmu_says_so():
    """mu = 0.05: the CK gait's stance foot cannot hold the gait's forces and slides: slip_* = +-1 and
    |vslip_*| > 1e-3 m/s in the outputs, before the walk stops (the robot, sliding, falls: the walk raises
    with the rows so far). The slide is in the events table (the FMU's logEvents lines) when it begins
    after the start; the shipped gait's stance foot needs |Fx| / Fz = 0.05 at t = 0 already, so it
    slides from the start, in the mode the start selects: slip_left = 1 and |FxL| = mu FzL there."""
    r, err = walk_at("CK", 0.05)
    print("stopped:", err)
    if r["slip_left"][0] != 0:
        assert abs(abs(r["FxL"][0]) - 0.05 * r["FzL"][0]) < 1e-9 * r["FzL"][0]
    else:
        assert "slip" in set(r.events["what"])
    slipping = (r["slip_left"] != 0) | (r["slip_right"] != 0)
    assert slipping.sum() >= 10 and set(np.unique(r["slip_left"])) | set(np.unique(r["slip_right"])) <= {-1, 0, 1}
    vs = np.maximum(np.abs(np.where(r["slip_left"] != 0, r["vslip_left"], 0)),
                    np.abs(np.where(r["slip_right"] != 0, r["vslip_right"], 0)))
    assert vs.max() > 1e-3
    # at mu = 0.8 the same gait never slips (test above): the slip is the friction's
    r8, _ = walk_at("CK", 0.8, steps=1)
    assert not ((r8["slip_left"] != 0) | (r8["slip_right"] != 0)).any()


# ---- fmi2GetDirectionalDerivative while a foot slides ------------------------------------------
DER_NAMES = S.XD_NAMES + S.XDD_NAMES
SLIDE_OUTS = S.XDD_NAMES + S.F_NAMES + ["vslip_left", "vslip_right", "xCoPL", "xCoPR"]
V = 0.3 / (0.8 * np.cos(0.1))      # dq3 = dq4 = -V holds the right ankle still while the hip moves at 0.3 m/s
SLIDES = {
    "both flat sliding": (dict(dxH=1.0), 0.1, (1, 1), (1, 1)),
    "left flat sliding, right toe sticking": (dict(dxH=0.3, dq3=-V, dq4=-V), 0.2, (1, 3), (1, 0)),
    "left toe and right flat sliding backward": (dict(q5=-0.3, dxH=-0.05), 0.2, (3, 1), (-1, -1)),
}


@pytest.mark.parametrize("gains", [(20.0, 100.0), (0.0, 0.0)], ids=["ME-Baumgarte", "no-stabilisation"])
@pytest.mark.parametrize("knee", ["CK", "RK"])
@pytest.mark.parametrize("case", list(SLIDES))
def test_directional_derivatives_while_a_foot_slides_are_those_of_the_sliding_dynamics(case, knee, gains):
    """fmi2GetDirectionalDerivative in a sliding mode (the non-symmetric KKT system differentiated, issue 15):
    the Jacobian of der(x) and of the outputs (accelerations, forces, slip velocities, centres of pressure)
    w.r.t. the 18 states and 6 torques equals central differences of the FMU's own fmi2GetDerivatives and
    outputs (relative 1e-7), off the contacts by 1e-4 where Baumgarte's terms act (gains (0, 0): the
    dynamics Co-Simulation integrates)."""
    from me_support import ME
    start, mu, modes, slips = SLIDES[case]
    rng = np.random.default_rng(len(case) + len(knee) + int(gains[0]))
    me = ME().start(start=start, knee=knee, contact_auto=True, mu=mu, baumgarte_alpha=gains[0],
                    baumgarte_beta=gains[1])
    try:
        sl = (me.get("slip_left"), me.get("slip_right"))
        assert (me.get("mode_left"), me.get("mode_right")) == modes and sl == slips
        G = rng.uniform(-5, 5, 6)
        me.set(**{f"Gamma{i + 1}": g for i, g in enumerate(G)})
        x = me.x()
        if gains[0] > 0:
            x[:9] += rng.uniform(-1e-4, 1e-4, 9)
        me.set_x(0.0, x)
        names, knowns = DER_NAMES + SLIDE_OUTS, S.X_NAMES + S.XD_NAMES + [f"Gamma{i}" for i in range(1, 7)]
        J = np.array([me.fmu.getDirectionalDerivative([me.vr[n] for n in names], [me.vr[k]], [1.0])
                      for k in knowns]).T

        def values(xx, GG):
            me.set(**{f"Gamma{i + 1}": g for i, g in enumerate(GG)})
            me.set_x(0.0, xx)
            return np.concatenate([me.dx(), me.real(*SLIDE_OUTS)])
        FD = np.zeros_like(J)
        for j in range(18):
            h = 1e-6 * max(1.0, abs(x[j]))
            e = np.zeros(18)
            e[j] = h
            FD[:, j] = (values(x + e, G) - values(x - e, G)) / (2 * h)
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1e-3
            FD[:, 18 + j] = (values(x, G + e) - values(x, G - e)) / 2e-3
        values(x, G)
        err = np.abs(J - FD) / np.abs(FD).max()
        i, j = np.unravel_index(np.argmax(err), err.shape)
        print(case, knee, gains, "slip", sl, f"max rel |J - FD| {err.max():.1e} at d{names[i]}/d{knowns[j]}")
        assert err.max() < 1e-7
        # the sliding foot's slip velocity and friction force move: the derivatives are not those of a sticking foot
        f = 0 if sl[0] else 1
        assert np.abs(J[names.index(["vslip_left", "vslip_right"][f])]).max() > 0.1
        assert not me.errors()
    finally:
        me.free()
