#!/usr/bin/env python3
"""Build dist/Biped7.fmu (FMI 2.0, Co-Simulation and Model Exchange in one binary) from fmu_src/.

Python standard library only, plus a C compiler. Steps:

1. GUID: a hash of every source file, written to biped7_fmu_guid.h (generated);
2. modelDescription.xml: compile and run gen_model_description.c, linked with the FMU's own
   sources, so the XML comes from the same variable table (biped7_fmu_vars.h) as the binary;
3. binaries/<platform>/Biped7.so: the core and the wrapper, -fvisibility=hidden, so that only
   the fmi2* functions are exported;
4. sources/: every C source and header the build needs (with the FMI 2.0 headers), the .c files
   listed in <SourceFiles>;
5. documentation/index.html: conventions and the variable table, rendered from the generated
   modelDescription.xml, plus README_FMU.md;
6. a reproducible zip (sorted entries, fixed dates) written atomically to --out, with the mode the
   user's umask gives a new file;
7. with --core-lib-dir: the core alone as a shared library (libbiped7.so), the ctypes binding's
   (pip install ./python builds both into the package this way).

The FMI 2.0 headers are the standard's own (fmi/include/: fmi2Functions.h, fmi2FunctionTypes.h,
fmi2TypesPlatform.h of FMI 2.0.1, 2-clause BSD, Modelica Association) unless --fmi-headers is given.

    python fmu_src/build_fmu.py --cc cc --out dist/Biped7.fmu
"""
from __future__ import annotations

import argparse
import hashlib
import html
import os
import platform
import shlex
import shutil
import subprocess
import sys
import secrets
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MODEL_IDENTIFIER = "Biped7"
CORE_LIB_NAME = "libbiped7"     # --core-lib-dir: the core alone, for the ctypes binding (biped7.core)

# fmu_src/ shows the layers: core/ is the physics (no FMI), fmi/ the generic FMI 2.0 wrapper (no
# physics), and fmu_src/ itself the Biped7 model file that binds the two (variable table, config).
# Paths below are relative to fmu_src/; the FMU's sources/ folder holds them flat.
CORE_C = sorted("core/" + p.name for p in (HERE / "core").glob("*.c"))      # the physics core: all of core/
# the generic wrapper: what both interfaces share, Co-Simulation, Model Exchange; then the model file
WRAPPER_C = ["fmi/fmi2_common.c", "fmi/fmi2_cs.c", "fmi/fmi2_me.c", "biped7_fmu.c"]
HEADERS = sorted("core/" + p.name for p in (HERE / "core").glob("*.h")) + ["fmi/fmu_model.h", "fmi/fmi2_internal.h", "fmu_config.h",
                                                                          "biped7_fmu_vars.h"]
INCLUDE_DIRS = ["", "core", "fmi"]
GENERATOR_C = "fmi/gen_model_description.c"
GUID_HEADER = "biped7_fmu_guid.h"
FMI_HEADERS = ["fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"]
DEFAULT_CFLAGS = "-std=c99 -O2 -Wall -Wextra -pedantic"


def fail(msg: str) -> None:
    print(f"build_fmu.py: error: {msg}", file=sys.stderr)
    sys.exit(1)


def fmi_platform() -> tuple[str, str]:
    """(FMI 2.0 binaries folder, shared library extension) of this machine."""
    system, machine = platform.system(), platform.machine().lower()
    bits64 = sys.maxsize > 2**32
    if system == "Linux":
        return ("linux64" if bits64 else "linux32"), ".so"
    if system == "Darwin":
        return "darwin64", ".dylib"
    if system == "Windows" or system.startswith(("CYGWIN", "MINGW", "MSYS")):
        return ("win64" if bits64 else "win32"), ".dll"
    fail(f"unsupported platform {system} {machine}")
    raise AssertionError


def find_fmi_headers(option: str | None) -> Path:
    # the standard's headers ship with the sources (fmi/include/): building needs nothing but a compiler
    d = Path(option) if option else HERE / "fmi" / "include"
    missing = [h for h in FMI_HEADERS if not (d / h).is_file()]
    if missing:
        fail(f"FMI 2.0 headers {', '.join(missing)} not found in {d}")
    return d


