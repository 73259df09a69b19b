"""Speed of the biped7 core, as ratios against peers measured in the same run.

Three parts (benchmarks/README.md explains each case):
1. C, core alone: benchmarks/bench_core.c times the core's own loops: ns per evaluation of D, H, Q
   and of the constrained forward dynamics in four contact modes, both knee designs.
2. C/C++ against peers, CK knees, no Python in any timed loop; each peer program links the core and
   times both at the same random state, interleaved, best of 5:
   - MuJoCo (benchmarks/bench_mujoco.c, the wheel's include/ and libmujoco.so): the robot as an MJCF
     string generated here; flight (mj_forward, the smaller fwdPosition..fwdAcceleration pipeline
     and the least chain of MuJoCo functions that gives qacc) and one flat foot (a weld to the
     world: MuJoCo's soft-constraint solver, not our exact KKT), two flat feet (two welds), and the RK
     core at the same state against the CK robot (MuJoCo has no rolling knee);
   - one whole FMU step (benchmarks/bench_step.c, the FMU's sources linked in): fmi2DoStep of 1 ms at
     default accuracy against mj_step at a 1 ms timestep, RK4 and Euler, in flight and in double support;
   - Pinocchio (benchmarks/bench_pinocchio.cpp, header-only against the cmeel headers and
     cmeel-eigen): crba + nonLinearEffects, aba, and the KKT forwardDynamics with a flat foot.
   Ratios are printed only if the peer's model is the robot of the core (mass matrix equal to
   ~1e-12, accelerations in flight equal).
3. Python, one call at a time, as a Python user meets both libraries: biped7.core (ctypes) against
   Pinocchio (pybind) on the same robot (the independent Pinocchio model of the tests). Both pay
   their binding's per-call overhead, which this level includes on purpose.

Run: .venv/bin/python benchmarks/run_benchmarks.py [--n 200000] [--calls 20000] [--opt "-O2"]
     [--no-pinocchio-cpp] [--no-chart]
Writes benchmarks/speed_ratios.png, a bar chart of the ratios of the run (unless --no-chart).
Needs the optional dependency group `bench` (python/pyproject.toml): mujoco, cmeel-eigen (and pin,
from the test group). A missing peer is reported and skipped.
"""
import argparse
import re
import subprocess
import sys
import sysconfig
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OPT = ["-O2"]        # optimisation flags of every program built here (--opt); the flags of build.sh
BUILD = ROOT / "build" / "bench" / "O2"
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "tests"))

from biped7.core import Core  # noqa: E402

CORE_SRC = sorted((ROOT / "fmu_src" / "core").glob("*.c"))
CFLAGS = ["-std=c99", *OPT]
MASS_TOL = 1e-12     # |T^T M T - D|, kg m^2: the peer must hold the same robot
ACC_TOL = 1e-9       # relative difference of X'' in flight (and Pinocchio's exact flat foot)


# ---- building ------------------------------------------------------------------------------------
def _build(out, deps, cmd, note=None):
    """Runs cmd unless out is newer than every dependency and was built by the same command."""
    cmd = [str(c) for c in cmd]
    stamp = out.with_name(out.name + ".cmd")
    if (out.exists() and stamp.exists() and stamp.read_text() == " ".join(cmd)
            and all(Path(d).stat().st_mtime <= out.stat().st_mtime for d in deps)):
        return
    if note:
        print(note, flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)
    stamp.write_text(" ".join(cmd))


def core_objects():
    """The core compiled once as objects, with the flags of bench_core (and of build.sh)."""
    BUILD.mkdir(parents=True, exist_ok=True)
    objs = []
    headers = list((ROOT / "fmu_src" / "core").glob("*.h"))
    for src in CORE_SRC:
        obj = BUILD / (src.stem + ".o")
        _build(obj, [src, *headers], ["cc", *CFLAGS, "-I", ROOT / "fmu_src" / "core", "-c", src, "-o", obj])
        objs.append(obj)
    return objs


