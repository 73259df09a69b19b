"""contact_auto in the core (biped7_contact.c, b7_sim_step_events through biped7.core.Simulator):
the rigid drop against the free-fall time sqrt(2 h / g), the unilateral impact (energy, impulses,
touching corners at rest), the energy/work balance between events, lift-off and roll-over times
against an independent root finding on the bilateral dynamics (scipy DOP853 with event functions on
the core's forward dynamics, the corner forces from the statics of the sole written here), a hybrid
reference for one drop of each knee, and the cascade guard."""
import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from biped7.core import Core, CoreError

CORNERS = (("left", "heel"), ("left", "toe"), ("right", "heel"), ("right", "toe"))


def dropped(core, h, tilt=0.0):
    """The default pose at rest in flight, feet tilted by ``tilt`` (toe up), lowest corner at h."""
    X, Xd = core.default_state()
    X[0] = X[5] = tilt
    z, _ = core.corners(X)
    X[8] += h - z.min()
    return X, Xd


def corner_normals(core, X, mode, F):
    """Normal forces (or impulses) of the 4 corners from the wrenches F (layout FxL FzL MyL FxR FzR
    MyR) by the statics of the sole, written independently of the core: a flat foot's corners at
    ankle + R(q) (-lp, -hp) and (Lp - lp, -hp); heel/toe: the point's Fz."""
    p = core.params
    out = np.zeros(4)
    for f, q in ((0, X[0]), (1, X[5])):
        Fx, Fz, My = F[3 * f:3 * f + 3]
        if mode[f] == "flat":
            c, s = math.cos(q), math.sin(q)
            hx, tx = -p["lp"] * c + p["hp"] * s, (p["Lp"] - p["lp"]) * c + p["hp"] * s
            rz = -p["hp"] * c + 0.5 * (p["Lp"] - 2 * p["lp"]) * s
            Nt = (My + rz * Fx - hx * Fz) / (tx - hx)
            out[2 * f:2 * f + 2] = (Fz - Nt, Nt)
        elif mode[f] == "heel":
            out[2 * f] = Fz
        elif mode[f] == "toe":
            out[2 * f + 1] = Fz
    return out