def guid_of(files: list[Path]) -> str:
    h = hashlib.sha256()
    for f in sorted(files, key=lambda p: p.name):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    x = h.hexdigest()
    return "{%s-%s-%s-%s-%s}" % (x[0:8], x[8:12], x[12:16], x[16:20], x[20:32])


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    print("  " + " ".join(shlex.quote(c) for c in cmd))
    r = subprocess.run(cmd, **kw)
    if r.returncode != 0:
        fail(f"command failed with exit status {r.returncode}")
    return r


# ---- documentation -----------------------------------------------------------------------
CONVENTIONS = """
<h2>Conventions</h2>
<ul>
<li>Sagittal plane, x forward, z up; the ground is the plane z = 0. Every angle is counter-clockwise positive
(rotation from +x toward +z).</li>
<li>Coordinates X = [q0 q1 q2 q3 q4 q5 q6 xH zH]: q0 / q5 left / right foot from the horizontal; q1 / q4 left / right
shin and q2 / q3 left / right thigh from the downward vertical; q6 trunk from the upward vertical; (xH, zH) the hip.</li>
<li>Torques Gamma1..Gamma6 act on the actuator coordinates th1 = q1 - q0 (left ankle), th2 = q2 - q1 (left knee),
th3 = q6 - q2 (left hip), th4 = q6 - q3 (right hip), th5 = q3 - q4 (right knee), th6 = q4 - q5 (right ankle); RK knees:
th2 = c (q2 - q1), th5 = c (q3 - q4), c = r1/(r1 + r2). Power of the actuators = sum Gamma_i dth_i.</li>
<li>Contacts of each foot: none; flat (ankle x, ankle z and foot angle held: F = [Fx, Fz, My] at the ankle); heel or
toe (that point held: F = [Fx, Fz], My = 0). Forces are the Lagrange multipliers of the contact rows, on the robot;
My is counter-clockwise about the ankle.</li>
<li>Default start: standing at rest in double support, feet flat, straight legs apart: q1 = q2 = 0.1, q3 = q4 = -0.1,
zH = hp + (l1 + l2) cos(0.1).</li>
</ul>
<h2>Behaviour</h2>
<ul>
<li><b>Initialisation</b> (fmi2ExitInitializationMode): the model is built from the parameters (a rejected parameter is
an error naming it), the start state is projected onto the active contacts (positions onto the ground, velocities
onto the contacts; a change above 1e-6 is logged as a warning).</li>
<li><b>fmi2DoStep</b>: DOPRI5 (Dormand-Prince 5(4)) with step-size control (solver_tolerance, solver_max_step);
after every internal step the positions and velocities are projected back onto the contacts. The inputs are held
over the step. Outputs at a communication point are those of the state there.</li>
<li><b>Mode switch</b>: contact_left / contact_right are tunable. Set after initialisation they switch the mode at once,
at the current communication point (both feet of one fmi2SetInteger call together): an added contact must stand
on the ground within contact_tolerance, is anchored where it stands and the plastic impact map is applied
(impulse_* outputs, logged); a removed contact frees the foot. A rejected switch is an error, the contacts are
kept.</li>
<li><b>Errors</b> (fmi2Error, logged with the reason naming the variable and its value, previous value kept):
NaN/Inf values, enumeration values out of range, values outside min/max, parameters the core rejects, a
communication step &lt;= 0, calls in the wrong state, unknown value references, the wrong type, singular dynamics
(the reason names the mode and the pose), a non-finite state.</li>
</ul>
"""