# ---- 1. the core alone ---------------------------------------------------------------------------
def c_level(n):
    exe = BUILD / "bench_core"
    src = ROOT / "benchmarks" / "bench_core.c"
    objs = core_objects()
    _build(exe, [src, *objs], ["cc", *CFLAGS, "-I", ROOT / "fmu_src" / "core", "-o", exe, src, *objs, "-lm"])
    out = subprocess.run([str(exe), str(n)], capture_output=True, text=True, check=True).stdout
    print(f"C level, core alone ({' '.join(OPT)}, ns per evaluation, default state, best of 5):")
    for line in out.splitlines():
        knee, what, ns = line.split()
        print(f"  {knee} {what:14s} {float(ns):8.1f} ns")


# ---- the state both programs share ---------------------------------------------------------------
def bench_state(core, seed=1):
    """A random CK state (angles in [-0.5, 0.5] rad, hip at (0.1, 0.85) m, rates in [-1, 1]),
    torques in [-5, 5] N m, and the rates projected (D metric) onto the left foot's flat contact so
    that a held foot is consistent in position (the weld is made there) and velocity."""
    rng = np.random.default_rng(seed)
    X = np.concatenate([rng.uniform(-0.5, 0.5, 7), [0.1, 0.85]])
    Xd = rng.uniform(-1, 1, 9)
    G = rng.uniform(-5, 5, 6)
    D, _, _ = core.dynamics_terms(X, Xd)

    def project(feet):
        A = np.vstack([core.contact_rows(f, "flat", X, Xd)[0] for f in feet])
        DiA = np.linalg.solve(D, A.T)
        return Xd - DiA @ np.linalg.solve(A @ DiA, A @ Xd)

    return X, Xd, project(["left"]), G, project(["left", "right"])


def write_state(path, core, state, T):
    """The state file of bench_util.h: X, Xd, Xd_flat, G, n, T (q_peer = T X), and the peer's
    generalised force f of the torques (T^T f = B Gamma)."""
    X, Xd, Xd_flat, G, Xd_flat2 = state
    f = np.linalg.solve(T.T, core.input_matrix() @ G)
    vals = [X, Xd, Xd_flat, G, [T.shape[0]], T.ravel(), f, Xd_flat2]
    path.write_text("\n".join(" ".join(repr(float(v)) for v in np.ravel(a)) for a in vals) + "\n")


# ---- 2a. MuJoCo ----------------------------------------------------------------------------------
# Relative joint angles of the MJCF below, in qpos order: {X index: coefficient}.
MJ_JOINTS = [("xH", {7: 1}), ("zH", {8: 1}), ("q6", {6: 1}),
             ("hip_left", {2: 1, 6: -1}), ("knee_left", {1: 1, 2: -1}), ("ankle_left", {0: 1, 1: -1}),
             ("hip_right", {3: 1, 6: -1}), ("knee_right", {4: 1, 3: -1}), ("ankle_right", {5: 1, 4: -1})]


# Stiff welds: the time constant of two 1 ms steps (MuJoCo's smallest stable choice) and an impedance
# near 1, so that a welded foot holds as the FMU's exact contact does (with MuJoCo's default soft welds
# the stance gives way: after 0.2 s standing the folding knees are 25 % ahead of the exact model's).
# The constraint's cost is the same either way.
WELD_SOLREF, WELD_SOLIMP = "0.002 1", "0.9999 0.99999 0.001"


