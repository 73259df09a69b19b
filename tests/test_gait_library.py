"""gait.library / gait.libraries (issue 16 item 4): every speed at its minimum, checked against cold
multi-start minima computed independently here; the two-process path against the one-process one;
bad arguments named before any solve. CI-size: a coarse mesh (6 intervals, 3 nodes)."""
import numpy as np
import pytest

from biped7 import gait as G

MESH = dict(intervals=6, nodes=3)
OPTS = dict(MESH, starts=[0.24])      # the library's cold starts: one step length (CI time)


def _cold_minimum(knee, v):
    """The cheapest of three cold starts (step lengths 0.6, 1 and 1.5 x optimize's first default start),
    every one solved (an explicit ``starts`` list, not the library's path): the reference the library
    is held to."""
    d0 = float(np.clip(0.2 + 0.3 * v, 0.15, 0.6))
    return G.optimize(knee, v, starts=[f * d0 for f in (0.6, 1.0, 1.5)], **MESH).cost


def test_both_knees_in_two_processes_are_within_1_percent_of_cold_multistart_minima():
    """libraries(('CK', 'RK'), ..., workers=2): each knee's library in its own process (one cold start
    at 0.15 m/s, the anchor 0.2 m/s, continuation), then each seeded with the other knee's gaits. Every
    gait is feasible and at most 1 % above the cheapest of three cold starts of optimize at its speed
    (on this mesh the upward continuation alone, passes=0 anchors=[], reached CK 0.2 m/s at 104.9
    against the cold 9.19: the check discriminates)."""
    speeds = [0.15, 0.2]
    libs = G.libraries(("CK", "RK"), speeds, anchors=[0.2], progress=False, **OPTS)
    assert list(libs) == ["CK", "RK"]
    for knee, lib in libs.items():
        assert list(lib) == speeds
        for v, g in lib.items():
            assert isinstance(g, G.Gait) and g.feasible and g.knee == knee and g.speed == pytest.approx(v)
            assert all(m >= 0 for m in g.margins.values())
            ref = _cold_minimum(knee, v)
            assert g.cost <= ref * 1.01, (knee, v, g.cost, ref)


@pytest.fixture(scope="module")
def slow_gaits():
    """Each knee's cold gait at 0.1 m/s (the library's one start) and each solved from the other's."""
    own = {k: G.optimize(k, 0.1, **OPTS) for k in ("CK", "RK")}
    crossed = {k: G.optimize(k, 0.1, guess=own[o], **OPTS) for k, o in (("CK", "RK"), ("RK", "CK"))}
    return own, crossed


def test_two_processes_keep_the_cheaper_of_own_and_cross_seeded_gait(slow_gaits):
    """libraries(..., workers=2) at one speed, no sweeps: in each knee's process its cold gait, then in
    a process again the gait solved from the other knee's: the result is, to 1e-9, the cheaper of the
    two solved here in this process (the solves are deterministic; the two-process path loses and
    mixes up nothing). At 0.1 m/s on this mesh RK's gait from CK's is the cheaper one."""
    own, crossed = slow_gaits
    two = G.libraries(("CK", "RK"), [0.1], workers=2, anchors=[], passes=0, progress=False, **OPTS)
    for k in ("CK", "RK"):
        g = two[k][0.1]
        assert g.knee == k
        assert g.cost == pytest.approx(min(own[k].cost, crossed[k].cost), rel=1e-9), (k, g.cost, own[k].cost,
                                                                                  crossed[k].cost)


def test_seeds_are_solved_and_kept_where_cheaper(slow_gaits):
    """library(..., seeds=): a seed (CK's gait, for RK) is solved from at its speed and the cheaper gait
    kept; a seed at a speed outside the library is ignored."""
    own, crossed = slow_gaits
    lib = G.library("RK", [0.1], passes=0, seeds={0.1: own["CK"], 0.9: own["CK"]}, progress=False, **OPTS)
    assert list(lib) == [0.1]
    assert lib[0.1].cost == pytest.approx(min(own["RK"].cost, crossed["RK"].cost), rel=1e-9)


def test_bad_arguments_are_named_before_any_solve():
    with pytest.raises(ValueError, match="seeds"):
        G.library("CK", [0.3], seeds=[1, 2], progress=False)
    with pytest.raises(ValueError, match="seeds"):
        G.library("CK", [0.3], seeds={-0.3: None}, progress=False)
    with pytest.raises(ValueError, match="seeds"):
        G.library("CK", [0.3], seeds={0.3: "gait"}, progress=False)
    with pytest.raises(ValueError, match="passes"):
        G.library("CK", [0.3], passes=True, progress=False)
    with pytest.raises(ValueError, match="speeds"):
        G.library("CK", "fast", progress=False)
    with pytest.raises(ValueError, match="knees"):
        G.libraries(("CK", "CK"), [0.3], progress=False)
    with pytest.raises(ValueError, match="knees"):
        G.libraries(("XK",), [0.3], progress=False)
    with pytest.raises(ValueError, match="workers"):
        G.libraries(("CK", "RK"), [0.3], workers=0, progress=False)
    with pytest.raises(ValueError, match="speeds"):
        G.libraries(("CK", "RK"), [0.3, float("nan")], progress=False)
    with pytest.raises(ValueError, match="guess"):
        G.libraries(("CK", "RK"), [0.3], guess=None, progress=False)
