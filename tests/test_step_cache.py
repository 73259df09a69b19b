"""The integrator's cache of the forward dynamics (b7_sim.fd: the last DOPRI5 stage of a step whose end
state no projection moved is the first stage of the next step, and the outputs' dynamics) and the
FMU's lazy outputs (fmi2DoStep evaluates only the dynamics at the new point; kinematics, centres of
pressure, contact validity are computed when read). Both are pure savings: every number must be the
one a fresh evaluation gives, bit for bit, and no cache may outlive a change of what it depends on."""
from __future__ import annotations

import numpy as np
import pytest

import fmu_support as S
from test_hardening import restore, with_checksum

FLIGHT_X = np.array([0.05, 0.3, -0.2, 0.25, -0.1, -0.05, 0.1, 0.0, 1.2])
FLIGHT_XD = np.array([0.5, -0.4, 0.3, 0.6, -0.2, 0.1, -0.3, 0.2, 0.1])
G0 = np.array([1.0, -2.0, 0.5, 1.5, -1.0, 0.3])


def flight_sim(knee="CK", G=G0):
    return S.core(knee).simulator(FLIGHT_X, FLIGHT_XD, "none", "none", Gamma=G)


def cold_step(sim, h):
    """A step with the cache cleared first: the first stage is evaluated."""
    sim._s.fd_valid = 0
    sim.step(h)


@pytest.mark.parametrize("knee", ["CK", "RK"])
def test_cached_first_stage_is_bit_identical_and_saves_one_evaluation(knee):
    """In flight the FMU's steps run on the previous step's last stage: the same trajectory as with
    every first stage evaluated afresh, bit for bit, with one forward dynamics less per call."""
    warm, cold = flight_sim(knee), flight_sim(knee)
    for _ in range(50):
        warm.step(1e-3)
        cold_step(cold, 1e-3)
    np.testing.assert_array_equal(warm.X, cold.X)
    np.testing.assert_array_equal(warm.Xd, cold.Xd)
    # DOPRI5 with first-same-as-last: 6 new evaluations per accepted or rejected step, plus the one
    # first stage of a call that has no cache (only the first call here; every call of the cold run)
    n_warm = warm._s.n_eval
    attempts = warm._s.n_steps + warm._s.n_rejected
    assert n_warm == 6 * attempts + 1, (n_warm, attempts)
    assert cold._s.n_eval == n_warm + 49


@pytest.mark.parametrize("left, right", [("flat", "none"), ("flat", "flat"), ("heel", "toe")])
def test_on_the_feet_each_call_starts_from_the_last_ones_end(left, right):
    """On the contacts the projection moves the end state, so the call evaluates the dynamics there
    (the next call's first stage): the same trajectory as cold calls, bit for bit, and one evaluation
    less per call than them."""
    c = S.core("RK")
    X, Xd = S.consistent_start(c, left, right), np.zeros(9)
    G = c.inverse_dynamics(X, np.zeros(9), np.zeros(9), left, right)[0] + np.array([0.5, -0.3, 0.2, 0.1, -0.2, 0.4])
    warm = c.simulator(X, Xd, left, right, Gamma=G)
    cold = c.simulator(X, Xd, left, right, Gamma=G)
    for _ in range(40):
        warm.step(1e-3)
        cold_step(cold, 1e-3)
    np.testing.assert_array_equal(warm.X, cold.X)
    np.testing.assert_array_equal(warm.Xd, cold.Xd)
    assert cold._s.n_eval == warm._s.n_eval + 39
    # per internal step: 6 stages, and its first stage unless the previous end state stood unmoved
    attempts = warm._s.n_steps + warm._s.n_rejected
    assert 6 * attempts + 1 <= warm._s.n_eval <= 7 * attempts + 1


