"""Shared fixture of the orbit tests (tests/test_orbit*.py): one CI-size gait per session, optimised
once and cached as a saved gait under the session's tmp dir (never in the repository)."""
import pytest

KNEE, SPEED = "CK", 0.4


@pytest.fixture(scope="session")
def ci_gait(tmp_path_factory, built_fmu):
    from biped7 import gait as G
    path = tmp_path_factory.getbasetemp() / f"orbit_gait_{KNEE}_{SPEED}.npz"
    if path.exists():
        return G.load(path)
    g = G.optimize(KNEE, SPEED, degree=4, starts=[0.3], n_grid=21, nodes=4)   # the gait issue 17 was measured on
    g.save(path)
    return g
