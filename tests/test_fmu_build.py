"""The FMU as a file: validation, the variables against the public interface (tests/data) and the README, the ModelStructure, the
exported symbols, sources/ (compiles alone into an equivalent binary) and documentation/."""
import json
import re
import shutil
import subprocess
import zipfile

import numpy as np
import pytest

import fmu_support as S


@pytest.fixture(scope="module")
def md():
    return S.model_description()


def test_validate_fmu_clean():
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(S.fmu_path())) == []


def test_fmu_layout():
    with zipfile.ZipFile(S.fmu_path()) as z:
        names = set(z.namelist())
    assert "modelDescription.xml" in names
    assert "binaries/linux64/Biped7.so" in names
    assert "documentation/index.html" in names
    for f in ("biped7_model.c", "biped7_dynamics.c", "biped7_linalg.c", "biped7_sim.c", "fmi2_common.c", "fmi2_cs.c",
              "fmi2_me.c", "biped7_fmu.c", "biped7.h", "biped7_internal.h", "fmu_model.h", "fmi2_internal.h",
              "fmu_config.h", "biped7_fmu_vars.h",
              "biped7_fmu_guid.h", "fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
        assert "sources/" + f in names, f


def test_capabilities(md):
    cs = md.coSimulation
    assert cs.modelIdentifier == "Biped7"
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.needsExecutionTool
    assert not cs.canBeInstantiatedOnlyOncePerProcess
    assert md.fmiVersion == "2.0"
    me = md.modelExchange   # both interfaces in one FMU, one binary
    assert me is not None and me.modelIdentifier == cs.modelIdentifier
    assert me.canGetAndSetFMUstate and me.canSerializeFMUstate and not me.needsExecutionTool
    assert me.needsCompletedIntegratorStep   # it clears the indicators' touchdown thresholds
    assert cs.providesDirectionalDerivative and me.providesDirectionalDerivative   # exact (issue 8)
    assert md.numberOfEventIndicators == 6 and md.numberOfContinuousStates == 18   # 4 corners, 2 feet (friction)


def readme_variable_table():
    """name -> (causality, variability, type) of the README's table of every variable (between
    VARIABLES-BEGIN and VARIABLES-END): the users' documentation of the interface."""
    text = (S.ROOT / "README.md").read_text()
    table = text.split("<!-- VARIABLES-BEGIN -->", 1)[1].split("<!-- VARIABLES-END -->", 1)[0]
    rows = {}
    for line in table.strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0].strip("`")] = (cells[1], cells[2], cells[3].split(",")[0])
    return rows


def test_interface_names_present(md):
    """Every name of the public interface (tests/data/interface_names.json, the contract kept from
    release to release) is in the FMU with its role, type and (for parameters) its default, and is
    documented in README.md's variable table with the same role and type."""
    names = json.loads((S.ROOT / "tests" / "data" / "interface_names.json").read_text())
    assert len(names["parameters"]) == 25 and len(names["inputs"]) == 6
    assert len(names["states"]) == 18 and len(names["outputs"]) == 44
    doc = readme_variable_table()
    by_name = {v.name: v for v in md.modelVariables}
    for role in ("parameters", "inputs", "states", "outputs"):
        for n in names[role]:
            assert n in by_name, f"{n} ({role}) is missing from the FMU"
            assert n in doc, f"{n} ({role}) is not in README.md's variable table"
            v = by_name[n]
            assert doc[n] == (v.causality, v.variability, v.type), (n, doc[n])
    for n in names["parameters"]:
        assert n in by_name, n
        assert by_name[n].causality == "parameter", n
    for n in names["inputs"]:
        v = by_name[n]
        assert (v.causality, v.type, v.unit, float(v.start)) == ("input", "Real", "N.m", 0.0), n
    for n in names["states"]:
        v = by_name[n]
        assert (v.causality, v.initial, v.type) == ("output", "exact", "Real"), n
        assert v.start is not None
    for n in names["outputs"]:
        v = by_name[n]
        assert v.causality == "output" and v.initial == "calculated", n
        assert v.type == ("Boolean" if n.startswith("contact_ok") else "Real"), n
    # the mode parameters are Integer with bounds (libcosim and Ecos ignore Enumerations); the
    # item names stay in the descriptions
    v = by_name["knee"]
    assert (v.type, v.declaredType, v.variability, int(v.min), int(v.max), int(v.start)) == \
        ("Integer", None, "fixed", 1, 2, 2)
    assert "CK (1)" in v.description and "RK (2)" in v.description
    for n in ("contact_left", "contact_right"):
        v = by_name[n]
        assert (v.type, v.declaredType, v.variability, int(v.min), int(v.max), int(v.start)) == \
            ("Integer", None, "tunable", 0, 3, 1)
        for item in ("none (0)", "flat (1)", "heel (2)", "toe (3)"):
            assert item in v.description, (n, item)
    assert md.typeDefinitions == [] or all(t.type != "Enumeration" for t in md.typeDefinitions)