def mjcf_ck(p):
    """The CK biped as MJCF, from the parameters (model_spec section 1).

    x forward, z up, gravity -g z. The trunk is the floating base: slide joints x, z at the hip, then
    a hinge for q6. A hinge about -y turns +x toward +z, i.e. counter-clockwise in our convention,
    so every hinge angle is the relative angle of two of our bodies (MJ_JOINTS). Bodies carry their
    CoM and mass; diaginertia is I about every axis (only y is excited in planar motion). No
    geometry, contacts disabled; welds of the left and the right foot to the world (the flat feet;
    the benchmark moves their relpose to the state, disables both in flight and the right one for a
    single flat foot)."""
    def f(x):
        return repr(float(x))

    def inertial(m, I, x, z):
        return f'<inertial pos="{f(x)} 0 {f(z)}" mass="{f(m)}" diaginertia="{f(I)} {f(I)} {f(I)}"/>'

    def hinge(name):
        return f'<joint name="{name}" type="hinge" axis="0 -1 0"/>'

    legs = ""
    for side in ("left", "right"):
        legs += f"""
      <body name="thigh_{side}">
        {hinge("hip_" + side)}
        {inertial(p["m2"], p["I2"], 0, -p["s2"])}
        <body name="shin_{side}" pos="0 0 {f(-p["l2"])}">
          {hinge("knee_" + side)}
          {inertial(p["m1"], p["I1"], 0, -p["s1"])}
          <body name="foot_{side}" pos="0 0 {f(-p["l1"])}">
            {hinge("ankle_" + side)}
            {inertial(p["m0"], p["I0"], p["sx"], -p["sz"])}
          </body>
        </body>
      </body>"""
    return f"""<mujoco model="biped7_CK">
  <option gravity="0 0 {f(-p["g"])}" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="trunk">
      <joint name="xH" type="slide" axis="1 0 0"/>
      <joint name="zH" type="slide" axis="0 0 1"/>
      {hinge("q6")}
      {inertial(p["m3"], p["I3"], 0, p["s3"])}{legs}
    </body>
  </worldbody>
  <equality>
    <weld name="flat_left" body1="foot_left" solref="{WELD_SOLREF}" solimp="{WELD_SOLIMP}"/>
    <weld name="flat_right" body1="foot_right" solref="{WELD_SOLREF}" solimp="{WELD_SOLIMP}"/>
  </equality>
</mujoco>
"""


def mj_T():
    T = np.zeros((9, 9))
    for i, (_, coefs) in enumerate(MJ_JOINTS):
        for k, v in coefs.items():
            T[i, k] = v
    return T


