"""fmi2GetDirectionalDerivative of the FMU (issue 8), both interfaces, through fmpy: against central
differences of the FMU's own fmi2GetDerivatives / outputs (relative 1e-6; in the torques, whose effect
is affine, to round-off) and against the core's exact derivatives (b7_outputs_dir through the ctypes
binding, 1e-12)."""
import numpy as np
import pytest

import fmu_support as S
from fmu_support import X_NAMES, XD_NAMES, XDD_NAMES
from me_support import ME

G_NAMES = [f"Gamma{i}" for i in range(1, 7)]
STATE_NAMES = X_NAMES + XD_NAMES
DER_NAMES = XD_NAMES + XDD_NAMES          # der(q) = dq, der(dq) = ddq
OUT_NAMES = (XDD_NAMES + ["FxL", "FzL", "MyL", "FxR", "FzR", "MyR", "xCoPL", "xCoPR", "xCoM", "zCoM", "dxCoM",
                          "dzCoM", "Ekin", "Epot", "th2", "dth5", "xHeelL", "zToeR", "xKneeL", "zKneeR",
                          "xAnkleR", "xCoMFootL", "zCoMShinR", "xCoMThighL", "zCoMTrunk"])
MODES = [("flat", "flat"), ("flat", "none"), ("heel", "toe"), ("none", "none"), ("none", "heel")]


def rel(got, ref):
    scale = np.max(np.abs(ref))
    return np.max(np.abs(np.asarray(got) - ref)) / (scale if scale > 0 else 1.0)


def jacobian(inst, unknowns, knowns):
    vr = inst.vr
    vu, vk = [vr[n] for n in unknowns], [vr[n] for n in knowns]
    return np.array([inst.fmu.getDirectionalDerivative(vu, [k], [1.0]) for k in vk]).T


def test_model_description_provides_directional_derivatives():
    md = S.model_description()
    assert md.modelExchange.providesDirectionalDerivative and md.coSimulation.providesDirectionalDerivative


@pytest.fixture(params=["CK", "RK"])
def knee(request):
    return request.param


def me_at(knee, mode, rng, perturb=True):
    core = S.core(knee)
    X = S.consistent_start(core, *mode)
    me = ME().start(start=S.start_dict(X), knee=knee, contact_left=mode[0], contact_right=mode[1])
    G = rng.uniform(-10, 10, 6)
    me.set(**dict(zip(G_NAMES, G)))
    x = me.x()
    x[9:] = rng.uniform(-1, 1, 9)
    if perturb:
        x[:9] += rng.uniform(-1e-3, 1e-3, 9)        # off the contacts: Baumgarte's position term acts
    me.set_x(0.0, x)
    return core, me, x, G


@pytest.mark.parametrize("mode", MODES)
def test_me_jacobian_against_differences(knee, mode):
    """d der(x) / d(x, Gamma) = central differences of fmi2GetDerivatives (Baumgarte-stabilised)."""
    rng = np.random.default_rng(hash(mode) % 1000 + len(knee))
    core, me, x, G = me_at(knee, mode, rng)
    try:
        J = jacobian(me, DER_NAMES, STATE_NAMES + G_NAMES)
        FD = np.zeros_like(J)
        for j in range(18):
            h = 1e-6 * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            FD[:, j] = (me.f(0.0, xp) - me.f(0.0, xm)) / (2 * h)
        me.set_x(0.0, x)
        for j in range(6):
            gp, gm = G.copy(), G.copy()
            gp[j] += 1.0
            gm[j] -= 1.0
            me.set(**dict(zip(G_NAMES, gp)))
            fp = me.dx()
            me.set(**dict(zip(G_NAMES, gm)))
            FD[:, 18 + j] = (fp - me.dx()) / 2
        me.set(**dict(zip(G_NAMES, G)))
        assert rel(J[:, :18], FD[:, :18]) <= 1e-6
        assert rel(J[:, 18:], FD[:, 18:]) <= 1e-10          # affine in the torques: no truncation error
        # der(q) = dq: the identity block, exactly
        assert np.array_equal(J[:9, :18], np.hstack([np.zeros((9, 9)), np.eye(9)])) and not J[:9, 18:].any()
        assert not me.errors()
    finally:
        me.free()


