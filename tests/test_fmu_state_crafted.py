"""Crafted FMU states (issue 15 item 6): a blob whose checksum was recomputed may hold anything. Each
test writes one field of a genuine contact_auto blob (its offset from the compiler: offsetof on the
FMU's own struct) and expects the restore refused with an error naming that field and value; the
genuine blob restores (so the refusal is the crafted field's). A restored state passes every check a
start passes; Booleans are fmi2True (1) or fmi2False (0), nothing else, in a setter and in a state."""
from __future__ import annotations

import ctypes as C
import functools
import math
import subprocess

import numpy as np
import pytest

import fmu_support as S

HEADER = 32          # the snapshot's header (fmi2_common.c fmu_snapshot): then fmu_model_data
LONG_MAX = 2**63 - 1
FIELDS = ["sim.t", "sim.X[8]", "sim.event_count", "sim.last_event_time", "sim.ind_valid", "sim.ct.kind[0]",
          "sim.ct.kind[1]", "event_count", "contact_initial[0]", "contact_initial[1]", "friction_reported[0]",
          "policy_reported", "o.contact_auto"]


@functools.lru_cache(maxsize=None)
def layout() -> dict:
    """{field: (offset in the blob, size)} of FIELDS, from the compiler (offsetof, sizeof on
    fmu_model_data of fmu_config.h): no offset is guessed from the bytes."""
    import fmpy
    S.fmu_path()                                     # writes the GUID header the config includes
    out = S.ROOT / "build" / "crafted"
    out.mkdir(parents=True, exist_ok=True)
    lines = ['#include <stddef.h>', '#include <stdio.h>', '#include "fmu_config.h"', "int main(void) {"]
    for f in FIELDS:
        lines.append(f'    printf("%s %lu %lu\\n", "{f}", (unsigned long)offsetof(fmu_model_data, {f}), '
                     f"(unsigned long)sizeof(((fmu_model_data *)0)->{f}));")
    lines.append("    return 0; }")
    (out / "layout.c").write_text("\n".join(lines) + "\n")
    inc = [S.ROOT / "fmu_src", S.ROOT / "fmu_src" / "core", S.ROOT / "fmu_src" / "fmi", S.ROOT / "build" / "fmu" / "gen",
           S.ROOT.joinpath(fmpy.__file__).resolve().parent / "c-code"]
    r = subprocess.run(["cc", "-std=c99", *("-I" + str(d) for d in inc), "-o", str(out / "layout"), str(out / "layout.c")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = subprocess.run([str(out / "layout")], capture_output=True, text=True, check=True).stdout
    return {f: (HEADER + int(o), int(n)) for f, o, n in (line.split() for line in text.splitlines())}


def fnv1a(data: bytes) -> int:
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def crafted(blob: bytes, **values) -> bytes:
    """blob with the fields set (name with '.' and '[i]' as in C: pass them as a dict via **{...}) and
    the checksum recomputed."""
    b = bytearray(blob)
    for name, value in values.items():
        at, size = layout()[name]
        if isinstance(value, float):
            assert size == 8
            b[at:at + 8] = np.float64(value).tobytes()
        else:
            b[at:at + size] = int(value).to_bytes(size, "little", signed=True)
    b[-8:] = fnv1a(bytes(b[:-8])).to_bytes(8, "little")
    return bytes(b)


def read(blob: bytes, name):
    at, size = layout()[name]
    if name in ("sim.t", "sim.X[8]", "sim.last_event_time"):
        return float(np.frombuffer(blob[at:at + 8], "<f8")[0])
    return int.from_bytes(blob[at:at + size], "little", signed=True)


def blob_of(s) -> bytes:
    st = s.fmu.getFMUstate()
    b = s.fmu.serializeFMUstate(st)
    s.fmu.freeFMUstate(st)
    return b


def restored(blob):
    s = S.Slave("crafted")
    st = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(st)
    s.fmu.freeFMUstate(st)
    s.t = s.get("time")
    return s


def refused(blob, *words):
    s = S.Slave("crafted")
    with pytest.raises(Exception):
        s.fmu.deSerializeFMUstate(blob)
    msg = s.errors()[-1]
    assert s.log[-1][0] == "crafted" and "fmi2DeSerializeFMUstate" in msg and "state refused" in msg, msg
    for w in words:
        assert w in msg, (w, msg)
    s.free()
    return msg


DROP = 0.05


def falling(steps=20, knee="CK"):
    """contact_auto, both feet free, `steps` ms into a 5 cm drop (0: just initialised, t = 0)."""
    core = S.core(knee)
    X, _ = core.default_state()
    X[0] = X[5] = 0.05
    z, _ = core.corners(X)
    s = S.Slave("genuine")
    s.start({"zH": X[8] + DROP - z.min(), "q0": 0.05, "q5": 0.05}, params={"contact_auto": True}, knee=knee,
            contact_left="none", contact_right="none")
    for _ in range(steps):
        s.step()
    return s


@pytest.fixture(scope="module")
def landed():
    """A genuine blob after the first landing (event_count >= 1), and its event count."""
    s = falling(0)
    while s.get("event_count") == 0:
        s.step()
    for _ in range(3):
        s.step()
    b, n = blob_of(s), s.get("event_count")
    s.free()
    return b, n


def falling_blob(steps):
    s = falling(steps)
    b = blob_of(s)
    s.free()
    return b


@pytest.fixture(scope="module")
def at_start():
    return falling_blob(0)


@pytest.fixture(scope="module")
def in_flight():
    return falling_blob(20)


def test_layout_reads_the_genuine_values(landed, at_start):
    """The offsets are those of the blob: the fields read back what the FMU says."""
    b, n = landed
    s = restored(b)
    assert read(b, "sim.event_count") == n == read(b, "event_count") >= 1
    assert read(b, "sim.last_event_time") == s.get("last_event_time") > 0
    assert read(b, "sim.t") == s.get("time") and read(b, "sim.X[8]") == s.get("zH")
    assert (read(b, "contact_initial[0]"), read(b, "contact_initial[1]")) == (0, 0)
    assert read(b, "o.contact_auto") == 1
    s.free()
    assert read(at_start, "sim.t") == 0.0 and read(at_start, "sim.last_event_time") == 0.0
    restored(at_start).free()


def test_event_count_at_the_end_of_its_range_is_refused(landed):
    """event_count = LONG_MAX: the next landing would overflow the counter (signed overflow, UBSan);
    a restored count must be in [0, B7_EVENT_COUNT_MAX]."""
    b, n = landed
    refused(crafted(b, **{"sim.event_count": LONG_MAX}), f"event_count = {LONG_MAX}", "B7_EVENT_COUNT_MAX")
    refused(crafted(b, **{"sim.event_count": LONG_MAX // 2 + 1}), f"event_count = {LONG_MAX // 2 + 1}")
    # at the bound itself: accepted, and a landing from there counts on (no overflow)
    s = restored(crafted(b, **{"sim.event_count": LONG_MAX // 2, "event_count": 2147483647}))
    assert s.get("event_count") == 2147483647       # the FMI Integer saturates
    for _ in range(300):
        s.step()
    assert s.get("event_count") == 2147483647
    assert read(blob_of(s), "sim.event_count") > LONG_MAX // 2
    s.free()


def test_negative_event_count_is_refused(landed):
    b, n = landed
    refused(crafted(b, **{"sim.event_count": -5}), "event_count = -5", "must be in [0,")
    refused(crafted(b, **{"event_count": -5}), "event_count = -5 differs from the integrator's event count")


def test_last_event_time_after_the_state_time_is_refused(at_start, landed):
    refused(crafted(at_start, **{"sim.last_event_time": 1e300}), "last_event_time = 1e+300 s at t = 0 s")
    b, _ = landed
    t = read(b, "sim.t")
    refused(crafted(b, **{"sim.last_event_time": t + 1e-3}), "last_event_time", "not after t")
    refused(crafted(b, **{"sim.last_event_time": math.nan}), "last_event_time = nan")


def test_free_feet_below_the_ground_are_refused_as_at_a_start(in_flight):
    """Free feet 0.18 m below the ground with ind_valid = 0: the step after the restore would lift the
    robot by 0.18 m with fmi2OK, while fmi2ExitInitializationMode refuses the same start; now both are
    refused by the same check, which names the corner and the depth."""
    zH = read(in_flight, "sim.X[8]")
    s = restored(in_flight)
    lowest = s.real("zHeelL", "zToeL", "zHeelR", "zToeR").min()
    s.free()
    assert 0 < lowest < DROP
    bad = crafted(in_flight, **{"sim.X[8]": zH - lowest - 0.18, "sim.ind_valid": 0})
    msg = refused(bad, "0.18 m below the ground", "contact_tolerance")
    assert "left heel" in msg or "left toe" in msg or "right heel" in msg or "right toe" in msg
    # the start with the same pose: refused at initialisation with the same words
    core = S.core("CK")
    X, _ = core.default_state()
    X[0] = X[5] = 0.05
    z, _ = core.corners(X)
    s = S.Slave("start")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(contact_auto=True, knee="CK", contact_left="none", contact_right="none")
    s.fmu.enterInitializationMode()
    s.set(zH=X[8] - z.min() - 0.18, q0=0.05, q5=0.05)
    with pytest.raises(Exception):
        s.fmu.exitInitializationMode()
    assert "0.18 m below the ground" in s.errors()[-1] and "contact_tolerance" in s.errors()[-1]
    s.free()
    # a corner within contact_tolerance below the ground is a state both accept
    ok = crafted(in_flight, **{"sim.X[8]": zH - lowest - 0.5e-6, "sim.ind_valid": 0})
    restored(ok).free()


@pytest.mark.parametrize("field,value", [("contact_initial[0]", 7), ("contact_initial[1]", -3)])
def test_initial_contact_kinds_out_of_the_list_are_refused(landed, field, value):
    """contact kinds {7, -3} at initialisation: after a refused contact_left set, contact_left would read 7."""
    b, _ = landed
    refused(crafted(b, **{field: value}), f"contact_initial) = {value}", "not a ContactKind")
    # a valid kind that is not the one of contact_left/right: contact_auto forbids the change
    refused(crafted(b, **{field: 1}), "differs from its value at initialisation")


def test_integrator_contact_kinds_out_of_the_list_are_refused(landed):
    b, _ = landed
    refused(crafted(b, **{"sim.ct.kind[0]": 7}), "mode_left = 7", "not one of its named values")
    refused(crafted(b, **{"sim.ct.kind[1]": -3}), "mode_right = -3", "not one of its named values")


@pytest.mark.parametrize("field", ["friction_reported[0]", "policy_reported"])
def test_internal_flags_must_be_0_or_1(landed, field):
    b, _ = landed
    refused(crafted(b, **{field: 2}), f"internal flag {field} = 2")


@pytest.mark.parametrize("value", [2, -1])
def test_boolean_in_a_state_is_0_or_1(landed, value):
    b, _ = landed
    refused(crafted(b, **{"o.contact_auto": value}), f"contact_auto = {value}", "a Boolean must be 0 or 1")


@pytest.mark.parametrize("value", [2, -1, 255])
def test_boolean_setter_takes_only_fmi2True_and_fmi2False(value):
    """One rule for every value other than fmi2True (1) and fmi2False (0): refused, naming variable and
    value, the old value kept (as a Boolean in an FMU state)."""
    s = S.Slave("bool")
    f = s.fmu.dll["fmi2SetBoolean"]
    f.restype = C.c_int
    f.argtypes = [C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p]
    vr = (C.c_uint * 1)(s.vr["contact_auto"])
    assert f(s.fmu.component, vr, 1, (C.c_int * 1)(value)) == 3
    msg = s.errors()[-1]
    assert f"contact_auto = {value}" in msg and "not a Boolean value" in msg and "value kept: false" in msg, msg
    assert s.log[-1][0] == "bool"
    s.fmu.reset()
    for v, expect in ((1, True), (0, False)):
        assert f(s.fmu.component, vr, 1, (C.c_int * 1)(v)) == 0
        s.fmu.setupExperiment()
        s.fmu.enterInitializationMode()
        assert s.get("contact_auto") is expect
        s.fmu.reset()
    s.free()


def test_landing_from_a_restored_state_counts_on(landed):
    """The genuine blob restores and a later landing increments its counter (monotone): no check
    refuses a state the FMU produced."""
    b, n = landed
    s = restored(b)
    count, t_last = [s.get("event_count")], s.get("last_event_time")
    for _ in range(300):
        s.step()
        count.append(s.get("event_count"))
        assert s.get("last_event_time") <= s.get("time")
    assert count[0] == n and np.all(np.diff(count) >= 0) and count[-1] > n, count[-1]
    assert s.get("last_event_time") > t_last
    # and its state, saved again, restores
    restored(blob_of(s)).free()
    s.free()