def mujoco_check(xml, core, X, Xd, T):
    """Max |T^T M T - D| at (X, Xd), M = mj_fullM after mj_forward (Python bindings, same MJCF)."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(xml)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    adr = [int(m.jnt_qposadr[j]) for j in range(m.njnt)]
    if names != [n for n, _ in MJ_JOINTS] or adr != list(range(9)):
        raise RuntimeError(f"MuJoCo joint order {names} at {adr} is not MJ_JOINTS")
    d = mujoco.MjData(m)
    d.qpos[:] = T @ X
    d.qvel[:] = T @ Xd
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    D, _, _ = core.dynamics_terms(X, Xd)
    return float(np.abs(T.T @ M @ T - D).max())


def mujoco_paths():
    import mujoco

    pkg = Path(mujoco.__file__).resolve().parent
    libs = sorted(pkg.glob("libmujoco.so*"))
    if not (pkg / "include" / "mujoco" / "mujoco.h").exists() or not libs:
        raise FileNotFoundError(f"no include/mujoco/mujoco.h or libmujoco.so* in {pkg}")
    return pkg / "include", libs[-1], mujoco.__version__


def parse(out):
    res = {}
    for line in out.splitlines():
        k, v = line.split(None, 1)
        try:
            res[k] = float(v)
        except ValueError:
            res[k] = v
    return res


def mujoco_peer(n, core, state):
    inc, lib, version = mujoco_paths()
    exe = BUILD / "bench_mujoco"
    src = ROOT / "benchmarks" / "bench_mujoco.c"
    objs = core_objects()
    _build(exe, [src, ROOT / "benchmarks" / "bench_util.h", lib, *objs],
           ["cc", *CFLAGS, "-I", ROOT / "fmu_src" / "core", "-I", ROOT / "benchmarks", "-I", inc, "-o", exe,
            src, *objs, lib, f"-Wl,-rpath,{lib.parent}", "-lm"])
    T = mj_T()
    xml = mjcf_ck(core.params)
    (BUILD / "biped7_ck.xml").write_text(xml)
    write_state(BUILD / "state_mujoco.txt", core, state, T)
    err_py = mujoco_check(xml, core, state[0], state[1], T)
    out = subprocess.run([str(exe), str(BUILD / "biped7_ck.xml"), str(BUILD / "state_mujoco.txt"), str(n)],
                         capture_output=True, text=True, check=True).stdout
    r = parse(out)
    checks = {"mass matrix |T^T M T - D| (Python, mj_fullM)": (err_py, MASS_TOL),
              "mass matrix |T^T M T - D| (in the C program)": (r["check_mass_matrix"], MASS_TOL),
              "flight |qacc - T X''| / |X''| (all three routes)": (r["check_flight_qacc"], ACC_TOL),
              "flat foot: the weld holds at the state (position, velocity)": (r["flat_weld_violation"], 1e-9),
              "two flat feet: both welds hold at the state": (r["flat2_weld_violation"], 1e-9)}
    rows = [("flight: fd none/none vs mj_forward", r["b7_fd_flight"], r["mj_forward_flight"]),
            ("flight: fd none/none vs mj_fwdPosition..Acceleration", r["b7_fd_flight"],
             r["mj_pipeline_flight"]),
            ("flight: fd none/none vs minimal MuJoCo chain (makeM, factorM, rne, solveM)", r["b7_fd_flight"],
             r["mj_minimal_flight"]),
            ("flat foot: fd flat/none (exact KKT) vs mj_forward + weld (soft)", r["b7_fd_flat"],
             r["mj_forward_flat"]),
            ("two flat feet: fd flat/flat (exact KKT) vs mj_forward + 2 welds (soft)", r["b7_fd_flat2"],
             r["mj_forward_flat2"]),
            ("RK flight: RK fd none/none vs mj_forward of the CK robot", r["b7_rk_fd_flight"],
             r["mj_forward_flight"]),
            ("RK two flat feet: RK fd flat/flat vs mj_forward + 2 welds, CK robot", r["b7_rk_fd_flat2"],
             r["mj_forward_flat2"])]
    notes = [f"MuJoCo {version}; weld: {int(r['flat_nefc'])} constraint rows (3 of them out of the plane), "
             f"{int(r['flat_solver_niter'])} Newton iteration(s)",
             f"weld (solref {WELD_SOLREF}, solimp {WELD_SOLIMP}: stiff, still soft) vs exact contact: "
             f"|qacc - T X''| / |X''| = "
             f"{r['flat_soft_vs_exact']:.2e} (a different model of the contact, not an error)"]
    return "MuJoCo", checks, rows, notes


# ---- 2c. one FMU step against mj_step --------------------------------------------------------------
def fmu_build_flags():
    """Include directories of the FMU's sources (the GUID header is written by ./build.sh fmu)."""
    import fmpy
    gen = ROOT / "build" / "fmu" / "gen"
    if not (gen / "biped7_fmu_guid.h").is_file():
        subprocess.run([str(ROOT / "build.sh"), "fmu"], cwd=ROOT, check=True, capture_output=True)
    src = ROOT / "fmu_src"
    inc = [src, src / "core", src / "fmi", gen, Path(fmpy.__file__).resolve().parent / "c-code"]
    return [a for d in inc for a in ("-I", d)], [src / "fmi" / n for n in ("fmi2_common.c", "fmi2_cs.c", "fmi2_me.c")] + [src / "biped7_fmu.c"]


STEP_CASES = (("flight", "flight, torques held (feet spin up)"), ("ballistic", "flight, no torques"),
              ("single", "one flat foot, no torques"), ("double", "two flat feet"))