def test_parameter_defaults_and_units(md):
    """Start values are the documented defaults (README.md, and the core's), units as documented."""
    by_name = {v.name: v for v in md.modelVariables}
    expected = dict(m0=(0.8, "kg"), I0=(0.004, "kg.m2"), sx=(0.04, "m"), sz=(0.04, "m"), hp=(0.06, "m"),
                    lp=(0.06, "m"), Lp=(0.20, "m"), m1=(3.0, "kg"), I1=(0.05, "kg.m2"), l1=(0.40, "m"),
                    s1=(0.20, "m"), m2=(6.0, "kg"), I2=(0.10, "kg.m2"), l2=(0.40, "m"), s2=(0.18, "m"),
                    m3=(20.0, "kg"), I3=(0.8, "kg.m2"), s3=(0.30, "m"), r1=(0.04, "m"), r2=(0.04, "m"),
                    g=(9.81, "m/s2"), mu=(0.8, "1"))
    for n, (value, unit) in expected.items():
        v = by_name[n]
        assert (float(v.start), v.unit, v.variability) == (value, unit, "fixed"), n
    core_defaults = S.core().params
    for n in expected:
        assert float(by_name[n].start) == core_defaults[n]
    solver = {n: float(by_name[n].start) for n in ("solver_tolerance", "solver_max_step", "contact_tolerance")}
    assert solver == {"solver_tolerance": 1e-10, "solver_max_step": 1e-3, "contact_tolerance": 1e-6}
    # the default start: q1 = q2 = 0.1, q3 = q4 = -0.1, zH = hp + (l1 + l2) cos(0.1), at rest
    start = {n: float(by_name[n].start) for n in S.X_NAMES + S.XD_NAMES}
    assert start["q1"] == start["q2"] == 0.1 and start["q3"] == start["q4"] == -0.1
    assert start["zH"] == pytest.approx(0.06 + 0.8 * np.cos(0.1), abs=1e-15)
    assert all(start[n] == 0 for n in ("q0", "q5", "q6", "xH") + tuple(S.XD_NAMES))
    for n, u in (("q0", "rad"), ("zH", "m"), ("dq3", "rad/s"), ("dxH", "m/s"), ("ddq1", "rad/s2"), ("ddzH", "m/s2"),
                 ("FxL", "N"), ("MyR", "N.m"), ("xCoPL", "m"), ("th2", "rad"), ("dth6", "rad/s"), ("zCoM", "m"),
                 ("xToeR", "m"), ("Ekin", "J"), ("Epot", "J")):
        assert by_name[n].unit == u, n


def test_value_references_unique_per_type(md):
    seen = set()
    for v in md.modelVariables:
        key = (v.type if v.type != "Enumeration" else "Integer", v.valueReference)
        assert key not in seen, v.name
        seen.add(key)


def test_model_structure(md):
    """Outputs: the states and the kinematic outputs have no direct feedthrough, accelerations
    and everything computed from the contact forces depend on Gamma1..Gamma6; every computed output
    depends on the continuous states (the knowns of Model Exchange), a state output on itself only.
    Derivatives: der(q) = dq (itself a state), der(dq) = ddq (states and inputs)."""
    index = {v.name: i for i, v in enumerate(md.modelVariables)}
    gammas = {md.modelVariables[index[g]] for g in S.GAMMA}
    outputs = {u.variable.name: u for u in md.outputs}
    assert set(outputs) == {v.name for v in md.modelVariables if v.causality == "output"}
    feed = set(S.XDD_NAMES + S.F_NAMES + ["xCoPL", "xCoPR", "contact_ok_L", "contact_ok_R"])
    states = {md.modelVariables[index[n]] for n in S.X_NAMES + S.XD_NAMES}
    for name, u in outputs.items():
        deps = set(u.dependencies)
        if name in feed:
            assert deps == gammas | states, name
            assert set(u.dependenciesKind) == {"dependent"}
        elif name in S.X_NAMES + S.XD_NAMES:
            assert deps == {u.variable}, name
        else:
            assert deps == states, name
    der = [(u.variable.name, u.variable.derivative.name, set(u.dependencies)) for u in md.derivatives]
    assert [d[1] for d in der] == S.X_NAMES + S.XD_NAMES   # the state vector: q0..zH, dq0..dzH
    assert [d[0] for d in der] == S.XD_NAMES + S.XDD_NAMES
    for name, state, deps in der:
        want = {md.modelVariables[index[name]]} if name in S.XD_NAMES else states | gammas
        assert deps == want, name
    init = {u.variable.name: u for u in md.initialUnknowns}
    assert set(init) == {v.name for v in md.modelVariables if v.causality == "output" and v.initial == "calculated"}
    params = {v for v in md.modelVariables if v.causality == "parameter"}
    solver = {md.modelVariables[index[n]] for n in ("solver_tolerance", "solver_max_step", "contact_tolerance",
                                                   "event_tolerance", "baumgarte_alpha", "baumgarte_beta")}
    for name, u in init.items():
        deps = set(u.dependencies)
        want = states | (params - solver) | (gammas if name in feed else set())
        assert deps == want, name


