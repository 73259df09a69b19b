"""biped7: the 7-body planar biped (CK and RK knees) as an FMI 2.0 FMU (Co-Simulation and Model Exchange), driven from Python.

Public API (README.md, 'The harness'; python/README.md has every option):

- :func:`simulate` -- run the nonlinear FMU (constant, tabulated or feedback torques, contact schedule, or
  ``contact_auto=True``: the FMU decides the contacts; the result's ``events`` attribute is the events table);
- :func:`equilibrium_torques` -- torques that hold a pose at rest, and the accelerations left over;
- :func:`linearize` -- ``control.StateSpace`` in minimal coordinates of the active contacts;
- :func:`lqr` -- an LQR controller usable as ``torques=`` of :func:`simulate`;
- :class:`SimulationError` -- the FMU failed; carries the FMU's logged reason
  (:class:`InvalidSetupError`, also a ``ValueError``, when it refused a parameter or start value).

The physics comes from the FMU (:func:`fmu_path`: installed with the package, or dist/Biped7.fmu of a
checkout, or ``$BIPED7_FMU``) through fmpy: linearisation and LQR use the FMU's exact directional
derivatives (contact Jacobians from its point outputs, D from its kinetic energy), drawing
(:mod:`biped7.plotting`) its outputs. The C core's ctypes binding :mod:`biped7.core` (installed with
the package) supplies what FMI has no word for: inverse dynamics for :mod:`biped7.gait`, the corner
forces of :func:`biped7.plotting.plot_contacts`. Units: SI (rad, m, s, kg, N, N.m).
"""
from .errors import InvalidSetupError, SimulationError
from .fmu import CONTACT_KINDS, INPUT_NAMES, KNEES, STATE_NAMES, X_NAMES, XD_NAMES, XDD_NAMES, fmu_path
from .linear import (LQRController, Linearization, TrajectoryLinearization, contact_jacobian, default_weights,
                     equilibrium_torques, linearize_trajectory, mass_matrix,
                     linearization, linearize, lqr, minimal_basis, uncontrollable_modes)
from .simulation import EVENT_DTYPE, SimulationResult, events_from_log, outputs_at_start, simulate
from . import gait  # noqa: E402  (minimum-torque gaits and walking: biped7.gait)
from . import orbit  # noqa: E402  (walking as a periodic orbit: step map, multipliers, periodic LQR)

__all__ = ["simulate", "equilibrium_torques", "linearize", "linearize_trajectory", "TrajectoryLinearization", "lqr", "SimulationError", "InvalidSetupError", "LQRController",
           "Linearization", "linearization", "minimal_basis", "contact_jacobian", "mass_matrix", "default_weights",
           "uncontrollable_modes", "outputs_at_start", "X_NAMES", "XD_NAMES", "XDD_NAMES", "STATE_NAMES",
           "INPUT_NAMES", "KNEES", "CONTACT_KINDS", "fmu_path", "SimulationResult", "events_from_log",
           "EVENT_DTYPE"]
__version__ = "0.1.0"