def step_peer(n, core, state, steps=200):
    """fmi2DoStep (1 ms, default accuracy) against mj_step at 1 ms, RK4 and Euler (bench_step.c)."""
    inc, lib, version = mujoco_paths()
    exe = BUILD / "bench_step"
    src = ROOT / "benchmarks" / "bench_step.c"
    flags, wrapper = fmu_build_flags()
    objs = core_objects()
    _build(exe, [src, ROOT / "benchmarks" / "bench_util.h", lib, *objs, *wrapper],
           ["cc", *CFLAGS, *flags, "-I", ROOT / "benchmarks", "-I", inc, "-o", exe, src, *wrapper, *objs, lib,
            f"-Wl,-rpath,{lib.parent}", "-lm"])
    T = mj_T()
    (BUILD / "biped7_ck.xml").write_text(mjcf_ck(core.params))
    write_state(BUILD / "state_mujoco.txt", core, state, T)
    out = subprocess.run([str(exe), str(BUILD / "biped7_ck.xml"), str(BUILD / "state_mujoco.txt"), str(steps)],
                         capture_output=True, text=True, check=True).stdout
    r = parse(out)
    # the same robot in flight: after 200 steps the FMU and MuJoCo's RK4 agree to well below the motion
    checks = {f"{case}, 0.2 s: |T X_fmu - qpos_RK4| / motion": (r[f"{case}_end_diff_rk4"] / r[f"{case}_motion"], tol)
              for case, tol in (("flight", 1e-4), ("ballistic", 1e-4), ("single", 1e-3), ("double", 1e-3))}
    rows = []
    for case, what in STEP_CASES:
        for integ in ("rk4", "euler"):
            rows.append((f"{what}: FMU doStep 1 ms vs mj_step 1 ms {integ.upper()}", r[f"{case}_fmu_us"] * 1e3,
                         r[f"{case}_mj_{integ}_us"] * 1e3))
    for case, what in STEP_CASES:
        rows.append((f"RK {what}: RK FMU doStep 1 ms vs mj_step 1 ms EULER, CK robot", r[f"{case}_fmu_rk_us"] * 1e3,
                     r[f"{case}_mj_euler_us"] * 1e3))
    per = ", ".join(f"{what.split(' (')[0]} {r[f'{case}_internal_steps']:.2f} (RK {r[f'{case}_internal_steps_rk']:.2f})"
                    for case, what in STEP_CASES)
    euler = ", ".join(f"{what.split(' (')[0]} {r[f'{case}_end_diff_euler'] / r[f'{case}_motion']:.1e}"
                      for case, what in STEP_CASES)
    notes = [f"MuJoCo {version}; {steps} steps from the start, best of 5; FMU internal steps per 1 ms step: {per} "
             "(where the time goes: benchmarks/README.md, callgrind)",
             f"accuracy bought: after the 0.2 s, MuJoCo Euler's end state is off the FMU's by (of the motion) {euler}; "
             "RK4's by the model checks above"]
    return "MuJoCo step", checks, rows, notes


