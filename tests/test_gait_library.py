"""gait.library / gait.libraries (issue 16 item 4): every speed at its minimum, checked against cold
multi-start minima computed independently here; the two-process path against the one-process one;
bad arguments named before any solve. CI-size: a coarse mesh (6 intervals, 3 nodes)."""
import numpy as np
import pytest

from biped7 import gait as G

OPTS = dict(intervals=6, nodes=3)


def _cold_minimum(knee, v):
    """The cheapest of three cold starts (step lengths 0.6, 1 and 1.5 x optimize's first default start),
    every one solved (an explicit ``starts`` list, not the library's path): the reference the library
    is held to."""
    d0 = float(np.clip(0.2 + 0.3 * v, 0.15, 0.6))
    return G.optimize(knee, v, starts=[f * d0 for f in (0.6, 1.0, 1.5)], **OPTS).cost


def test_both_knees_in_two_processes_are_within_1_percent_of_cold_multistart_minima():
    """libraries(('CK', 'RK'), ..., workers=2): each knee's library in its own process, then each seeded
    with the other knee's gaits. Every gait is feasible and at most 1 % above the cheapest of three cold
    starts of optimize at its speed (on this mesh the upward continuation alone, passes=0 anchors=[],
    reached CK 0.2 m/s at 104.9 against the cold 9.19: the check discriminates)."""
    speeds = [0.15, 0.2]
    libs = G.libraries(("CK", "RK"), speeds, anchors=[0.15], progress=False, **OPTS)
    assert list(libs) == ["CK", "RK"]
    for knee, lib in libs.items():
        assert list(lib) == speeds
        for v, g in lib.items():
            assert isinstance(g, G.Gait) and g.feasible and g.knee == knee and g.speed == pytest.approx(v)
            assert all(m >= 0 for m in g.margins.values())
            ref = _cold_minimum(knee, v)
            assert g.cost <= ref * 1.01, (knee, v, g.cost, ref)


def test_two_processes_give_the_one_process_gaits_and_the_cross_seed_is_kept_where_cheaper():
    """The same request in two processes and in this one gives the same gaits (cost to 1e-9: the solves
    are deterministic); each knee's gait is at most its own cold start's and at most the one solved
    here from the other knee's gait (the cross seed)."""
    kw = dict(anchors=[], passes=0, progress=False, **OPTS)
    two = G.libraries(("CK", "RK"), [0.1], workers=2, **kw)
    one = G.libraries(("CK", "RK"), [0.1], workers=1, **kw)
    own = {k: G.optimize(k, 0.1, **OPTS) for k in ("CK", "RK")}
    for k, o in (("CK", "RK"), ("RK", "CK")):
        assert two[k][0.1].cost == pytest.approx(one[k][0.1].cost, rel=1e-9)
        crossed = G.optimize(k, 0.1, guess=own[o], **OPTS)
        assert two[k][0.1].cost <= min(own[k].cost, crossed.cost) * (1 + 1e-6), (k, two[k][0.1].cost, own[k].cost,
                                                                              crossed.cost)


def test_seeds_are_solved_and_kept_where_cheaper():
    """library(..., seeds=): a seed (CK's gait, for RK) is solved from at its speed and kept where
    cheaper than the continuation; a seed at a speed outside the library is ignored."""
    ck = G.optimize("CK", 0.1, **OPTS)
    lib = G.library("RK", [0.1], passes=0, seeds={0.1: ck, 0.9: ck}, progress=False, **OPTS)
    cold = G.optimize("RK", 0.1, **OPTS)
    crossed = G.optimize("RK", 0.1, guess=ck, **OPTS)
    assert list(lib) == [0.1]
    assert lib[0.1].cost <= min(cold.cost, crossed.cost) * (1 + 1e-6), (lib[0.1].cost, cold.cost, crossed.cost)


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
