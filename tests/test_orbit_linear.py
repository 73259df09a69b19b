"""biped7.linearize_trajectory: the model linearised at moving states (issue 17 item 2), checked
against central differences of the FMU's own accelerations at states it has projected itself."""
import numpy as np
import pytest

import biped7
from biped7.fmu import X_NAMES, XD_NAMES, XDD_NAMES
from biped7.linear import _Prober

from orbit_support import ci_gait  # noqa: F401  (session fixture)


def _fd_matrix(gait, X, Xd, Gam, mode, L, h=1e-6):
    """A from central differences: perturb along the tangent directions of L, let the FMU project,
    read back the realised minimal state z = (X_ind, X'_ind) and its rate (X'_ind, X''_ind) and
    regress dz' on dz (so the FD does not rely on L's own N, M being right: only on the perturbation
    staying on the contacts, which the FMU enforces)."""
    pr = _Prober(None, gait.knee, *mode, gait.params)
    ind = L.independent
    k = len(ind)

    def at(Xs, Xds, G):
        st = dict(zip(X_NAMES, Xs))
        st.update(zip(XD_NAMES, Xds))
        y = pr.run(st, G)
        xr, vr, ar = (np.array([y[n] for n in names]) for names in (X_NAMES, XD_NAMES, XDD_NAMES))
        return np.concatenate([xr[ind], vr[ind]]), np.concatenate([vr[ind], ar[ind]])
    dZ, dZd = np.zeros((2 * k, 2 * k)), np.zeros((2 * k, 2 * k))
    for j in range(2 * k):
        res = []
        for sgn in (1, -1):
            if j < k:
                res.append(at(X + sgn * h * L.N[0][:, j], Xd + sgn * h * L.M[0][:, j], Gam))
            else:
                res.append(at(X, Xd + sgn * h * L.N[0][:, j - k], Gam))
        dZ[:, j], dZd[:, j] = res[0][0] - res[1][0], res[0][1] - res[1][1]
    A = dZd @ np.linalg.inv(dZ)
    dB = np.zeros((2 * k, 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = 1.0
        dB[:, i] = (at(X, Xd, Gam + e)[1] - at(X, Xd, Gam - e)[1]) / 2
    return A, dB


@pytest.mark.parametrize("mode,k", [(("flat", "none"), 6), (("heel", "none"), 7)])
def test_linearization_at_moving_states_matches_finite_differences(ci_gait, mode, k):
    g = ci_gait
    _, X, Xd, _, Gam, _ = g.sample(s=[0.35])
    assert np.abs(Xd[0]).max() > 0.5           # moving: linearize() would refuse this point
    L = biped7.linearize_trajectory(X[0], Xd[0], Gam[0], knee=g.knee, contact_left=mode[0],
                                    contact_right=mode[1], params=g.params)
    assert L.A.shape == (1, 2 * k, 2 * k) and len(L.coordinates) == k
    if mode[0] == "flat":
        assert L.coordinates == ["q1", "q2", "q3", "q4", "q5", "q6"]
    A_fd, B_fd = _fd_matrix(g, X[0], Xd[0], Gam[0], mode, L)
    scale = np.abs(L.A[0]).max()
    assert np.abs(A_fd - L.A[0]).max() < 1e-7 * scale
    # the velocity-dependent part is not zero at a moving state (Coriolis terms), so this is not
    # the at-rest linearisation
    assert np.abs(L.A[0, k:, :k] - A_fd[k:, :k]).max() < 1e-7 * scale
    # torques enter linearly: central differences of 1 N.m are exact up to round-off
    assert np.abs(B_fd - L.B[0]).max() < 1e-8 * np.abs(L.B[0]).max()


def test_linearization_along_a_trajectory_at_rest_equals_linearize(ci_gait):
    """At a pose at rest both functions linearise the same system (same coordinates)."""
    from biped7 import poses
    st = poses.one_leg_stance("CK")
    gam, _ = biped7.equilibrium_torques(st, knee="CK", contact_left="flat", contact_right="none")
    lin = biped7.linearization(st, gam, knee="CK", contact_left="flat", contact_right="none",
                               basis=["q1", "q2", "q3", "q4", "q5", "q6"])
    L = biped7.linearize_trajectory(lin.X0, np.zeros(9), gam, knee="CK", contact_left="flat",
                                    contact_right="none", coordinates=["q1", "q2", "q3", "q4", "q5", "q6"])
    assert np.allclose(L.A[0], lin.sys.A, rtol=0, atol=1e-9 * np.abs(lin.sys.A).max())
    assert np.allclose(L.B[0], lin.sys.B, rtol=0, atol=1e-9 * np.abs(lin.sys.B).max())


def test_linearize_trajectory_bad_input():
    with pytest.raises(ValueError, match="Xd must have shape"):
        biped7.linearize_trajectory(np.zeros(9), np.zeros(8), np.zeros(6), knee="CK", contact_left="flat",
                                    contact_right="none")
    with pytest.raises(ValueError, match="Gamma contains NaN"):
        biped7.linearize_trajectory(np.zeros(9), np.zeros(9), [np.nan] * 6, knee="CK", contact_left="flat",
                                    contact_right="none")