def anchors_of(core, X, mode):
    return tuple(core.contact_rows(f, k, X)[2][0] if k != "none" else 0.0 for f, k in zip(("left", "right"), mode))


@pytest.mark.parametrize("mode", MODES)
def test_me_outputs_against_the_core(knee, mode):
    """Along a random direction of all 24 knowns at once: every derivative and output equals the core's
    b7_outputs_dir with the FMU's Baumgarte gains (positions on the contacts, anchors where the feet are)."""
    rng = np.random.default_rng(7 + len(mode[0]) + 3 * len(mode[1]) + len(knee))
    core, me, x, G = me_at(knee, mode, rng, perturb=False)
    try:
        vr = me.vr
        dv = rng.normal(size=24)
        got = np.array(me.fmu.getDirectionalDerivative([vr[n] for n in OUT_NAMES + DER_NAMES],
                                                       [vr[n] for n in STATE_NAMES + G_NAMES], list(dv)))
        gains = (me.get("baumgarte_alpha"), me.get("baumgarte_beta"))
        X, Xd = x[:9], x[9:]
        d = core.outputs_dir(X, Xd, G, *mode, anchors_of(core, X, mode), dv[:9], dv[9:18], dv[18:], baumgarte=gains)
        k = core.kinematics_dir(X, Xd, dv[:9], dv[9:18])
        ref = dict(zip(XDD_NAMES, d["Xdd"]))
        ref.update(zip(["FxL", "FzL", "MyL", "FxR", "FzR", "MyR"], d["F"]))
        ref.update(xCoPL=d["xCoP"][0], xCoPR=d["xCoP"][1], xCoM=k["com"][0], zCoM=k["com"][1], dxCoM=k["vcom"][0],
                   dzCoM=k["vcom"][1], Ekin=k["Ekin"], Epot=k["Epot"], th2=k["th"][1], dth5=k["dth"][4],
                   xHeelL=k["heel"][0][0], zToeR=k["toe"][1][1], xKneeL=k["knee"][0][0], zKneeR=k["knee"][1][1],
                   xAnkleR=k["ankle"][1][0], xCoMFootL=k["com_foot"][0][0], zCoMShinR=k["com_shin"][1][1],
                   xCoMThighL=k["com_thigh"][0][0], zCoMTrunk=k["com_trunk"][1])
        ref.update(zip(XD_NAMES, dv[9:18]))
        want = np.array([ref[n] for n in OUT_NAMES + DER_NAMES[:9]] + list(d["Xdd"]))
        assert rel(got, want) <= 1e-12, [(n, g, w) for n, g, w in zip(OUT_NAMES + DER_NAMES, got, want)
                                         if abs(g - w) > 1e-12 * np.max(np.abs(want))]
    finally:
        me.free()


