"""The modelDescription's min/max are what the FMU accepts (issue 15 item 7), so that a tool can check a
value before it sets it: generated from the modelDescription itself, for every Real and Integer parameter
with a declared bound, the bound is accepted by the setter (and is no range refusal at
fmi2ExitInitializationMode) and the next representable value outside is refused, the error naming the
variable and the value, the old value kept. And the independent variable `time` is declared as FMI 2.0
section 2.2.7 prescribes: Real, no start, no initial."""
from __future__ import annotations

import math
import re
import zipfile

import pytest
from fmpy.fmi1 import FMICallException

import fmu_support as S

# the words of a refusal for a value's own range (not for a relation between parameters, e.g.
# "lp <= Lp", "r1 < l1", nor for a start pose the new lengths no longer fit)
RANGE_WORDS = ("outside the physical range", "must be > 0 (", ": must be >= 0", "must be in", "below its minimum",
               "above its maximum")


def bounded():
    out = []
    for v in S.model_description().modelVariables:
        if v.causality == "parameter" and v.type in ("Real", "Integer"):
            for side, b in (("min", v.min), ("max", v.max)):
                if b is not None:
                    out.append((v.name, v.type, side, float(b) if v.type == "Real" else int(b)))
    return out


BOUNDED = bounded()


def outside(kind, side, b):
    if kind == "Integer":
        return b - 1 if side == "min" else b + 1
    return math.nextafter(b, -math.inf if side == "min" else math.inf)


def test_every_parameter_has_both_bounds():
    """Every Real and Integer parameter declares min and max (an unbounded one would accept values the
    model then refuses)."""
    names = {v.name for v in S.model_description().modelVariables
             if v.causality == "parameter" and v.type in ("Real", "Integer")}
    sides = {}
    for name, _, side, _ in BOUNDED:
        sides.setdefault(name, set()).add(side)
    assert {n for n in names if sides.get(n) != {"min", "max"}} == set()


def test_solver_option_ranges_are_declared():
    v = {x.name: x for x in S.model_description().modelVariables}
    assert (float(v["event_tolerance"].min), float(v["event_tolerance"].max)) == (1e-15, 1e-3)
    assert (float(v["solver_max_step"].min), float(v["solver_max_step"].max)) == (1e-9, 1.0)
    assert (float(v["solver_tolerance"].min), float(v["solver_tolerance"].max)) == (1e-14, 1e-2)
    assert (float(v["contact_tolerance"].min), float(v["contact_tolerance"].max)) == (1e-12, 1.0)


@pytest.mark.parametrize("name,kind,side,bound", BOUNDED, ids=[f"{n}-{s}" for n, _, s, _ in BOUNDED])
def test_declared_bound_is_accepted_and_beyond_it_refused(name, kind, side, bound):
    # the bound: accepted by the setter, read back exactly
    s = S.Slave("ranges")
    s.set(**{name: bound})
    s.fmu.setupExperiment()
    s.fmu.enterInitializationMode()
    assert s.get(name) == bound
    # and no range refusal at initialisation (a relation to another parameter, or a start pose that the
    # new value no longer fits, may refuse it: those name what else must change)
    try:
        s.fmu.exitInitializationMode()
    except FMICallException:
        msg = s.errors()[-1]
        assert not any(w in msg for w in RANGE_WORDS), msg
    s.free()
    # just beyond it: refused, naming the variable and the value, the old value kept
    bad = outside(kind, side, bound)
    s = S.Slave("ranges")
    s.fmu.setupExperiment()
    s.fmu.enterInitializationMode()
    old = s.get(name)
    with pytest.raises(FMICallException):
        s.set(**{name: bad})
    msg = s.errors()[-1]
    shown = str(bad) if kind == "Integer" else repr(bad)
    assert re.search(rf"\b{re.escape(name)} = {re.escape(shown)}(?![\w.])", msg), (shown, msg)
    assert s.log[-1][0] == "ranges" and s.log[-1][2] == "logStatusError"
    assert s.get(name) == old
    s.free()


def test_time_is_declared_as_the_standard_says():
    """FMI 2.0, 2.2.7: the independent variable is Real "without a start attribute", and initial is not
    allowed for causality independent. (FMI Library before its fix of issue 21 / pull request 129 prints
    "Start attribute is required" for it: a bug of that version, README.md says so.)"""
    xml = zipfile.ZipFile(S.fmu_path()).read("modelDescription.xml").decode()
    m = re.search(r'<ScalarVariable name="time"([^>]*)>\s*<Real([^>]*)/>', xml)
    assert m, "no time variable"
    attrs, real = m.group(1), m.group(2)
    assert 'causality="independent"' in attrs and 'variability="continuous"' in attrs
    assert "initial=" not in attrs and "start=" not in real
    assert 'unit="s"' in real
    assert xml.count('causality="independent"') == 1
