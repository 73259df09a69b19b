"""Minimum-torque periodic walking gaits (issue 9) and walking them on the FMU.

The gait (as in Hobon, Lakbakbi Elyaaqoubi, Abba, "Gait Optimization of a Rolling Knee Biped at Low
Walking Speeds", 2013): a single support phase of duration T on the flat left foot, anchored with its
ankle at (0, hp); the right (swing) foot leaves the ground behind at x = -d and lands flat at x = d
(d = speed * T, the step length); a plastic impact with unilateral impulses; the legs swap roles
(q0 <-> q5, q1 <-> q4, q2 <-> q3) and the hip moves back by d, which gives the start state again.

**Independent coordinates.** With the stance foot flat and anchored, q0 = 0 and (xH, zH) follow from
the stance leg (``contact_rows`` of the left flat foot: hip = ankle - leg), so the six angles
p = (q1, q2, q3, q4, q5, q6) (stance shin and thigh, swing thigh, shin and foot, trunk) are a set of
independent coordinates; they are also in one-to-one correspondence with the six actuator angles
th1..th6. Each is a Bezier polynomial of degree M (parameter ``degree``, >= 4) in the phase
s = t / T. Unknowns: the Bezier coefficients a_1..a_M of each coordinate (a_0 is the relabelled a_M,
so the start *position* is periodic by construction; q5's last coefficient is 0: the swing foot lands
flat) and T.

**Torques** by inverse dynamics of the constrained model (``Core.inverse_dynamics`` with
left='flat', right='none': 6 DOF, 6 torques, unique).

**Cost** C = (1/d) * integral Gamma^T Gamma dt (N^2.m^2.s/m), Gauss-Legendre quadrature in s.
Reported as well: the mechanical cost of transport integral sum |Gamma_i dth_i| dt / (M g d) and the
peak |Gamma_i| per joint.

**Impact.** At touchdown the consistent contact set is chosen by :func:`consistent_impact` (the rule
of the FMU's contact_auto): the candidates are "landing foot flat, rear foot released" and "both
feet flat"; the chosen one has every corner impulse >= 0 (a flat foot's impulse split on heel and
toe) and every released corner moving up after the impact. The optimiser imposes that the first
candidate is consistent (the rear foot lifts off at impact).

**Constraints** (``DEFAULT_LIMITS``, each checked on the constraint grid and, after the solve, on a
fine grid where the worst points are added to the grid and the problem solved again):

============================  ==================================================================
``normal_force``              stance Fz >= min_normal_force * M g (N)
``friction``                  |Fx| <= mu Fz (N)
``cop``                       centre of pressure inside the sole, cop_margin (5 mm) from heel/toe (m)
``clearance``                 swing heel and toe z >= clearance * (4 s (1 - s))^2: 1 cm at mid-step,
                              0 at lift-off and touchdown, flat there (m)
``knee_hyperextension``       knee flexion q2 - q1 (left), q3 - q4 (right) >= knee_flexion_min (rad)
``knee_flexion_max``          knee flexion <= knee_flexion_max (rad)
``joint_speed``               |dth_i| <= joint_speed (rad/s)
``torque``                    |Gamma_i| <= torque (N.m)
``landing_velocity``          swing heel and toe move down at touchdown, by >= landing_speed (m/s)
``impact_impulse``            heel and toe impulses of the landing foot >= 0 (N.s)
``landing_order``             the right heel alone, and the toe alone, would land with a normal
                              impulse >= landing_impulse (N.s): the flat landing stays consistent
                              whichever corner touches first (in closed loop they never touch at
                              exactly the same instant)
``landing_scuff``             swing heel and toe move horizontally by <= landing_vx at touchdown (m/s)
``liftoff_velocity``          rear heel and toe move up after the impact, by >= liftoff_speed (m/s)
``periodicity``               1e-8 - largest periodicity / landing-position error (rad/s, m)
============================  ==================================================================

:func:`optimize` returns a :class:`Gait` whose ``margins`` holds the smallest slack of each (>= 0 when
met); a request that cannot be met raises :class:`GaitInfeasible` naming the violated constraint and
what to relax. Solver (default ``method='ipopt'``, :mod:`.transcription`): the coordinates as B-splines
on a mesh of the phase, IPOPT with exact first derivatives from the C core; the Bezier family above
with SLSQP (finite differences) is ``method='slsqp-bezier'``, the paper's simplex (Nelder-Mead) with
penalty functions ``method='nelder-mead'``. :func:`library`: the gaits of many speeds by continuation (:func:`libraries`: several knees at once).

**Layout of the package** (one concern a module): :mod:`.common` (coordinates, limits, relabelling,
Bezier basis, :class:`GaitInfeasible`), :mod:`.transcription` (the B-spline transcription and IPOPT), :mod:`.dynamics` (the C core's inverse dynamics and contact rows
with pre-allocated buffers; :func:`consistent_impact`), :mod:`.problem` (unknowns, cost, constraints),
:mod:`.solve` (:func:`optimize`), :mod:`.library` (:func:`library`), :mod:`.result` (:class:`Gait`, :func:`load`), :mod:`.control`
(:class:`GaitController`), :mod:`.walking` (:func:`walk`, :func:`step_errors`, :func:`tracking_errors`).
"""
from .common import COORDS, DEFAULT_LIMITS, PERIODIC_TOL, GaitInfeasible, bernstein, relabel
from .control import GaitController
from .dynamics import consistent_impact
from .library import fastest, libraries, library
from .result import FORMAT_VERSION, Gait, load
from .solve import optimize
from .walking import step_errors, tracking_errors, walk

__all__ = ["optimize", "library", "libraries", "fastest", "walk", "Gait", "GaitInfeasible", "GaitController", "consistent_impact", "relabel",
           "bernstein", "load", "step_errors", "tracking_errors", "DEFAULT_LIMITS", "COORDS", "PERIODIC_TOL",
           "FORMAT_VERSION"]
