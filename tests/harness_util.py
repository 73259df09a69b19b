"""Shared helpers of the harness tests (tests/test_harness_*.py): the FMU marker and cached poses."""
import functools

import numpy as np
import pytest


# A missing FMU is a failure, not a skip: ./build.sh test builds it before pytest runs.
needs_fmu = pytest.mark.usefixtures("built_fmu")


TOTAL_MASS = 2 * 0.8 + 2 * 3.0 + 2 * 6.0 + 20.0     # kg, the default masses (README.md variable table)
G = 9.81


@functools.lru_cache(maxsize=None)
def _pose(kind, knee):
    from biped7 import poses
    return tuple(sorted({"one_leg": poses.one_leg_stance, "toe": poses.toe_stance,
                         "double": poses.double_stance}[kind](knee).items()))


def pose(kind, knee):
    """A start dict (fresh copy) of a balanced pose: 'one_leg', 'toe' or 'double'."""
    return dict(_pose(kind, knee))


MODES = {"one_leg": ("flat", "none"), "toe": ("toe", "none"), "double": ("flat", "flat")}


def mode(kind, knee):
    left, right = MODES[kind]
    return dict(knee=knee, contact_left=left, contact_right=right)


def X_of(rows_or_dict):
    from biped7 import X_NAMES
    return np.array([rows_or_dict[n] for n in X_NAMES], dtype=float)
