"""biped7.gait on the FMU with its automatic contact (contact_auto): the designed torques replayed
open loop, and the closed loop walking (CI-size: one knee, one speed; the minimum-torque gait shipped
with the examples, examples/data/gait_CK_0.4.npz, so that no test optimises it again).
"""
from pathlib import Path

import numpy as np
import pytest

import biped7
from biped7 import gait as G

KNEE, SPEED = "CK", 0.4
SHIPPED = Path(__file__).resolve().parents[1] / "examples" / "data" / f"gait_{KNEE}_{SPEED}.npz"


@pytest.fixture(scope="module")
def gait():
    g = G.load(SHIPPED)
    assert (g.knee, g.speed) == (KNEE, SPEED) and g.margins and min(g.margins.values()) >= -1e-8
    return g


def test_open_loop_replay_follows_the_design(gait):
    """The designed torques, sampled at the middle of each 0.1 ms step and held, from the gait's
    start: the FMU follows the design within 1e-4 rad over the first 30 % of the step (single
    support is unstable: errors grow at up to ~25 1/s), and no contact event happens."""
    h = 1e-4
    n = int(0.3 * gait.period / h)
    _, _, _, _, Gam, _ = gait.sample(s=(np.arange(n) + 0.5) * h / gait.period)
    res = biped7.simulate(n * h, knee=KNEE, contact_left="flat", contact_right="none", start=gait.start,
                          params=gait.params, torques=Gam, step=h, contact_auto=True, progress=False)
    _, X, *_ = gait.sample(s=res["time"] / gait.period)
    err = max(np.max(np.abs(res[f"q{i}"] - X[:, i])) for i in range(7))
    assert err < 1e-4
    assert np.all(res["mode_left"] == 1) and np.all(res["mode_right"] == 0)
    assert len(res.events) == 0


@pytest.fixture(scope="module")
def walked(gait):
    return G.walk(gait, 20, progress=False)


def test_closed_loop_first_step_and_its_impact(gait, walked):
    r = walked
    td = r.touchdowns
    # the first touchdown: the right foot, at the designed time
    assert td[0][1] == "right"
    assert abs(td[0][0] - gait.period) < 1e-4
    # the designed landing is flat, heel and toe at once; in closed loop one corner touches first and
    # the other follows within microseconds (the shipped gait: the heel touches, the foot rolls flat onto
    # its toe 6 us later; the landing_order constraint keeps either order pushing)
    ev = r.events[np.abs(r.events["time"] - td[0][0]) < 1e-4]
    assert set(ev["corner"][ev["foot"] == "right"]) == {"heel", "toe"}
    assert np.all(ev["impulse"][(ev["foot"] == "right")] >= 0)
    # over the whole first step the feedback keeps the motion on the design
    err = G.tracking_errors(r, gait)
    first = r["time"] < td[0][0]
    assert np.nanmax(err[first]) < 1e-4


def test_closed_loop_walks_twenty_steps(gait, walked):
    r = walked
    td = r.touchdowns
    assert len(td) >= 20
    stances = [s for _, s in td]
    assert all(a != b for a, b in zip(stances, stances[1:]))          # feet alternate
    periods = np.diff([0.0] + [t for t, _ in td])
    # every step is the design's period to well under one communication step (1 ms): the next step
    # begins at the landing, also when the foot lands on its heel and rolls flat (a heel-first landing
    # whose roll-over was missed began each step 1 ms late, and the step error grew 16 times)
    assert np.all(np.abs(periods - gait.period) < 1e-4), periods - gait.period
    # it walked forward by 20 step lengths and the hip never sank (no fall)
    assert r["xH"][-1] - r["xH"][0] == pytest.approx(20.5 * gait.step_length, rel=0.05)
    assert r["zH"].min() > 0.9 * gait.X[:, 8].min()
    # the state at each touchdown returns to the periodic orbit
    se = G.step_errors(r, gait)
    assert np.max(se[:, 1]) < 1e-4 and np.max(se[:, 2]) < 1e-2, se[:, 1:].max(0)