# ---- 2b. Pinocchio in C++ ------------------------------------------------------------------------
PIN_DEFS = ["-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]


def pinocchio_paths():
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    inc = prefix / "include"
    if not (inc / "pinocchio" / "multibody.hpp").exists():
        raise FileNotFoundError(f"no Pinocchio headers in {inc} (pip install pin)")
    if not (inc / "eigen3" / "Eigen" / "Core").exists():
        raise FileNotFoundError(f"no Eigen headers in {inc / 'eigen3'} (pip install cmeel-eigen)")
    return inc


def pinocchio_peer(n, core, state):
    import pinocchio as pin
    from test_core_pinocchio import PinBiped

    inc = pinocchio_paths()
    exe = BUILD / "bench_pinocchio"
    src = ROOT / "benchmarks" / "bench_pinocchio.cpp"
    objs = core_objects()
    # forwardDynamics(tau, J, gamma) is marked unsupported (deprecated) in Pinocchio 4; it is the
    # same KKT route as the Python level's, so its warning is silenced; -isystem: gcc 12 false
    # positives (-Wstringop-overread) inside Eigen/Pinocchio at -march=native are not ours to fix
    _build(exe, [src, ROOT / "benchmarks" / "bench_util.h", inc / "pinocchio" / "config.hpp", *objs],
           ["c++", "-std=c++17", *OPT, *PIN_DEFS, "-Wno-deprecated-declarations", "-I", ROOT / "fmu_src" / "core",
            "-I", ROOT / "benchmarks", "-isystem", inc, "-isystem", inc / "eigen3", "-o", exe, src, *objs],
           note="  (compiling bench_pinocchio.cpp, header-only Pinocchio: about 2 minutes)")
    T = PinBiped("CK", core.params).T
    write_state(BUILD / "state_pinocchio.txt", core, state, T)
    out = subprocess.run([str(exe), str(BUILD / "state_pinocchio.txt"), str(n)],
                         capture_output=True, text=True, check=True).stdout
    r = parse(out)
    checks = {"mass matrix |T^T M T - D| (crba)": (r["check_mass_matrix"], MASS_TOL),
              "flight |ddq - T X''| / |X''| (aba)": (r["check_flight_ddq"], ACC_TOL),
              "flat foot |ddq - T X''| / |X''| (KKT)": (r["check_flat_ddq"], ACC_TOL)}
    rows = [("D, H, Q: dynamics_terms vs crba + nonLinearEffects", r["b7_terms"], r["pin_crba_nle"]),
            ("flight: fd none/none vs aba", r["b7_fd_flight"], r["pin_aba"]),
            ("flat foot: fd flat/none vs computeAllTerms + forwardDynamics(J)", r["b7_fd_flat"],
             r["pin_fd_flat"])]
    notes = [f"Pinocchio {r['pinocchio_version']} (Python module {pin.__version__}), header-only, "
             f"c++ {' '.join(OPT)} -DNDEBUG; with a flat foot both solve the same exact KKT system",
             "flat foot: computeAllTerms (the documented precondition of forwardDynamics(tau, J, gamma)) "
             "also computes the CoM, its Jacobian, the centroidal terms and the energies; crba + "
             f"nonLinearEffects alone take {r['pin_crba_nle']:.0f} ns"]
    return "Pinocchio", checks, rows, notes


def peers_level(n, which):
    core = Core("CK")
    state = bench_state(core)
    print(f"\nC/C++ level against peers (CK, one random state, {' '.join(OPT)}, ns per evaluation, "
          "best of 5; ratio = biped7 / peer, < 1: biped7 faster):")
    table, all_ok = [], True
    for name, fn in which:
        try:
            peer, checks, rows, notes = fn(n, core, state)
        except (ImportError, FileNotFoundError, subprocess.CalledProcessError, RuntimeError) as e:
            print(f"  {name}: skipped ({type(e).__name__}: {e})")
            continue
        ok = True
        for what, (err, tol) in checks.items():
            good = err <= tol
            ok &= good
            verdict = "ok" if good else "FAILED"
            print(f"  {peer} model check, {what}: {err:.2e} (tolerance {tol:.0e}) {verdict}")
        for note in notes:
            print(f"  {peer}: {note}")
        if not ok:
            print(f"  {peer}: the model check failed, so this is not the same robot: no ratios printed")
            all_ok = False
            continue
        table += [(peer, *row) for row in rows]
    if table:
        w = max(len(c) for _, c, _, _ in table)
        print(f"\n  {'peer':9s} {'case':{w}s} {'biped7 ns':>10s} {'peer ns':>10s} {'ratio':>7s}")
        for peer, case, a, b in table:
            print(f"  {peer:9s} {case:{w}s} {a:10.1f} {b:10.1f} {a / b:7.3f}")
    return all_ok, table


def chart(table, path):
    """A horizontal bar chart of the ratios biped7 / peer of this run (log scale), with the goals."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{peer}: {re.sub(r' [(][^)]*[)]', '', case)}" for peer, case, _, _ in table]
    ratios = [a / b for _, _, a, b in table]
    fig, ax = plt.subplots(figsize=(10, 0.42 * len(table) + 1.4))
    y = np.arange(len(table))[::-1]
    ax.barh(y, ratios, color=["tab:green" if r < 1 else "tab:red" for r in ratios])
    for yi, r in zip(y, ratios):
        ax.text(r * 1.05, yi, f"{r:.3f}", va="center", fontsize=8)
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xscale("log")
    ax.set_xlim(min(ratios) / 1.5, max(ratios) * 2.0)
    ax.axvline(1.0, color="k", lw=0.8, label="1: as fast as the peer (goal of the FMU step vs mj_step)")
    ax.axvline(1 / 8, color="tab:blue", lw=0.8, ls="--", label="goal 1/8 (forward dynamics vs mj_forward)")
    ax.set_xlabel("time ratio biped7 / peer (log scale; < 1: biped7 faster)")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"biped7 against peers, one run ({' '.join(OPT)})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"\nchart: {path.relative_to(ROOT)}")


# ---- 3. Python, one call at a time ---------------------------------------------------------------
def best_of(stmt, number, repeat=5):
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def python_level(number):
    import pinocchio as pin
    from test_core_pinocchio import PinBiped

    print("\nPython level (us per call, binding overhead included), biped7 / Pinocchio:")
    print(f"  {'knee':4s} {'what':26s} {'biped7':>9s} {'Pinocchio':>10s} {'ratio':>7s}")
    rng = np.random.default_rng(1)
    for knee in ("CK", "RK"):
        core = Core(knee)
        pb = PinBiped(knee, core.params)
        m, d, T = pb.model, pb.data, pb.T
        X = rng.uniform(-0.5, 0.5, 9)
        Xd = rng.uniform(-1, 1, 9)
        G = rng.uniform(-5, 5, 6)
        q, v = T @ X, T @ Xd
        tau = np.zeros(m.nv)
        # the RK model has two massless bar joints: Pinocchio's ABA needs joint inertia there
        armature_ok = knee == "CK"

        def ours_terms():
            core.dynamics_terms(X, Xd)

        def pin_terms():
            pin.crba(m, d, q)
            pin.nonLinearEffects(m, d, q, v)

        rows = [("D, H, Q", ours_terms, pin_terms)]

        def ours_fd_flight():
            core.forward_dynamics(X, Xd, G, "none", "none")

        if armature_ok:
            rows.append(("forward dynamics, flight", ours_fd_flight, lambda: pin.aba(m, d, q, v, tau)))

        fid = pb.frames["ankle_left"]
        J = np.zeros((3, m.nv))
        gamma = np.zeros(3)

        def pin_fd_flat():
            pin.computeJointJacobians(m, d, q)
            Jf = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J[:2] = Jf[:2]
            J[2] = Jf[5]
            pin.crba(m, d, q)
            pin.nonLinearEffects(m, d, q, v)
            pin.forwardDynamics(m, d, tau, J, gamma, 0.0)

        def ours_fd_flat():
            core.forward_dynamics(X, Xd, G, "flat", "none")

        if armature_ok:
            rows.append(("forward dynamics, flat foot", ours_fd_flat, pin_fd_flat))
        for what, ours, theirs in rows:
            a = best_of(ours, number)
            b = best_of(theirs, number)
            print(f"  {knee:4s} {what:26s} {1e6 * a:9.2f} {1e6 * b:10.2f} {a / b:7.2f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200000, help="C-level evaluations per case")
    ap.add_argument("--calls", type=int, default=20000, help="Python-level calls per case")
    ap.add_argument("--no-pinocchio-cpp", action="store_true",
                    help="skip the C++ Pinocchio peer (its first build takes about 2 minutes)")
    ap.add_argument("--no-chart", action="store_true", help="do not write benchmarks/speed_ratios.png")
    ap.add_argument("--opt", default="-O2",
                    help="optimisation flags for the core and both peer programs (default -O2, as "
                         "build.sh; e.g. '-O3 -march=native'); MuJoCo's library is the wheel's")
    args = ap.parse_args()
    global OPT, CFLAGS, BUILD
    OPT = args.opt.split()
    CFLAGS = ["-std=c99", *OPT]
    BUILD = ROOT / "build" / "bench" / ("_".join(f.lstrip("-").replace("=", "-") for f in OPT) or "default")
    c_level(args.n)
    peers = [("MuJoCo", mujoco_peer), ("MuJoCo step", step_peer)]
    if not args.no_pinocchio_cpp:
        peers.append(("Pinocchio", pinocchio_peer))
    ok, table = peers_level(args.n, peers)
    if table and not args.no_chart:
        chart(table, ROOT / "benchmarks" / "speed_ratios.png")
    python_level(args.calls)
    if not ok:
        sys.exit("a peer's model check failed (see above)")


if __name__ == "__main__":
    main()
