"""The automatic-contact code of the core (event location, impacts, mode selection, the policy of
the ill-posed cases) under AddressSanitizer + UndefinedBehaviorSanitizer (incl. float-cast-overflow):
a C driver drops both knees heel first, flat and toe first with passive joints (the chattering,
ill-posed stretches included) and saves/restores b7_sim across events; zero reports."""
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import missing_tool

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "fmu_src" / "core"

DRIVER = r"""
#include "biped7.h"
#include <stdio.h>
#include <string.h>
int main(void) {
    b7_params p; b7_model m; b7_sim_options o; b7_sim s, saved; char r[B7_REASON_LEN];
    double X[9], Xd[9], z[4];
    int knee, k, tilt, c;
    b7_params_default(&p);
    for (knee = 1; knee <= 2; knee++) for (tilt = -1; tilt <= 1; tilt++) {
        double zm;
        if (b7_model_init(&m, (b7_knee)knee, &p, r, sizeof r)) return 2;
        b7_default_state(&m, X, Xd);
        X[0] = X[5] = 0.05 * tilt;
        b7_corners(&m, X, NULL, z, NULL);
        for (zm = z[0], c = 1; c < 4; c++) if (z[c] < zm) zm = z[c];
        X[8] += 0.02 - zm;
        b7_sim_options_default(&o);
        o.contact_auto = 1;
        if (b7_sim_init(&m, &s, &o, 0, X, Xd, B7_NONE, B7_NONE, NULL, r, sizeof r)) { printf("init: %s\n", r); return 3; }
        for (k = 0; k < 150; k++) {
            b7_event_log log;
            if (k == 40) saved = s;
            if (b7_sim_step_events(&m, &s, &o, 1e-3, &log, r, sizeof r)) { printf("step: %s\n", r); break; }
        }
        {   /* a restored state continues bit-identically */
            b7_sim again = saved;
            for (k = 40; k < 150; k++) if (b7_sim_step_events(&m, &again, &o, 1e-3, NULL, r, sizeof r)) break;
            if (memcmp(again.X, s.X, sizeof s.X) || again.event_count != s.event_count) { printf("restore differs\n"); return 4; }
        }
        printf("knee %d tilt %d: t = %g, %ld events\n", knee, tilt, s.t, s.event_count);
    }
    return 0;
}
"""


def test_contact_code_is_clean_under_asan_and_ubsan(tmp_path):
    cc = shutil.which("gcc") or shutil.which("cc")
    assert cc is not None, "no C compiler (the project needs one: ./build.sh builds the FMU with it)"
    src = tmp_path / "drop.c"
    src.write_text(DRIVER)
    exe = tmp_path / "drop"
    flags = ["-std=c99", "-g", "-O1", "-fsanitize=address,undefined,float-cast-overflow",
             "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
    build = subprocess.run([cc, *flags, f"-I{CORE}", str(src), *map(str, sorted(CORE.glob("*.c"))), "-lm",
                            "-o", str(exe)], capture_output=True, text=True)
    if build.returncode != 0 and "sanitize" in build.stderr:
        missing_tool(f"the compiler has no sanitizers: {build.stderr[:200]}")
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300,
                         env={"ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "print_stacktrace=1"})
    print(run.stdout)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr
    assert run.stdout.count("events") == 6
