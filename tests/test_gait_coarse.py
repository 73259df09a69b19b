"""The coarse mesh of the cold starts and libraries (issue 16, biped7.gait.coarse): a coarse minimum is
carried to the fine mesh exactly; optimize's cold start through it reaches the fine mesh's own
multi-start minimum (every start solved there, computed here); without a converged coarse start the
fine starts run as before; a library explored on the coarse mesh is within 1 % of cold minima, and its
two-process path is the one-process path."""
import numpy as np
import pytest

from biped7 import gait as G
from biped7.gait import coarse as C
from biped7.gait.transcription import SplineProblem, spline_basis


def _fine_multistart(knee, v, intervals):
    """The cheapest of three cold starts solved on the fine mesh itself (explicit starts: every one)."""
    d0 = float(np.clip(0.2 + 0.3 * v, 0.15, 0.6))
    return G.optimize(knee, v, starts=[d0, 0.8 * d0, 1.25 * d0], intervals=intervals, workers=1)


def test_a_coarse_minimum_is_carried_to_the_fine_mesh_exactly():
    """4 intervals nest in 12 (knots at multiples of 1/4): the fine spline fitted to the coarse design is
    the same curve (positions, rates, accelerations) to round-off, the period and step length kept."""
    cp = C.CoarseProblem("CK", 0.4)
    assert cp.prob.intervals == 4
    c = cp.solve(cp.bezier_start(0.32), 0.32)
    assert c is not None and c.intervals == 4 and c.step_length == pytest.approx(0.4 * c.period)
    fine = SplineProblem("CK", 0.4, None, 5, None, 12, 3)
    from biped7.gait.solve import _fit
    zf = _fit(fine, lambda s: c.reference(s)[0], c.period)
    s = np.linspace(0, 1, 97)
    a_c = cp.prob.alpha_of(c.z).T
    a_f = fine.alpha_of(zf).T
    for k in range(3):
        qc = spline_basis(cp.prob.t, 5, s, (k,))[0] @ a_c
        qf = spline_basis(fine.t, 5, s, (k,))[0] @ a_f
        assert np.max(np.abs(qf - qc)) < 1e-9 * max(1.0, np.max(np.abs(qc)))
    # a continuation start keeps the design in phase and the step length: the period is d / v
    z = C.CoarseProblem("CK", 0.5).start_of(c)
    assert z[0] == pytest.approx(c.step_length / 0.5) and np.array_equal(z[1:], c.z[1:])


def test_the_coarse_mesh_is_finer_for_slow_gaits():
    assert C.coarse_intervals(0.1) == 6 and C.coarse_intervals(0.15) == 6
    assert C.coarse_intervals(0.2) == 4 and C.coarse_intervals(2.0) == 4


@pytest.mark.parametrize("knee,v", [("RK", 0.4), ("CK", 0.6)])
def test_the_cold_start_through_the_coarse_mesh_reaches_the_fine_multistart_minimum(knee, v):
    """optimize's default: three coarse starts, the cheapest coarse minimum solved on the fine mesh. Its
    gait is feasible and not dearer (1e-3) than the best of the three starts each solved on the fine mesh
    (RK 0.4 m/s: the first fine start alone ends in a dearer minimum, 41.40 against 39.97 at 12
    intervals)."""
    g = G.optimize(knee, v, intervals=8, workers=1)
    stages = [h.get("stage") for h in g.history]
    assert stages[:3] == ["coarse"] * 3 and all(s is None for s in stages[3:])
    assert g.history[3]["from"] == "coarse 4"
    ref = _fine_multistart(knee, v, 8)
    assert g.feasible and all(m >= 0 for m in g.margins.values())
    assert g.cost <= ref.cost * (1 + 1e-3), (g.cost, ref.cost)


def test_without_a_converged_coarse_start_the_fine_starts_run(monkeypatch):
    """No coarse start converges (forced): optimize falls back to the default starts on the fine mesh, the
    gait is the fine mesh's own default result."""
    monkeypatch.setattr(C.CoarseProblem, "solve", lambda self, *a, **k: None)
    g = G.optimize("RK", 0.4, intervals=8, workers=1)
    fine = [h for h in g.history if h.get("stage") is None]
    assert [h["stage"] for h in g.history if h.get("stage")] == ["coarse"] * 3
    assert fine and all("from" not in h for h in fine)
    monkeypatch.undo()
    d0 = 0.2 + 0.3 * 0.4
    ref = G.optimize("RK", 0.4, starts=[d0, 0.8 * d0, 1.25 * d0], intervals=8, workers=1)
    assert g.cost >= ref.cost * (1 - 1e-9)            # the fine starts' stopping rule: a subset of ref's starts
    assert g.cost == pytest.approx(min(h["cost"] for h in fine if h.get("feasible")), rel=1e-12)


def test_a_library_explored_on_the_coarse_mesh_is_within_1_percent_of_cold_minima():
    """library() with a mesh finer than the coarse one explores on the coarse mesh, then solves each speed
    once on its own mesh: every gait feasible, on the asked mesh, within 1 % of the fine multi-start."""
    speeds = [0.3, 0.35, 0.4]
    lib = G.library("RK", speeds, intervals=8, progress=False)
    assert list(lib) == speeds
    for v, g in lib.items():
        assert isinstance(g, G.Gait) and g.feasible and len(g.knots) == len(SplineProblem("RK", v, None, 5, None, 8, 3).t)
        ref = _fine_multistart("RK", v, 8)
        assert g.cost <= ref.cost * 1.01, (v, g.cost, ref.cost)


def test_libraries_on_the_coarse_mesh_in_two_processes_equal_one_process():
    """The three stages (explore, cross seeds, polish) in two processes give the one-process gaits."""
    kw = dict(intervals=8, progress=False)
    one = G.libraries(("CK", "RK"), [0.3, 0.35], workers=1, **kw)
    two = G.libraries(("CK", "RK"), [0.3, 0.35], workers=2, **kw)
    for k in ("CK", "RK"):
        for v in (0.3, 0.35):
            assert two[k][v].cost == pytest.approx(one[k][v].cost, rel=1e-9)
            assert two[k][v].knee == k and two[k][v].feasible