def test_exported_symbols_are_exactly_fmi2():
    lib = S.extracted() / "binaries" / "linux64" / "Biped7.so"
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True).stdout
    symbols = {line.split()[-1] for line in out.splitlines() if line.strip()}
    expected = {"fmi2" + n for n in (
        # common to both interfaces
        "GetTypesPlatform", "GetVersion", "SetDebugLogging", "Instantiate", "FreeInstance", "SetupExperiment",
        "EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset", "GetReal", "GetInteger",
        "GetBoolean", "GetString", "SetReal", "SetInteger", "SetBoolean", "SetString", "GetFMUstate", "SetFMUstate",
        "FreeFMUstate", "SerializedFMUstateSize", "SerializeFMUstate", "DeSerializeFMUstate",
        "GetDirectionalDerivative",
        # Co-Simulation
        "SetRealInputDerivatives", "GetRealOutputDerivatives", "DoStep", "CancelStep",
        "GetStatus", "GetRealStatus", "GetIntegerStatus", "GetBooleanStatus", "GetStringStatus",
        # Model Exchange
        "EnterEventMode", "NewDiscreteStates", "EnterContinuousTimeMode", "CompletedIntegratorStep", "SetTime",
        "SetContinuousStates", "GetDerivatives", "GetEventIndicators", "GetContinuousStates",
        "GetNominalsOfContinuousStates")}
    assert len(expected) == 44   # the whole FMI 2.0 function set (fmi2Functions.h)
    assert symbols == expected
    # and it needs nothing beyond libc/libm
    needed = subprocess.run(["objdump", "-p", str(lib)], capture_output=True, text=True).stdout
    libs = set(re.findall(r"NEEDED\s+(\S+)", needed))
    assert libs <= {"libc.so.6", "libm.so.6"}, libs


def _trajectory(unzipdir, n=200):
    s = S.Slave(unzipdir=unzipdir)
    s.start({"dq1": 0.3, "dq6": -0.2}, contact_right="none")
    s.set(Gamma2=1.5, Gamma5=-2.0)
    out = []
    for _ in range(n):
        s.step(1e-3)
        out.append(s.state())
    s.free()
    return np.array(out)


def test_sources_compile_into_an_equivalent_binary(tmp_path):
    """An importer's build from sources/ (the <SourceFiles> only, no flags beyond -I sources)
    gives a binary that simulates bit-identically to the shipped one."""
    d = tmp_path / "fmu"
    shutil.copytree(S.extracted(), d)
    src = d / "sources"
    files = S.model_description().buildConfigurations[0].sourceFileSets[0].sourceFiles
    core = [p.name for p in (S.FMU_SRC / "core").glob("*.c")]
    assert "biped7_model.c" in core and sorted(files) == sorted(core + ["fmi2_common.c", "fmi2_cs.c", "fmi2_me.c",
                                                                        "biped7_fmu.c"])
    lib = d / "binaries" / "linux64" / "Biped7.so"
    lib.unlink()
    subprocess.run(["cc", "-std=c99", "-O2", "-shared", "-fPIC", "-I", str(src), "-o", str(lib)]
                   + [str(src / f) for f in files] + ["-lm"], check=True)
    ours = _trajectory(d)
    shipped = _trajectory(S.extracted())
    assert np.array_equal(ours, shipped)


def test_documentation_lists_every_variable(md):
    with zipfile.ZipFile(S.fmu_path()) as z:
        doc = z.read("documentation/index.html").decode()
    for v in md.modelVariables:
        assert f"<td>{v.name}</td>" in doc, v.name
    assert "Conventions" in doc and "counter-clockwise" in doc and "DOPRI5" in doc


def test_build_fmu_target_builds_what_the_harness_needs(tmp_path):
    """`./build.sh fmu` (what the README tells a user to run) leaves the FMU and the core library the
    gaits need, on a copy of the repository with neither built (issue 14: a user who ran it could
    not optimise a gait)."""
    import os
    import sys
    files = subprocess.run(["git", "ls-files"], cwd=S.ROOT, capture_output=True, text=True, check=True)
    for f in files.stdout.split():
        src = S.ROOT / f
        if src.is_file():
            (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, tmp_path / f)          # mtimes kept: the venv's install stamp stays valid
    assert not (tmp_path / "build").exists() and not (tmp_path / "dist").exists()
    env = dict(os.environ, BIPED7_VENV=sys.prefix)
    r = subprocess.run(["./build.sh", "fmu"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "dist" / "Biped7.fmu").stat().st_size > 0
    lib = tmp_path / "build" / "libbiped7.so"
    r = subprocess.run([sys.executable, "-c", "from biped7.core import Core, library_path; "
                        "print(library_path()); Core('RK').default_state()"],
                       env=dict(os.environ, BIPED7_CORE_LIB=str(lib)), capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == str(lib), r.stderr