def active(mode, c):
    m = mode[c // 2]
    return m == "flat" or (m == "heel" and c % 2 == 0) or (m == "toe" and c % 2 == 1)


def heights(core, X):
    """Corner heights from the core's contact rows (heel/toe point z), not from b7_corners."""
    z = []
    for foot in ("left", "right"):
        for kind in ("heel", "toe"):
            z.append(core.contact_rows(foot, kind, X)[2][1])
    return np.array(z)


def bilateral_first_event(core, X, Xd, G, mode, t_max):
    """Independent reference: DOP853 (rtol 1e-12) on the core's forward dynamics in ``mode``, event
    functions the corner normal forces (active corners) and heights (free corners)."""
    def rhs(t, y):
        Xdd, _, _ = core.forward_dynamics(y[:9], y[9:], G, *mode)
        return np.r_[y[9:], Xdd]

    events = []
    for c in range(4):
        def ev(t, y, c=c):
            if active(mode, c):
                _, F, _ = core.forward_dynamics(y[:9], y[9:], G, *mode)
                return corner_normals(core, y[:9], mode, F)[c]
            return heights(core, y[:9])[c]
        ev.terminal, ev.direction = True, -1
        events.append(ev)
    sol = solve_ivp(rhs, (0, t_max), np.r_[X, Xd], method="DOP853", rtol=1e-12, atol=1e-12, events=events)
    hits = [(te[0], c) for c, te in enumerate(sol.t_events) if len(te)]
    assert hits, "the reference saw no event"
    return min(hits)


def run(sim, t_end, step, until_events=None):
    n = int(round(t_end / step))
    for _ in range(n):
        sim.step(step)
        if until_events and len(sim.events) >= until_events:
            break
    return sim


# ---- rigid drop ---------------------------------------------------------------------------------
@pytest.mark.parametrize("knee", ["CK", "RK"])
@pytest.mark.parametrize("tilt", [0.0, 0.05])
def test_rigid_drop_touchdown_time_and_impact(knee, tilt):
    core = Core(knee)
    h = 0.01
    X, Xd = dropped(core, h, tilt)
    sim = core.simulator(X, Xd, "none", "none", contact_auto=True)
    assert sim.modes == ("none", "none")
    run(sim, 0.06, 1e-3, until_events=1)
    t_td = math.sqrt(2 * h / core.params["g"])
    first = [e for e in sim.events if abs(e["time"] - sim.events[0]["time"]) == 0]
    print(knee, tilt, "touchdown", first[0]["time"], "analytic", t_td, "error", first[0]["time"] - t_td)
    assert abs(first[0]["time"] - t_td) <= 1e-9
    landed = {(e["foot"], e["corner"]) for e in first}
    if tilt == 0:
        assert landed == set(CORNERS)          # all four corners at once: both feet flat
        assert first[0]["after"] == ("flat", "flat")
    else:
        assert landed == {("left", "heel"), ("right", "heel")}
        assert first[0]["after"] == ("heel", "heel")
    for e in first:
        assert e["what"] == "touchdown" and e["impulse"] >= 0
        assert e["Ekin_after"] <= e["Ekin_before"]


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_unilateral_impact_at_the_touchdown_state(knee):
    """The impact at the analytic touchdown state: touching corners at rest to 1e-12, every normal
    impulse >= 0 (from the statics of the sole here), kinetic energy not increased."""
    core = Core(knee)
    g = core.params["g"]
    for tilt in (0.0, 0.05, -0.05):
        X, Xd = dropped(core, 0.0, tilt)
        Xd[8] = -math.sqrt(2 * g * 0.01)        # all bodies falling at the speed of a 1 cm drop
        sim = core.simulator(X, np.zeros(9), "none", "none", contact_auto=False)
        sim._s.Xd[:] = Xd
        sim.opts.contact_auto = 1
        ev = sim.resolve()
        mode = sim.modes
        z, vz = core.corners(sim.X, sim.Xd)
        k0, k1 = core.kinematics(X, Xd)["Ekin"], core.kinematics(sim.X, sim.Xd)["Ekin"]
        In = corner_normals(core, sim.X, ("heel" if tilt > 0 else "toe" if tilt < 0 else "flat",) * 2,
                            np.array(ev.impulse))
        print(knee, tilt, mode, "Ekin", k0, "->", k1, "normal impulses", In)
        assert mode == (("heel", "heel") if tilt > 0 else ("toe", "toe") if tilt < 0 else ("flat", "flat"))
        for c in range(4):
            if active(mode, c):
                assert abs(vz[c]) <= 1e-12 and abs(z[c]) <= 1e-12
                assert In[c] > 0
            else:
                assert z[c] > 0
        assert np.allclose(In, np.array(ev.impulse_n), rtol=1e-9, atol=1e-12)
        assert k1 <= k0


# ---- between events: energy and work, forces, constraints ----------------------------------------
@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_energy_work_balance_forces_and_constraints_between_events(knee):
    # mu large: the sticking feet's energy balance (friction's work: test_friction.py)
    core = Core(knee, {"mu": 100.0})
    X, Xd = core.default_state()
    G0 = core.inverse_dynamics(X, Xd, np.zeros(9), "flat", "flat")[0]
    G = G0 + np.array([1.0, 0.0, 20.0, -20.0, 0.0, 1.0])
    sim = core.simulator(X, Xd, "flat", "flat", contact_auto=True, Gamma=G)
    step = 2e-4
    o = sim.outputs()
    E, th, n_ev = o["Ekin"] + o["Epot"], o["th"], 0
    worst, n_checked = 0.0, 0
    for _ in range(int(0.1 / step)):
        sim.step(step)
        o = sim.outputs()
        E1, th1 = o["Ekin"] + o["Epot"], o["th"]
        mode = sim.modes
        N = corner_normals(core, sim.X, mode, o["F"])
        for c in range(4):
            if active(mode, c):
                assert N[c] >= -1e-9, (sim.t, CORNERS[c], N[c])
        assert o["constraint_error"] <= 1e-9
        assert heights(core, sim.X).min() >= -1e-9
        if len(sim.events) == n_ev:
            W = float(np.dot(G, th1 - th))        # constant torques: the work is Gamma . (th1 - th0)
            err = abs((E1 - E) - W) / max(abs(W), 1e-3 * step)
            worst = max(worst, err)
            n_checked += 1
        n_ev = len(sim.events)
        E, th = E1, th1
    print(knee, "events", [(round(e["time"], 6), e["foot"], e["corner"], e["what"]) for e in sim.events],
          "worst relative energy/work mismatch", worst, "over", n_checked, "steps")
    assert sim.events, "the torques were chosen to make events"
    assert n_checked > 0.5 * (0.1 / step)
    assert worst <= 1e-8


# ---- lift-off and roll-over against root finding on the bilateral model ---------------------------
@pytest.mark.parametrize("knee", ["CK", "RK"])
@pytest.mark.parametrize("case", ["hip_unloads_a_foot", "ankles_push_the_cop_to_the_toe"])
def test_first_event_time_matches_bilateral_root(knee, case):
    core = Core(knee)
    X, Xd = core.default_state()
    G0 = core.inverse_dynamics(X, Xd, np.zeros(9), "flat", "flat")[0]
    dG = {"hip_unloads_a_foot": [0.0, 0.0, 20.0, -20.0, 0.0, 0.0],
          "ankles_push_the_cop_to_the_toe": [9.0, 0.0, 0.0, 0.0, 0.0, 9.0]}[case]
    G = G0 + np.array(dG)
    t_ref, c_ref = bilateral_first_event(core, X, Xd, G, ("flat", "flat"), 0.5)
    sim = core.simulator(X, Xd, "flat", "flat", contact_auto=True, Gamma=G)
    run(sim, 0.5, 1e-3, until_events=1)
    e = sim.events[0]
    print(knee, case, "event", e["foot"], e["corner"], e["what"], e["before"], "->", e["after"], "at", repr(e["time"]),
          "reference", CORNERS[c_ref], repr(t_ref), "difference", e["time"] - t_ref)
    assert (e["foot"], e["corner"]) == CORNERS[c_ref]
    assert e["what"] == "lift-off"
    assert abs(e["time"] - t_ref) <= 1e-9
    if case == "ankles_push_the_cop_to_the_toe":
        # roll-over: the heel leaves, the foot stands on its toe
        assert e["corner"] == "heel" and e["after"][("left", "right").index(e["foot"])] == "toe"


# ---- an independent hybrid reference --------------------------------------------------------------
@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_drop_heel_first_against_a_scipy_hybrid_reference(knee):
    """Heel-first drop (1 cm, feet tilted 0.05 rad): flight (analytic), heel strike (the core's
    bilateral impact map onto both heels, impulses checked >= 0 here), then DOP853 in (heel, heel)
    with event functions until the next event. Both event times agree with contact_auto to 1e-8 s."""
    core = Core(knee)
    g, h = core.params["g"], 0.01
    X, Xd = dropped(core, h, 0.05)
    t1 = math.sqrt(2 * h / g)
    X1 = X.copy()
    X1[8] -= 0.5 * g * t1 * t1
    Xd1 = np.zeros(9)
    Xd1[8] = -g * t1
    Xp, imp = core.impact(X1, Xd1, "heel", "heel")
    assert imp[1] > 0 and imp[4] > 0
    t2, c2 = bilateral_first_event(core, X1, Xp, np.zeros(6), ("heel", "heel"), 0.2)
    sim = core.simulator(X, Xd, "none", "none", contact_auto=True)
    run(sim, 0.3, 1e-3, until_events=3)
    times = sorted({e["time"] for e in sim.events})
    second = [e for e in sim.events if e["time"] == times[1]]
    print(knee, "events", times[:2], "reference", t1, t1 + t2, CORNERS[c2], "differences", times[0] - t1,
          times[1] - (t1 + t2))
    assert abs(times[0] - t1) <= 1e-8
    assert abs(times[1] - (t1 + t2)) <= 1e-8
    assert CORNERS[c2] in {(e["foot"], e["corner"]) for e in second}


# ---- ill-posed cases: the policy, and the guard -------------------------------------------------
@pytest.mark.parametrize("knee,h", [("CK", 0.05), ("RK", 0.01)])
def test_passive_heel_first_drop_policy_no_pull_no_penetration_no_energy_gain(knee, h):
    """With passive joints the foot whips toe-down after the heel strike: ill-posed for sticking contact
    (no set of non-negative sticking impulses), and the toes rock against each other (each impact lifting
    the other toe slowly). With Coulomb friction (the feet slide) and the Zeno rule (a corner an impact
    would leave slower than B7_ZENO_VELOCITY is held) the drop settles in tens of events (the sticking
    policy made 20 000 micro-impacts of the same 0.4 s), with no pulling corner, no corner more than a
    few nm below the ground, and no event that adds kinetic energy (1e-6 relative)."""
    core = Core(knee)
    X, Xd = dropped(core, h, 0.05)
    sim = core.simulator(X, Xd, "none", "none", contact_auto=True)
    for _ in range(400):
        sim.step(1e-3)
        o = sim.outputs()
        N = corner_normals(core, sim.X, sim.modes, o["F"])
        assert all(N[c] >= -1e-9 for c in range(4) if active(sim.modes, c)), (sim.t, sim.modes, N)
        assert heights(core, sim.X).min() >= -1e-8
    policies = [e["policy"] for e in sim.events]
    print(knee, h, len(sim.events), "events; policy codes used", sorted(set(policies)))
    assert len(sim.events) < 100
    assert 5 in policies                      # B7_POLICY_ZENO held a slowly leaving corner
    assert any(e["what"] == "slip" for e in sim.events)
    for e in sim.events:
        assert e["impulse"] >= 0
        assert e["Ekin_after"] <= e["Ekin_before"] * (1 + 1e-6) + 1e-9


def test_event_guard_names_the_limit_foot_corner_and_time():
    """A chattering stretch (the CK robot lying on its nearly sticking feet, mu = 100, after a passive
    drop) in one 0.1 s communication step exceeds B7_MAX_EVENTS_PER_CALL: the documented error, no hang."""
    core = Core("CK", {"mu": 100.0})
    X, Xd = dropped(core, 0.05, 0.05)
    sim = core.simulator(X, Xd, "none", "none", contact_auto=True)
    with pytest.raises(CoreError) as err:
        for _ in range(10):
            sim.step(0.1)
    msg = str(err.value)
    print(msg)
    assert re.search(r"contact event cascade at t = \S+: 1001 events in one communication step \(the (left|right) "
                     r"(heel|toe) (touched down|lifted off)", msg)
    assert "B7_MAX_EVENTS_PER_CALL = 1000" in msg and "shorter communication steps" in msg


def test_options_are_checked():
    core = Core("RK")
    X, Xd = core.default_state()
    with pytest.raises(ValueError, match="event_tolerance = 0"):
        core.simulator(X, Xd, "flat", "flat", contact_auto=True, event_tolerance=0.0)
    with pytest.raises(ValueError, match="solver_max_step = 4.94066e-324"):
        core.simulator(X, Xd, "flat", "flat", max_step=5e-324)