@pytest.mark.parametrize("mode", [("flat", "flat"), ("toe", "none")])
def test_cs_outputs_against_differences_and_the_core(knee, mode):
    """Co-Simulation (no stabilisation): outputs w.r.t. the torques = central differences of the outputs
    (affine: round-off), w.r.t. torques and states = the core's b7_outputs_dir."""
    rng = np.random.default_rng(3 + len(knee))
    core = S.core(knee)
    X = S.consistent_start(core, *mode)
    cs = S.Slave().start(start=S.start_dict(X), knee=knee, contact_left=mode[0], contact_right=mode[1])
    try:
        G = rng.uniform(-10, 10, 6)
        cs.set(**dict(zip(G_NAMES, G)))
        cs.step(1e-3)
        names = [n for n in OUT_NAMES if n not in ("xCoPL", "xCoPR")] + ["xCoPL", "xCoPR"]
        J = jacobian(cs, names, G_NAMES)
        FD = np.zeros_like(J)
        for j in range(6):
            for h, rows in ((1.0, slice(0, -2)), (1e-4, slice(-2, None))):   # xCoP is not affine: My/Fz
                gp, gm = G.copy(), G.copy()
                gp[j] += h
                gm[j] -= h
                cs.set(**dict(zip(G_NAMES, gp)))
                yp = cs.real(*names)
                cs.set(**dict(zip(G_NAMES, gm)))
                FD[rows, j] = ((yp - cs.real(*names)) / (2 * h))[rows]
        cs.set(**dict(zip(G_NAMES, G)))
        lin = slice(0, len(names) - 2)
        assert rel(J[lin], FD[lin]) <= 1e-10
        assert rel(J[-2:], FD[-2:]) <= 1e-6
        x = cs.state()
        dv = rng.normal(size=24)
        got = np.array(cs.fmu.getDirectionalDerivative([cs.vr[n] for n in XDD_NAMES + ["FzL", "xCoPL"]],
                                                       [cs.vr[n] for n in STATE_NAMES + G_NAMES], list(dv)))
        anchors = anchors_of(core, x[:9], mode)
        d = core.outputs_dir(x[:9], x[9:], G, *mode, anchors, dv[:9], dv[9:18], dv[18:])
        assert rel(got, np.concatenate([d["Xdd"], [d["F"][1], d["xCoP"][0]]])) <= 1e-12
        assert not cs.errors()
    finally:
        cs.free()


def test_bad_calls_are_named():
    from fmpy.fmi1 import FMICallException

    def call(unknown, known, start=True):
        me = ME()
        try:
            if start:
                me.start()
            out = me.fmu.getDirectionalDerivative([me.vr[unknown]], [me.vr[known]], [2.0])
            return out, me.errors()
        except FMICallException:
            return None, me.errors()
        finally:
            me.free()

    assert call("dq1", "dq1") == ([2.0], [])
    assert call("ddq1", "q1", start=False)[0] is None       # not initialised (refused by the state machine)
    for known, unknown, text in (("m0", "ddq1", "(m0): not a continuous state or an input"),
                                 ("FzL", "ddq1", "(FzL): not a continuous state or an input"),
                                 ("q1", "contact_ok_L", "(contact_ok_L): not a Real variable")):
        out, errors = call(unknown, known)
        assert out is None and any(text in m for m in errors), errors


@pytest.mark.parametrize("kind", ["one_leg", "toe", "double"])
def test_linearize_exact_against_finite_differences(knee, kind):
    """biped7.linearize through the FMU's exact directional derivatives (the default) against its
    central-difference version: A and C agree within the FD error (steps 1e-5 / 1e-4: ~3e-9 relative
    here), B (affine in the torques) to round-off, and so do the eigenvalues and the transfer matrices
    at a few frequencies."""
    import biped7
    from harness_util import mode, pose

    start, m = pose(kind, knee), mode(kind, knee)
    gamma, _ = biped7.equilibrium_torques(start, **m)
    ex = biped7.linearization(start, gamma, **m)
    fd = biped7.linearization(start, gamma, **m, method="fd")
    assert ex.probes < fd.probes
    for M, tol in (("A", 1e-7), ("B", 1e-12), ("C", 1e-7)):
        a, b = getattr(ex.sys, M), getattr(fd.sys, M)
        assert rel(a, b) <= tol, (M, rel(a, b))
    from scipy.optimize import linear_sum_assignment
    ea, eb = np.linalg.eigvals(ex.sys.A), np.linalg.eigvals(fd.sys.A)
    i, j = linear_sum_assignment(np.abs(ea[:, None] - eb[None, :]))      # pair them (conjugates)
    assert np.max(np.abs(ea[i] - eb[j])) <= 1e-7 * np.max(np.abs(eb))
    for w in (0.3, 3.0, 30.0):
        Ha, Hb = ex.sys(1j * w), fd.sys(1j * w)
        assert rel(Ha, Hb) <= 1e-7, (w, rel(Ha, Hb))
