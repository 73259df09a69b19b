"""The computed-torque walking controller along a gait (:class:`GaitController`)."""
from __future__ import annotations

import numpy as np

from .. import core as _core
from .common import _P, relabel
from .dynamics import _Fast

_KINDS = {0: "none", 1: "flat", 2: "heel", 3: "toe"}


class GaitController:
    """Feedforward plus computed-torque feedback along a gait, for ``simulate(torques=...)``.

    The stance foot is the one the gait's current step stands on; the step starts (phase s = 0) at
    the touchdown of the other foot, read from the FMU outputs (``mode_left``, ``mode_right``: the
    swing foot touching the ground in any mode after 30 % of a step; the time is the FMU's
    ``last_event_time``, located inside the communication step). With the right foot as stance the
    measured state is relabelled (legs swapped) and the torques mapped back (Gamma1..6 reversed).
    The law, in the six independent coordinates p = q1..q6 of the flat stance:

        p''_ref = p''_d(s) + kp (p_d(s) - p) + kd (p'_d(s) - p')
        Gamma   = inverse dynamics of the controller's model (flat stance) for p''_ref

    which is the feedforward Gamma_d(s) exactly when the robot is on the reference. The phase runs
    on time, s = (t - t_step) / T; past s = 1 (a late touchdown) the Bezier polynomials are
    extrapolated up to ``s_max``.

    Parameters
    ----------
    gait : Gait
    kp, kd : float
        Feedback gains (1/s^2, 1/s) on every coordinate.
    params : dict, optional
        The controller's model parameters (default: the gait's); differ from the FMU's to test
        robustness against model error.
    """

    def __init__(self, gait, kp=900.0, kd=60.0, params=None, s_max=1.3, hold=0.0):
        self.gait, self.kp, self.kd, self.s_max = gait, float(kp), float(kd), float(s_max)
        self.hold = float(hold)
        cparams = dict(gait.params, **(params or {}))
        self.core = _core.Core(gait.knee, {k: v for k, v in cparams.items() if k in _core.PARAM_NAMES})
        self.fast = _Fast(self.core)
        self.T = gait.period
        self.alpha = gait.alpha
        self.reset()

    def reset(self, stance="left", t_step=0.0, t_offset=0.0):
        self.stance, self.t_step, self.t_offset = stance, t_step, t_offset
        self.touchdowns = []          # (time, foot) of each step change

    def reference(self, s):
        """p, p', p'' of the design at phase s (rad, rad/s, rad/s^2): :meth:`Gait.reference`."""
        return self.gait.reference(s)

    def __call__(self, t, y):
        t = t + self.t_offset
        ml, mr = int(y.get("mode_left", 1)), int(y.get("mode_right", 0))
        swing_down = mr if self.stance == "left" else ml
        if swing_down != 0 and t - self.t_step > 0.3 * self.T:
            self.stance = "right" if self.stance == "left" else "left"
            self.t_step = float(y.get("last_event_time", t - self.t_offset)) + self.t_offset
            self.touchdowns.append((self.t_step, self.stance))
        X = np.array([y[n] for n in _core.X_NAMES])
        Xd = np.array([y["d" + n] for n in _core.X_NAMES])
        if self.stance == "right":
            X, Xd = relabel(X), relabel(Xd)
        kinds = (ml, mr) if self.stance == "left" else (mr, ml)       # (stance, swing) modes
        G = self.step_torque(t - self.t_step, X, Xd, kinds)
        return G[::-1].copy() if self.stance == "right" else G

    def step_torque(self, tau, X, Xd, kinds):
        """The law at time tau (s) since the step began, for the state X, X' (9 each) in the frame
        of the stance foot (stance = left; relabelled by the caller otherwise) and the FMU's modes
        kinds = (stance mode, swing mode) (0 none, 1 flat, 2 heel, 3 toe): the torques Gamma1..6
        (N.m) in that frame."""
        # the torques are held over [t, t + hold): aim at the middle of that interval, where the
        # state is predicted to first order (a zero-order hold lags by hold/2 otherwise)
        h2 = 0.5 * self.hold
        s = min((tau + h2) / self.T, self.s_max)
        pd, dpd, ddpd = self.reference(s)
        X, Xd = np.array(X, dtype=float), np.array(Xd, dtype=float)
        if h2:
            X[_P] += h2 * Xd[_P]
            Xd[_P] += h2 * (ddpd + self.kp * (pd - X[_P]) + self.kd * (dpd - Xd[_P]))
        a = ddpd + self.kp * (pd - X[_P]) + self.kd * (dpd - Xd[_P])
        Xdd = np.zeros(9)
        Xdd[_P] = a
        landing = tau < 0.2 * self.T
        if kinds == (1, 0) or (kinds[1] == 0 and not landing):
            # flat stance (the designed mode; also a stance foot that has rolled onto its heel or toe
            # mid-step, which the flat-foot torques put back down): 6 DOF, 6 torques, square solve
            X[0], Xd[0] = 0.0, 0.0
            A, drift, _ = self.fast.rows(0, "flat", X[None], Xd[None])
            Xdd[7] = -A[0, 0] @ Xdd - drift[0, 0]
            Xdd[8] = -A[0, 1] @ Xdd - drift[0, 1]
            G = self.fast.inverse_dynamics(X[None], Xd[None], Xdd[None], A)[0][0]
        else:
            # a landing foot still on its heel or toe, or both feet down: the same
            # accelerations plus the stance foot driven flat, torques by the core's least-squares
            # inverse dynamics in the actual modes (hip accelerations from the stance contact rows)
            Xdd[0] = -self.kp * X[0] - self.kd * Xd[0]
            kind = _KINDS[kinds[0]] if kinds[0] else "flat"
            A, drift, _ = self.core.contact_rows("left", kind, X, Xd)
            Xdd[7] = -A[0, :7] @ Xdd[:7] - drift[0]
            Xdd[8] = -A[1, :7] @ Xdd[:7] - drift[1]
            try:
                G = self.core.inverse_dynamics(X, Xd, Xdd, _KINDS[kinds[0]], _KINDS[kinds[1]])[0]
            except _core.CoreError:
                G = self.core.inverse_dynamics(X, Xd, Xdd, "none", "none")[0]
            if kinds[0] in (2, 3) and landing:
                G = G.copy()
                G[0] = 0.0        # a foot landing on its heel or toe rolls flat passively
        return G
