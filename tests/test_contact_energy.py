"""Issue 15 item 1: no contact event adds energy.

The reproduction (tests/data/impact_energy_gain.json, Co-Simulation, RK, both feet free, torques
|Gamma| <= 5 N.m, random communication steps): at t = 0.512359434868964 s the left foot, upside down
after the fall (q0 = pi), rolled over heel -> flat, and the flat contact was projected onto foot angle 0,
a half turn through the body: Ekin 250.98 J -> 279.79 J. A flat foot is now held at the multiple of pi
nearest its angle (b7_flat_target). Checked against energy itself: across the event, isolated in a step
of <= 10 ns, the kinetic energy (from the state, by the core's kinematics) and Ekin + Epot may grow only
by the torques' work in that step; the position does not jump; a flat foot wound by turns or upside down
is held where it is."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import fmu_support as S

CASE = json.loads((Path(__file__).parent / "data" / "impact_energy_gain.json").read_text())
T_EVENT = 0.512359434868964


def case_slave():
    s = S.Slave(logging=True)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(contact_auto=True, knee=CASE["knee"], contact_left=CASE["contact_left"], contact_right=CASE["contact_right"])
    s.fmu.enterInitializationMode()
    s.set(**CASE["start"])
    s.fmu.exitInitializationMode()
    return s


def energies(core, s):
    """Ekin, Epot and the actuator rates from the state variables (the core's kinematics)."""
    y = s.state()
    k = core.kinematics(y[:9], y[9:])
    return k["Ekin"], k["Epot"], np.asarray(k["dth"])


def test_the_roll_over_of_an_upside_down_foot_adds_no_energy():
    core = S.core("RK")
    s = case_slave()
    t = 0.0
    row99 = None
    for i, row in enumerate(CASE["plan"]):
        if i == 99:
            row99 = row
            break
        s.set(**{f"Gamma{k + 1}": row[k + 1] for k in range(6)})
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=row[0])
        t += row[0]
    assert row99 is not None and t < T_EVENT < t + row99[0]
    G = np.array(row99[1:])
    s.set(**{f"Gamma{k + 1}": row99[k + 1] for k in range(6)})
    t_end = t + row99[0]
    seen = 0
    while t < t_end - 1e-15:
        # the next event instant isolated in a step of <= 1e-8 s: halve from the saved state
        saved = s.fmu.getFMUstate()
        ek0, ep0, dth0 = energies(core, s)
        y0, c0 = s.state(), s.get("event_count")
        h = t_end - t
        while True:
            s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            if s.get("event_count") == c0 or h <= 1e-8:
                break
            s.fmu.setFMUstate(saved)
            h *= 0.5
        s.fmu.freeFMUstate(saved)
        t += h
        if s.get("event_count") == c0:
            continue
        seen += 1
        ek1, ep1, dth1 = energies(core, s)
        y1 = s.state()
        work = float(np.sum(np.abs(G) * np.maximum(np.abs(dth0), np.abs(dth1)))) * h
        gravity = core.total_mass * 9.81 * 20.0 * h          # |vz_CoM| < 20 m/s
        assert ek1 <= ek0 * (1 + 1e-6) + work + gravity, (t, ek0, ek1)
        assert ek1 + ep1 <= (ek0 + ep0) + 1e-6 * ek0 + work, (t, ek0 + ep0, ek1 + ep1)
        # the event moves the velocities, not the positions: over <= 1e-8 s only the motion itself
        assert np.abs(y1[:9] - y0[:9]).max() <= 1e-8 * np.abs(y0[9:]).max() * 2 + 1e-9
    assert seen >= 1
    # the event of the report: the left foot rolls over heel -> flat, upside down (q0 near pi) and stays so
    assert s.get("mode_left") == S.CONTACTS["flat"]
    assert abs(s.get("q0") - math.pi) < 1e-3
    s.free()


@pytest.mark.parametrize("turn", [math.pi, -math.pi, 2 * math.pi, 2 * math.pi * 1000])
def test_a_flat_foot_is_held_at_the_multiple_of_pi_nearest_its_angle(turn):
    """The core's projection onto a flat contact keeps a foot at q0 = turn (both sole corners on the
    ground, ankle at +-hp), moving the state by nanometres only."""
    c = S.core()
    X, _ = c.default_state()
    X[0] += turn + 1e-7                       # a hair off the target
    hp = c.params["hp"]
    _, _, cl = c.contact_rows("left", "flat", X)
    # put the left ankle where a flat foot at this angle has it: z = hp cos(turn)
    X[8] += hp * round(math.cos(turn)) - cl[1]
    _, _, cr = c.contact_rows("right", "flat", X)
    Y = c.project_position(X, "flat", "none", (cl[0], cr[0]))
    assert np.abs(Y - X).max() < 1e-6
    assert abs(Y[0] - turn) <= 1e-12 * max(1.0, abs(turn))
    z, _ = c.corners(Y)
    assert abs(z[0]) < 1e-9 and abs(z[1]) < 1e-9