def test_cache_is_keyed_on_the_torques():
    """Torques changed before every step (closed loop): the first stage must be that of the new torques;
    bit-identical to a run whose cache is cleared before each step."""
    rng = np.random.default_rng(3)
    G = rng.uniform(-3, 3, (40, 6))
    warm, cold = flight_sim(), flight_sim()
    for g in G:
        warm.set_torques(g)
        cold.set_torques(g)
        warm.step(1e-3)
        cold_step(cold, 1e-3)
    np.testing.assert_array_equal(warm.X, cold.X)
    np.testing.assert_array_equal(warm.Xd, cold.Xd)


def test_cache_is_keyed_on_the_state_and_mode():
    """A cache whose key no longer matches is ignored: after the state is moved by hand (as a
    restored or re-initialised state would be) or the mode switched, the step equals a cold one."""
    warm, cold = flight_sim(), flight_sim()
    warm.step(1e-3)
    cold.step(1e-3)
    for sim in (warm, cold):
        sim._s.Xd[3] += 0.25                 # the key's Xd no longer matches
    warm.step(1e-3)
    cold_step(cold, 1e-3)
    np.testing.assert_array_equal(warm.Xd, cold.Xd)
    # a stale cache with a tampered result but the old key: moving X invalidates it
    warm._s.fd.Xdd[0] += 1e3
    warm._s.X[7] += 1e-3
    cold._s.X[7] += 1e-3
    warm.step(1e-3)
    cold_step(cold, 1e-3)
    np.testing.assert_array_equal(warm.Xd, cold.Xd)


def test_outputs_after_a_step_equal_a_fresh_evaluation():
    """The FMU's lazy outputs (computed when read) against the core's outputs at the FMU's state, and
    the accelerations against a direct forward dynamics call: equal to the last bit."""
    c = S.core("CK")
    s = S.Slave(logging=False)
    s.start(S.start_dict(FLIGHT_X, FLIGHT_XD), knee="CK", contact_left="none", contact_right="none")
    s.set(**{f"Gamma{i + 1}": g for i, g in enumerate(G0)})
    for _ in range(30):
        s.step()
    X = s.real(*S.X_NAMES)
    Xd = s.real(*S.XD_NAMES)
    Xdd = c.forward_dynamics(X, Xd, G0)[0]
    np.testing.assert_array_equal(s.real(*(f"dd{n}" for n in S.X_NAMES)), Xdd)
    k = c.kinematics(X, Xd)
    np.testing.assert_array_equal(s.real("Ekin", "Epot"), [k["Ekin"], k["Epot"]])
    s.free()


def test_a_restored_state_never_trusts_its_dynamics_cache():
    """A serialised state whose cached accelerations were tampered with (checksum recomputed) restores
    to the same run as the genuine state: the cache is cleared on restore, never taken from the blob."""
    s = S.Slave(logging=False)
    s.start(S.start_dict(FLIGHT_X, FLIGHT_XD), knee="CK", contact_left="none", contact_right="none")
    s.set(**{f"Gamma{i + 1}": g for i, g in enumerate(G0)})
    for _ in range(10):
        s.step()
    ddq = s.real(*(f"dd{n}" for n in S.X_NAMES))   # the cached values (and now the outputs' copy)
    st = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(st)
    s.fmu.freeFMUstate(st)
    s.free()
    pattern = ddq.tobytes()
    at = []
    i = blob.find(pattern)
    while i >= 0:
        at.append(i)
        i = blob.find(pattern, i + 1)
    assert len(at) == 2, at                   # b7_sim.fd.Xdd and the outputs' fd.Xdd
    bad = bytearray(blob)
    for a in at:
        bad[a:a + 8] = np.float64(ddq[0] + 1e3).tobytes()
    runs = []
    for b in (blob, with_checksum(bytes(bad))):
        r = restore(b)
        r.t = r.get("time")
        first = r.real("ddq0")[0]
        for _ in range(10):
            r.step()
        runs.append(np.concatenate([[first], r.state()]))
        r.free()
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0][0] == ddq[0]
