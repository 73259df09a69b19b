"""Regression tests of the defects found by probing the FMU (issue 10): each reproduces the
original failure and checks it against an independent expectation (translation invariance, the
parameter or coordinate named, the FMI state machine)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import fmu_support as S


def started(start=None, params=None, **kw):
    s = S.Slave(logging=False)
    s.start(start, params=params, **kw)
    return s


def expect_error(s, call, *words):
    with pytest.raises(Exception):
        call()
    msg = s.errors()[-1]
    for w in words:
        assert w in msg, (w, msg)
    return msg


# ---- item 1: far from the origin ---------------------------------------------------------
def hold():
    """Torques that hold the default pose in double support (the harness's least squares)."""
    import biped7
    gamma, residual = biped7.equilibrium_torques({}, knee="RK", contact_left="flat", contact_right="flat")
    assert np.abs(residual).max() < 1e-9
    return gamma


def run(start, seconds, push=None, gamma=None):
    """Double support (or, with push = hip torque, on the left foot with the right one free), torques
    gamma held, 1 ms steps; returns the state and the worst constraint_error seen."""
    s = started(start)
    if gamma is not None:
        s.set(**{n: float(g) for n, g in zip(S.GAMMA, gamma)})
    if push is not None:
        s.set(contact_right="none")
        s.set(Gamma4=push)
    worst = 0.0
    for _ in range(int(round(seconds / 1e-3))):
        s.step(1e-3)
        worst = max(worst, s.get("constraint_error"))
    y = s.state()
    s.free()
    return y, worst


@pytest.mark.parametrize("xH", [300.0, 1000.0, 1e4])
def test_standing_far_from_the_origin_is_the_same_as_at_the_origin(xH):
    """The dynamics are invariant under a shift of xH: standing still (equilibrium torques) for 1 s
    at xH = 300 m, 1 km, 10 km stays where it started, as at xH = 0 (the projection used to fail
    there: its absolute 1e-13 tolerance was below the spacing of doubles at those coordinates)."""
    gamma = hold()
    y0, _ = run({}, 1.0, gamma=gamma)
    y, worst = run({"xH": xH}, 1.0, gamma=gamma)
    start = run({}, 0.0)[0]
    y[7] -= xH
    np.testing.assert_allclose(y0, start, rtol=0, atol=1e-9)
    np.testing.assert_allclose(y, start, rtol=0, atol=1e-9)
    assert worst <= 64 * np.spacing(xH)   # on the ground to the resolution of doubles there


def test_free_foot_push_far_from_the_origin():
    """Right foot lifted and swung by a hip torque: the same relative motion at xH = 1e4 m as at 0."""
    y0, _ = run({}, 0.5, push=2.0)
    y, worst = run({"xH": 1e4}, 0.5, push=2.0)
    y[7] -= 1e4
    assert np.abs(y0 - run({}, 0.0)[0]).max() > 0.1      # it did move
    np.testing.assert_allclose(y, y0, rtol=1e-9, atol=1e-9)
    assert worst <= 64 * np.spacing(1e4)


def test_legs_wound_by_a_thousand_turns():
    """Every angle (the flat feet's too) shifted by 2 pi 1000 is the same pose: same motion (angles
    modulo the turns) as the unwound pose. (A flat foot is held at the multiple of pi nearest its
    angle, issue 15: a wound foot is held where it is, not unwound through the body.)"""
    c = S.core()
    X, _ = c.default_state()
    turns = 2 * math.pi * 1000
    legs = (0, 1, 2, 3, 4, 5, 6)
    wound = {n: float(X[i] + (turns if i in legs else 0.0)) for i, n in enumerate(S.X_NAMES)}
    y0, _ = run({}, 0.3, push=2.0)
    y, worst = run(wound, 0.3, push=2.0)
    y[list(legs)] -= turns
    np.testing.assert_allclose(y, y0, rtol=0, atol=1e-8)
    assert worst <= 64 * np.spacing(turns)


def test_project_position_far_from_the_origin_core():
    """The core's projection itself converges at 1e4 m and moves nothing but what it must."""
    c = S.core()
    X, _ = c.default_state()
    X[7] = 1e4
    X[8] += 1e-4                             # 0.1 mm above the ground
    _, _, cl = c.contact_rows("left", "flat", X)
    _, _, cr = c.contact_rows("right", "flat", X)
    Y = c.project_position(X, "flat", "flat", (cl[0], cr[0]))
    for foot in ("left", "right"):
        _, _, cval = c.contact_rows(foot, "flat", Y)
        assert abs(cval[1] - c.params["hp"]) <= 1e-11 and abs(cval[2]) <= 1e-12


# ---- item 6: no output is ever non-finite with fmi2OK ------------------------------------
@pytest.mark.parametrize("name,value", [("xH", 1e308), ("zH", -1e300), ("q3", 1e20), ("dq1", 1e200), ("dxH", -1e10)])
@pytest.mark.parametrize("contacts", [("flat", "flat"), ("none", "none")])
def test_state_out_of_range_is_named_at_initialisation(name, value, contacts):
    s = S.Slave()
    s.fmu.setupExperiment()
    s.set(contact_left=contacts[0], contact_right=contacts[1])
    s.fmu.enterInitializationMode()
    s.set(**{name: value})
    expect_error(s, s.fmu.exitInitializationMode, "fmi2ExitInitializationMode", f"{name} = {value:g}",
                 "physical range")
    s.free()


# ---- item 7: parameters named, with physical bounds ---------------------------------------
@pytest.mark.parametrize("name,value,words,core_words", [
    ("hp", 1e308, ["hp = 1e+308", "above its maximum 1e+01"], ["parameter hp = 1e+308", "physical range"]),
    ("m3", 1e9, ["m3 = 1e+09", "above its maximum 1e+04"], ["parameter m3 = 1e+09", "[1e-06, 10000] kg"]),
    ("I2", 1e300, ["I2 = 1e+300", "above its maximum"], ["parameter I2 = 1e+300", "inertia"]),
    ("sx", -1e300, ["sx = -1e+300", "below its minimum -1e+01"], ["parameter sx = -1e+300"]),
    ("g", 1e6, ["g = 1e+06", "above its maximum"], ["parameter g = 1e+06"]),
    ("mu", 1e308, ["mu = 1e+308", "above its maximum"], ["parameter mu = 1e+308"]),
    ("l1", 1e-9, ["l1 = 1e-09", "below its minimum 1e-06"], ["parameter l1 = 1e-09", "physical range"]),
])
def test_parameter_out_of_its_physical_range_is_named(name, value, words, core_words):
    """The physical range is the variable's declared min/max (issue 15 item 7): the setter refuses the
    value naming it; the core (b7_params_check: restored states, the C API) names it with the range too."""
    s = S.Slave()
    msg = expect_error(s, lambda: s.set(**{name: value}), *words)
    assert "nan" not in msg and "positive definite" not in msg
    s.free()
    with pytest.raises(ValueError) as e:
        S.core("RK", {name: value})
    for w in core_words:
        assert w in str(e.value), (w, str(e.value))


def test_foot_without_inertia_names_the_parameters():
    """I0 = sx = sz = 0: the foot has no inertia about the ankle; the message names I0 (and sx, sz),
    not a singular D."""
    with pytest.raises(ValueError) as e:
        S.core("RK", {"I0": 0.0, "sx": 0.0, "sz": 0.0})
    msg = str(e.value)
    assert "parameter I0 = 0" in msg and "sx = 0" in msg and "sz = 0" in msg and "positive definite" not in msg
    S.core("RK", {"I0": 0.0})                # a point-mass foot away from the ankle is fine


# ---- item 3: outputs current after fmi2Terminate and in the error state ------------------
def outputs_from_core(s, left="flat", right="flat"):
    """FzL, ddq1 at the instance's state and inputs, by the core itself (ctypes, not the FMU)."""
    X, Xd = s.real(*S.X_NAMES), s.real(*S.XD_NAMES)
    Xdd, F, _ = S.core().forward_dynamics(X, Xd, s.real(*S.GAMMA), left, right)
    return {"Xdd": Xdd, "F": F}


def test_outputs_after_terminate_follow_the_last_inputs():
    s = started()
    for _ in range(10):
        s.step()
    s.set(Gamma1=7.0, Gamma3=-2.0)          # no output read in between: they are stale
    s.fmu.terminate()
    fd = outputs_from_core(s)
    got = s.real("FzL", "MyL", "ddq1")
    np.testing.assert_allclose(got, [fd["F"][1], fd["F"][2], fd["Xdd"][1]], rtol=1e-12, atol=1e-9)
    s.free()


def test_outputs_in_the_error_state_follow_the_kept_values():
    s = started()
    s.step()
    s.set(Gamma1=5.0)
    with pytest.raises(Exception):
        s.set(Gamma2=math.nan)              # refused, value kept, instance in the error state
    assert s.get("Gamma2") == 0.0
    fd = outputs_from_core(s)
    np.testing.assert_allclose(s.real("FzL", "ddq1"), [fd["F"][1], fd["Xdd"][1]], rtol=1e-12, atol=1e-9)
    s.free()


def test_outputs_refused_in_the_error_state_before_initialisation():
    s = S.Slave()
    with pytest.raises(Exception):
        s.fmu.setReal([999999], [1.0])      # unknown value reference: error state from instantiated
    with pytest.raises(Exception):
        s.get("FzL")
    assert "not available" in s.errors()[-1] and "fmi2Reset" in s.errors()[-1]
    assert s.get("m0") == 0.8               # parameters are values, readable
    s.free()


# ---- item 4: a start far off the contacts ---------------------------------------------------
# (q0 = 1.2 rad: a flat foot is held at the multiple of pi nearest its angle, here 0; a foot wound by
# 2 pi is held at 2 pi, test_legs_wound_by_a_thousand_turns)
@pytest.mark.parametrize("start,coordinate", [({"zH": 10.0}, None), ({"q0": 1.2}, "q0"), ({"zH": 0.2}, None)])
def test_start_far_off_the_contacts_is_an_error_naming_the_coordinate(start, coordinate):
    s = S.Slave()
    s.fmu.setupExperiment()
    s.fmu.enterInitializationMode()
    s.set(**start)
    with pytest.raises(Exception):
        s.fmu.exitInitializationMode()
    msg = s.errors()[-1]
    assert "far off the contacts" in msg and "0.5" in msg, msg
    named = coordinate or msg.split("would change ")[1].split(" ")[0]
    assert named in S.X_NAMES and (coordinate is None or named == coordinate), msg
    s.free()


def test_start_near_the_contacts_is_still_projected_with_a_warning():
    s = S.Slave()
    s.start({"zH": S.core().default_state()[0][8] + 0.05})
    assert any("projected" in w for w in s.warnings())
    assert s.get("constraint_error") <= 1e-12
    s.free()


# ---- item 8: a restored state is validated and its derived constants rebuilt --------------
HEADER = 32


def fnv1a(data: bytes) -> int:
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def with_checksum(body: bytes) -> bytes:
    return body[:-8] + fnv1a(body[:-8]).to_bytes(8, "little")


def genuine(g=9.8123456789):
    """A blob after 20 steps on the left foot, with g set to a value whose bytes are unique."""
    s = started(params={"g": g}, contact_right="none")
    for _ in range(20):
        s.step()
    st = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(st)
    s.fmu.freeFMUstate(st)
    s.free()
    return blob


def offsets_of(blob: bytes, value: float) -> list:
    pat = np.float64(value).tobytes()
    out, i = [], blob.find(pat)
    while i >= 0:
        out.append(i)
        i = blob.find(pat, i + 1)
    return out


def restore(blob):
    s = S.Slave()
    state = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(state)
    s.fmu.freeFMUstate(state)
    return s


def refused(blob, *words):
    s = S.Slave()
    with pytest.raises(Exception):
        s.fmu.deSerializeFMUstate(blob)
    msg = s.errors()[-1]
    for w in words:
        assert w in msg, (w, msg)
    s.free()


def test_crafted_blobs_with_a_valid_checksum_are_refused():
    blob = genuine()
    g_at = offsets_of(blob, 9.8123456789)
    assert len(g_at) == 2                    # the parameter p.g and the model's copy m.p.g
    bad = bytearray(blob)
    bad[g_at[0]:g_at[0] + 8] = np.float64(math.nan).tobytes()
    refused(with_checksum(bytes(bad)), "g = nan", "not a finite number")
    bad = bytearray(blob)
    bad[g_at[0]:g_at[0] + 8] = np.float64(1e6).tobytes()
    refused(with_checksum(bytes(bad)), "g = 1e+06", "above its maximum")
    bad = bytearray(blob)
    bad[HEADER + 4:HEADER + 8] = (100).to_bytes(4, "little", signed=True)     # contact_left
    refused(with_checksum(bytes(bad)), "contact_left = 100")
    bad = bytearray(blob)
    bad[HEADER + 0:HEADER + 4] = (7).to_bytes(4, "little", signed=True)       # knee
    refused(with_checksum(bytes(bad)), "knee = 7")


def falling_blob():
    """contact_auto on, both feet free, 20 ms into a 5 cm drop (no touchdown yet): the blob and the
    four corner heights, which the integrator keeps as its event indicators for the next step."""
    core = S.core("CK")
    X, _ = core.default_state()
    X[0] = X[5] = 0.05
    z, _ = core.corners(X)
    s = started(start={"zH": X[8] + 0.05 - z.min(), "q0": 0.05, "q5": 0.05}, params={"contact_auto": True},
                knee="CK", contact_left="none", contact_right="none")
    for _ in range(20):
        s.step()
    heights = s.real("zHeelL", "zToeL", "zHeelR", "zToeR")
    st = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(st)
    s.fmu.freeFMUstate(st)
    s.free()
    return blob, heights


def indicator_offset(blob, heights):
    """Offset of the integrator's four stored indicators: four consecutive doubles equal to the corner
    heights (to the projection's round-off)."""
    v = np.frombuffer(blob[HEADER:len(blob) - 8 - (len(blob) - 8 - HEADER) % 8], dtype="<f8")
    hits = [i for i in range(len(v) - 3) if np.all(np.abs(v[i:i + 4] - heights) < 1e-9)]
    assert len(hits) == 1, hits
    return HEADER + 8 * hits[0]


def test_crafted_event_indicators_are_refused():
    """A free corner's stored indicator sets where the next step detects its touchdown (a value far
    below its height would let it sink that far first): a blob whose indicators are not the corners'
    heights, or not finite, or whose flag is not 0/1, is refused naming the corner; the genuine blob
    restores."""
    blob, heights = falling_blob()
    at = indicator_offset(blob, heights)
    restore(blob).free()
    bad = bytearray(blob)
    bad[at:at + 8] = np.float64(-0.5).tobytes()
    refused(with_checksum(bytes(bad)), "event indicator of the free left heel = -0.5 m", "not its height")
    bad = bytearray(blob)
    bad[at + 24:at + 32] = np.float64(math.inf).tobytes()
    refused(with_checksum(bytes(bad)), "event indicator of the right toe = inf", "not a finite number")
    bad = bytearray(blob)
    bad[at + 32:at + 36] = (7).to_bytes(4, "little", signed=True)            # ind_valid
    refused(with_checksum(bytes(bad)), "ind_valid = 7")


def test_state_off_its_contacts_is_refused():
    blob = genuine()
    s = restore(blob)
    zH = s.get("zH")
    s.free()
    at = offsets_of(blob, zH)
    bad = bytearray(blob)
    bad[at[0]:at[0] + 8] = np.float64(zH + 0.01).tobytes()
    refused(with_checksum(bytes(bad)), "violate the contacts")


def test_model_constants_are_rebuilt_from_the_parameters():
    """The model's copy of g (and so its constants) tampered: the state restores with the constants of
    its parameters, and runs bit-identically to the genuine state."""
    blob = genuine()
    at = offsets_of(blob, 9.8123456789)
    bad = bytearray(blob)
    bad[at[1]:at[1] + 8] = np.float64(-50.0).tobytes()
    runs = []
    for b in (blob, with_checksum(bytes(bad))):
        s = restore(b)
        s.t = s.get("time")
        for _ in range(20):
            s.step()
        runs.append(np.concatenate([s.state(), s.real("FzL", "Ekin")]))
        s.free()
    np.testing.assert_array_equal(runs[0], runs[1])


# ---- the fast paths of the core stay exact -------------------------------------------------
@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_flight_ldl_path_agrees_with_a_dense_solve(knee):
    """Flight forward dynamics (LDL^T of the arrowhead D, inline sin/cos kernels within pi/4, libm
    beyond) against numpy's dense solve of D X'' = B Gamma - H - Q from the core's own D, H, Q, over
    angles on both sides of pi/4: agreement to the conditioning of D."""
    c = S.core(knee)
    rng = np.random.default_rng(5)
    B = c.input_matrix()
    worst = 0.0
    for k in range(400):
        span = 0.7 if k % 2 else 3.0                   # all within pi/4, or mostly beyond
        X = np.concatenate([rng.uniform(-span, span, 7), rng.uniform(-1, 1, 2)])
        Xd, G = rng.uniform(-5, 5, 9), rng.uniform(-20, 20, 6)
        D, H, Q = c.dynamics_terms(X, Xd)
        ref = np.linalg.solve(D, B @ G - H - Q)
        got = c.forward_dynamics(X, Xd, G)[0]
        worst = max(worst, np.abs(got - ref).max() / np.abs(ref).max() / np.linalg.cond(D))
    assert worst < 1e-15


def test_inline_sin_cos_match_numpy():
    """The kinematics use the inline kernels within pi/4: foot corners (a sin/cos of q0 times the sole
    offsets) match numpy's trigonometry to 1e-15 m at angles just inside and outside pi/4."""
    c = S.core("CK")
    X, _ = c.default_state()
    p = c.params
    for q0 in (0.3, math.pi / 4 - 1e-12, math.pi / 4 + 1e-12, -0.78, 1.2):
        X[0] = q0
        _, _, ankle = c.contact_rows("left", "flat", X)
        _, _, heel = c.contact_rows("left", "heel", X)
        want = ankle[:2] + np.array([-p["lp"] * math.cos(q0) + p["hp"] * math.sin(q0),
                                     -p["lp"] * math.sin(q0) - p["hp"] * math.cos(q0)])
        np.testing.assert_allclose(heel, want, rtol=0, atol=1e-15)