def render_documentation(md_xml: Path, out: Path, readme: Path | None) -> None:
    root = ET.parse(md_xml).getroot()
    cs = root.find("CoSimulation")
    esc = html.escape
    rows = []
    for i, sv in enumerate(root.find("ModelVariables"), start=1):
        typ = sv[0]
        tname = typ.tag + (f" ({typ.get('declaredType')})" if typ.get("declaredType") else "")
        rows.append("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in (
            i, sv.get("name"), sv.get("valueReference"), tname, sv.get("causality"), sv.get("variability"),
            sv.get("initial", ""), typ.get("unit", ""), typ.get("start", ""), typ.get("min", ""), typ.get("max", ""),
            sv.get("description", ""))) + "</tr>")
    enums = []
    for st in (root.find("TypeDefinitions") if root.find("TypeDefinitions") is not None else []):
        items = ", ".join(f"{esc(it.get('name'))} = {it.get('value')} ({esc(it.get('description', ''))})"
                          for it in st.find("Enumeration"))
        enums.append(f"<li><b>{esc(st.get('name'))}</b>: {items}</li>")
    me = root.find("ModelExchange")
    caps = "".join(f"<li>CoSimulation: {esc(k)} = {esc(v)}</li>" for k, v in cs.attrib.items())
    caps += "".join(f"<li>ModelExchange: {esc(k)} = {esc(v)}</li>" for k, v in (me.attrib.items() if me is not None else []))
    readme_html = ""
    if readme is not None:
        readme_html = f"<h2>README_FMU.md</h2>\n<pre>{esc(readme.read_text())}</pre>\n"
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(root.get('modelName'))} FMU</title>
<style>body{{font-family:sans-serif;max-width:80em;margin:auto}} table{{border-collapse:collapse}}
td,th{{border:1px solid #aaa;padding:2px 6px;font-size:90%;vertical-align:top}} pre{{white-space:pre-wrap}}</style>
</head><body>
<h1>{esc(root.get('modelName'))}: FMI 2.0 FMU for Co-Simulation and Model Exchange</h1>
<p>{esc(root.get('description', ''))}</p>
<p>Version {esc(root.get('version', ''))}, GUID <code>{esc(root.get('guid'))}</code>. This page and
modelDescription.xml are generated from the variable table <code>biped7_fmu_vars.h</code>.</p>
{CONVENTIONS}
<h2>Variables</h2>
<table><tr><th>#</th><th>name</th><th>vr</th><th>type</th><th>causality</th><th>variability</th><th>initial</th>
<th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>
{chr(10).join(rows)}
</table>
<h2>Enumerations</h2><ul>{''.join(enums)}</ul>
<h2>Capabilities</h2><ul>{caps}</ul>
{readme_html}</body></html>
"""
    out.write_text(doc)


# ---- packaging ---------------------------------------------------------------------------
def _create_beside(out: Path) -> Path:
    """A new empty file next to ``out`` (for an atomic replace), created with mode 0666 filtered by the
    user's umask like any file the user writes (tempfile.mkstemp would make it 0600, and os.replace
    keeps that mode: an FMU unreadable to the other users of a shared install)."""
    for _ in range(100):
        tmp = out.with_name(f"{out.name}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    fail(f"cannot create a temporary file next to {out}")
    raise AssertionError


def write_zip(stage: Path, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _create_beside(out)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            for p in sorted(stage.rglob("*")):
                if p.is_dir():
                    continue
                info = zipfile.ZipInfo(p.relative_to(stage).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (0o755 if os.access(p, os.X_OK) else 0o644) << 16
                zf.writestr(info, p.read_bytes())
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cc", default=os.environ.get("CC", "cc"), help="C compiler (default: $CC or cc)")
    ap.add_argument("--out", default=str(ROOT / "dist" / f"{MODEL_IDENTIFIER}.fmu"), help="the FMU to write")
    ap.add_argument("--fmi-headers", help="directory with fmi2Functions.h etc. (default: fmu_src/fmi/include)")
    ap.add_argument("--cflags", default=DEFAULT_CFLAGS, help=f"compiler flags (default: {DEFAULT_CFLAGS!r})")
    ap.add_argument("--build-dir", default=str(ROOT / "build" / "fmu"), help="scratch directory")
    ap.add_argument("--core-lib-dir", help="also build the physics core alone as the shared library of the "
                    f"ctypes binding, {CORE_LIB_NAME}.so (.dylib, .dll), into this directory")
    args = ap.parse_args(argv)

    cc = shlex.split(args.cc)
    cflags = shlex.split(args.cflags)
    headers = find_fmi_headers(args.fmi_headers)
    folder, ext = fmi_platform()
    build = Path(args.build_dir).resolve()
    gen_dir = build / "gen"
    stage = build / "stage"
    shutil.rmtree(stage, ignore_errors=True)
    gen_dir.mkdir(parents=True, exist_ok=True)

    own = [HERE / n for n in CORE_C + WRAPPER_C + HEADERS]
    missing = [str(p) for p in own + [HERE / GENERATOR_C] if not p.is_file()]
    if missing:
        fail("missing sources: " + ", ".join(missing))
    guid = guid_of(own + [headers / h for h in FMI_HEADERS])
    (gen_dir / GUID_HEADER).write_text(
        "/* Generated by build_fmu.py: a hash of the FMU's sources. Do not edit. */\n"
        "#ifndef BIPED7_FMU_GUID_H\n#define BIPED7_FMU_GUID_H\n"
        f'#define B7_FMU_GUID "{guid}"\n#endif\n')
    includes = ["-I" + str(HERE / d) for d in INCLUDE_DIRS] + ["-I" + str(gen_dir), "-I" + str(headers)]
    lib_sources = [str(HERE / n) for n in CORE_C + WRAPPER_C]
    print(f"== {MODEL_IDENTIFIER} FMU, GUID {guid}")

    # modelDescription.xml from the variable table
    gen_exe = gen_dir / ("gen_model_description" + (".exe" if ext == ".dll" else ""))
    run(cc + cflags + includes + ["-o", str(gen_exe), str(HERE / GENERATOR_C)] + lib_sources + ["-lm"])
    md = run([str(gen_exe)] + [Path(n).name for n in CORE_C + WRAPPER_C], stdout=subprocess.PIPE).stdout
    stage.mkdir(parents=True)
    (stage / "modelDescription.xml").write_bytes(md)
    ET.fromstring(md)  # well-formed

    # the binary
    bindir = stage / "binaries" / folder
    bindir.mkdir(parents=True)
    lib = bindir / (MODEL_IDENTIFIER + ext)
    shared = ["-dynamiclib"] if ext == ".dylib" else ["-shared"]
    pic = [] if ext == ".dll" else ["-fPIC"]
    run(cc + cflags + pic + shared + ["-fvisibility=hidden"] + includes + ["-o", str(lib)] + lib_sources + ["-lm"])

    # sources/
    src = stage / "sources"
    src.mkdir()
    for n in CORE_C + WRAPPER_C + HEADERS:
        shutil.copy2(HERE / n, src / Path(n).name)
    shutil.copy2(gen_dir / GUID_HEADER, src / GUID_HEADER)
    for h in FMI_HEADERS:
        shutil.copy2(headers / h, src / h)

    # documentation/
    doc = stage / "documentation"
    doc.mkdir()
    readme = HERE / "README_FMU.md"
    render_documentation(stage / "modelDescription.xml", doc / "index.html", readme if readme.is_file() else None)
    if readme.is_file():
        shutil.copy2(readme, doc / "README_FMU.md")

    out = Path(args.out)
    if not out.is_absolute():
        out = Path.cwd() / out
    write_zip(stage, out)
    print(f"== wrote {out}")

    if args.core_lib_dir:
        # the core alone (no FMI), every symbol visible: biped7.core's ctypes binding
        core_lib = Path(args.core_lib_dir).resolve() / (CORE_LIB_NAME + ext)
        core_lib.parent.mkdir(parents=True, exist_ok=True)
        run(cc + cflags + pic + shared + ["-I" + str(HERE / "core"), "-o", str(core_lib)]
            + [str(HERE / n) for n in CORE_C] + ["-lm"])
        print(f"== wrote {core_lib}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
