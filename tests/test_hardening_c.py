"""The FMU's sources driven from C (tests/c/drive_fmu.c): under AddressSanitizer +
UndefinedBehaviorSanitizer (float-cast-overflow included) and valgrind memcheck, deserialisation
fuzzing and random FMI call sequences with a watchdog, two threads, a long run.

Time is bounded by work and CPU time, never wall time (issue 15: a loaded machine failed the fuzzer's
5 s wall limit): the driver checks the internal steps and evaluations of every doStep of a restored
state against the core's bound, each call's CPU time against a wide limit, and runs its budgets in CPU
seconds; the subprocess timeouts below are generous hang guards only. The fuzzer also checks that
event_count never decreases and is never negative across every step (issue 15 item 6).

CI budget: a fixed seed and a few tens of CPU seconds each. Longer runs, by environment variable:

    BIPED7_FUZZ_SECONDS=600 BIPED7_RANDOM_SECONDS=600 BIPED7_FUZZ_SEED=7 .venv/bin/python -m pytest tests/test_hardening_c.py
    BIPED7_LONG_SECONDS=3600 ...    (simulated seconds of the long run; 600 in CI)

or the driver directly (build/drive/drive_asan fuzz SEED SECONDS; see its header)."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import missing_tool

import fmu_support as S

ROOT = S.ROOT
OUT = ROOT / "build" / "drive"
FUZZ_SECONDS = float(os.environ.get("BIPED7_FUZZ_SECONDS", "20"))
RANDOM_SECONDS = float(os.environ.get("BIPED7_RANDOM_SECONDS", "15"))
EVENTS_SECONDS = float(os.environ.get("BIPED7_EVENTS_SECONDS", "15"))
SEED = int(os.environ.get("BIPED7_FUZZ_SEED", "1"))
LONG_SECONDS = float(os.environ.get("BIPED7_LONG_SECONDS", "600"))
SANITIZE = ["-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


def sources():
    src = [ROOT / "tests" / "c" / "drive_fmu.c", *sorted((ROOT / "fmu_src" / "core").glob("*.c")),
           *(ROOT / "fmu_src" / "fmi" / n for n in ("fmi2_common.c", "fmi2_cs.c", "fmi2_me.c")),
           ROOT / "fmu_src" / "biped7_fmu.c"]
    return [str(p) for p in src]


def includes():
    import fmpy
    S.fmu_path()                                    # builds the FMU, which writes the GUID header
    gen = ROOT / "build" / "fmu" / "gen"
    assert (gen / "biped7_fmu_guid.h").is_file()
    dirs = [ROOT / "fmu_src", ROOT / "fmu_src" / "core", ROOT / "fmu_src" / "fmi", gen,
            Path(fmpy.__file__).resolve().parent / "c-code"]
    return ["-I" + str(d) for d in dirs]


def build(name, flags):
    OUT.mkdir(parents=True, exist_ok=True)
    exe = OUT / name
    cmd = ["cc", "-std=c99", "-g", "-Wall", "-Wextra", *flags, *includes(), "-o", str(exe), *sources(), "-lm", "-lpthread"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def sanitizers_available():
    """The compiler links a trivial program with ASan + UBSan (a CI image may lack their runtimes)."""
    OUT.mkdir(parents=True, exist_ok=True)
    probe = OUT / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    r = subprocess.run(["cc", *SANITIZE, "-o", str(OUT / "probe"), str(probe)], capture_output=True, text=True)
    return r.returncode == 0, r.stderr


@pytest.fixture(scope="module")
def asan():
    ok, why = sanitizers_available()
    if not ok:
        missing_tool(f"the C compiler cannot build with ASan + UBSan here (sanitizer checks NOT run): {why[-300:]}")
    return build("drive_asan", ["-O1", *SANITIZE])


@pytest.fixture(scope="module")
def plain():
    return build("drive_plain", ["-O1"])


@pytest.fixture(scope="module")
def fast():
    return build("drive_O2", ["-O2"])


def drive(exe, *args, wrapper=(), timeout=600, env=None):
    e = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1",
             UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1", **(env or {}))
    r = subprocess.run([*wrapper, str(exe), *map(str, args)], capture_output=True, text=True, timeout=timeout, env=e)
    print(r.stdout)
    reports = [line for line in r.stderr.splitlines()
               if "runtime error" in line or "Sanitizer" in line or "CHECK failed" in line or "watchdog" in line]
    assert r.returncode == 0 and not reports, (r.returncode, "\n".join(reports) or r.stderr[-3000:])
    return r.stdout


def test_scenario_under_sanitizers(asan):
    """Every mode of both knees, switches, state get/set/serialise, terminate, reset, bad input: the
    driver's own checks pass and ASan/UBSan/LeakSanitizer report nothing."""
    out = drive(asan, "scenario")
    assert "32 of 32 modes" in out


def hang_guard(seconds):
    """Wall seconds after which a driver run counts as hung: beyond its own alarm (10 x its CPU budget
    + 540 s), so that a loaded machine never fails a run that is only slow."""
    return 10 * seconds + 900


def test_deserialize_fuzzing_under_sanitizers(asan):
    out = drive(asan, "fuzz", SEED, FUZZ_SECONDS, timeout=hang_guard(FUZZ_SECONDS))
    blobs = int(out.split(" blobs")[0].split(", ")[-1])
    assert blobs > 1000, out
    stepped = int(out.split(" stepped")[0].split(", ")[-1])
    assert stepped > 100, out


def test_random_call_sequences_under_sanitizers(asan):
    out = drive(asan, "random", SEED, RANDOM_SECONDS, timeout=hang_guard(RANDOM_SECONDS))
    assert int(out.split(" calls")[0].split(", ")[-1]) > 10000, out


def test_no_event_adds_energy(fast):
    """Random contact_auto runs (drive_fmu events): every event instant isolated in a step of <= 1e-8 s
    by halving from a saved FMU state; across it the kinetic energy and Ekin + Epot, computed from the
    state before and after (not from the event log), grow by no more than the torques' work in that
    step (1e-6 relative); event_count and last_event_time never decrease."""
    out = drive(fast, "events", SEED, EVENTS_SECONDS, timeout=EVENTS_SECONDS + 120)
    n = int(out.split("steps, ")[1].split(" event")[0])
    assert n >= 5, out


def test_valgrind_memcheck(plain):
    if shutil.which("valgrind") is None:
        missing_tool("valgrind is not installed: memcheck of the C driver NOT run")
    vg = ["valgrind", "-q", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=all",
          "--show-leak-kinds=all"]
    # the per-call limit and the watchdog scaled by valgrind's slowdown (a legitimate 1 s doStep of a
    # fuzzed stiff state takes ~50 s under memcheck)
    slow = {"BIPED7_DRIVE_SLOWDOWN": "60"}
    drive(plain, "scenario", wrapper=vg, env=slow)
    drive(plain, "random", SEED + 1, 3, wrapper=vg, env=slow, timeout=hang_guard(60 * 3))
    drive(plain, "fuzz", SEED + 1, 3, wrapper=vg, env=slow, timeout=hang_guard(60 * 3))


def test_two_threads_bit_identical_to_sequential(fast):
    drive(fast, "threads")


def test_long_run_memory_flat_state_finite(fast):
    """10 simulated minutes at 1 kHz standing under PD control with a hip sway: finite state, on the
    contacts, resident memory unchanged from 10 % to the end."""
    out = drive(fast, "long", LONG_SECONDS, timeout=max(300, LONG_SECONDS))
    assert "simulated at 1 kHz" in out
