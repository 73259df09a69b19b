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


def walk_steps(gait, controller, steps, push, final_error=None):
    """(walked, step errors) of ``walk(gait, steps, controller=, push=)``: walked if no fall (a
    SimulationError or orbit.WalkStopped) ends it before ``steps`` steps and, given ``final_error``, the
    last step's error (rad) is below it; step errors None after a fall."""
    from biped7 import gait as G
    from biped7 import orbit
    from biped7.errors import SimulationError
    try:
        r = G.walk(gait, steps, controller=controller, progress=False, push=push)
    except (SimulationError, orbit.WalkStopped):
        return False, None
    se = G.step_errors(r, gait)[:, 1]
    return len(se) >= steps and (final_error is None or se[-1] < final_error), se
