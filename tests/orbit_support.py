"""Shared fixture of the orbit tests (tests/test_orbit*.py): the CK gait at 0.4 m/s shipped with the
examples (examples/data/gait_CK_0.4.npz, the optimiser's minimum-torque gait, written by
examples/data/make_gaits.py), loaded once per session: no optimisation in the tests."""
from pathlib import Path

import pytest

KNEE, SPEED = "CK", 0.4
GAIT = Path(__file__).resolve().parents[1] / "examples" / "data" / f"gait_{KNEE}_{SPEED}.npz"


@pytest.fixture(scope="session")
def ci_gait(built_fmu):
    from biped7 import gait as G
    return G.load(GAIT)
