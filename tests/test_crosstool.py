"""The FMU in two other FMI 2.0 importers, libcosim (Open Simulation Platform, libcosimpy) and Ecos
(ecospy), against fmpy: the default stand, CK with the right foot free and a push (dq6 = 0.3), and a
bad parameter whose FMU message must reach the tool's log.

Each tool runs in its own process (this file is also the runner: ``python test_crosstool.py TOOL CASE
FMU``): libcosim aborts its process on a model error, Ecos writes the FMU's messages to its own log
(only at log level debug), and their native libraries stay out of the test process. Both tools are
test dependencies (python/pyproject.toml, extra `test`): a missing one fails here, it is not skipped.

Results: every Real output at t = 0.05, 0.1, 0.15, 0.2 s (1 ms steps) equal to fmpy's to 1e-6 relative
(each variable against its largest magnitude over the run). The integer mode parameters are read back
through the tool: they must have reached the FMU (both tools ignore FMI 2.0 Enumerations, hence
Integer).
"""
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

STEP = 1e-3
SAMPLES = (50, 100, 150, 200)          # communication steps: t = 0.05 .. 0.2 s
CASES = {"stand": {}, "ck_free_push": {"knee": 1, "contact_right": 0, "dq6": 0.3}}
BAD = {"l1": 0.0}                      # the core rejects it at fmi2ExitInitializationMode
MODES = ("knee", "contact_left", "contact_right")


def _variables(fmu):
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    reals = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    return {v.name: v for v in md.modelVariables}, reals


# ---- runners (executed in a child process) -------------------------------------------------------
def run_libcosim(fmu, start):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    var, reals = _variables(fmu)
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(round(STEP * 1e9))           # nanoseconds
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="biped"))
    for name, value in start.items():
        v = var[name]
        ok = (ex.integer_initial_value(idx, v.valueReference, int(value)) if v.type == "Integer"
              else ex.real_initial_value(idx, v.valueReference, float(value)))
        assert ok, f"libcosim refused the initial value {name} = {value}"
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    rows = []
    for k in SAMPLES:
        assert ex.simulate_until(round(k * STEP * 1e9)), f"libcosim failed before step {k}"
        rows.append(list(obs.last_real_values(idx, [var[n].valueReference for n in reals])))
    modes = list(obs.last_integer_values(idx, [var[n].valueReference for n in MODES]))
    return {"names": reals, "rows": rows, "modes": modes}


def _load_ecospy():
    # ecospy's library needs TBB; the tbb wheel puts libtbb.so.12 into the environment's lib/, which the
    # dynamic loader does not search: load it first, globally.
    import ctypes
    ctypes.CDLL(os.path.join(sys.prefix, "lib", "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
    import ecospy
    return ecospy


def run_ecos(fmu, start, log_level="warn"):
    ecospy = _load_ecospy()
    var, reals = _variables(fmu)
    ecospy.EcosLib.set_log_level(log_level)
    with ecospy.EcosSimulationStructure() as ss:
        ss.add_model("biped", str(fmu))
        values = {f"biped::{n}": (int(v) if var[n].type == "Integer" else float(v)) for n, v in start.items()}
        if values:
            ss.add_parameter_set("start", values)
        with ecospy.EcosSimulation(structure=ss, step_size=STEP) as sim:
            assert sim.init(parameter_set="start" if values else None), ecospy.EcosLib.get_last_error()
            rows, done = [], 0
            for k in SAMPLES:
                sim.step(k - done)
                done = k
                rows.append([sim.get_real("biped::" + n) for n in reals])
            modes = [sim.get_integer("biped::" + n) for n in MODES]
            sim.terminate()
    return {"names": reals, "rows": rows, "modes": modes}


def _child(tool, case, fmu):
    if case == "bad":
        # the process may end here (libcosim aborts on a model error); the test reads the log
        if tool == "libcosim":
            run_libcosim(fmu, BAD)
        else:
            run_ecos(fmu, BAD, log_level="debug")
        print("RUN ENDED", flush=True)
        return
    fn = run_libcosim if tool == "libcosim" else run_ecos
    print("RESULT " + json.dumps(fn(fmu, CASES[case])), flush=True)


if __name__ == "__main__":
    _child(sys.argv[1], sys.argv[2], Path(sys.argv[3]))
    sys.exit(0)


# ---- the tests -----------------------------------------------------------------------------------
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import fmu_support as S  # noqa: E402

TOOLS = ("libcosim", "ecos")


def _spawn(tool, case):
    # TMPDIR: where the tool unpacks the FMU; an aborted libcosim cannot remove its folder, this does
    with tempfile.TemporaryDirectory(prefix="biped7_crosstool_") as tmp:
        return subprocess.run([sys.executable, __file__, tool, case, str(S.fmu_path())], capture_output=True,
                              text=True, timeout=300, cwd=Path(__file__).parent, env=dict(os.environ, TMPDIR=tmp))


def _result(tool, case):
    r = _spawn(tool, case)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert r.returncode == 0 and lines, f"{tool} {case}: exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return json.loads(lines[-1][len("RESULT "):])


def _fmpy(case, names):
    from fmpy import simulate_fmu
    res = simulate_fmu(str(S.fmu_path()), stop_time=SAMPLES[-1] * STEP, step_size=STEP, output_interval=STEP,
                       start_values=dict(CASES[case]), output=names)
    rows = [int(np.argmin(np.abs(res["time"] - k * STEP))) for k in SAMPLES]
    assert np.allclose(res["time"][rows], np.array(SAMPLES) * STEP, atol=1e-12, rtol=0)
    return np.array([[res[n][i] for n in names] for i in rows])


def test_tools_are_installed():
    """Both importers are test dependencies: their absence is a failure."""
    import libcosimpy.CosimExecution  # noqa: F401
    r = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
                        "import test_crosstool as T; T._load_ecospy(); print(T._load_ecospy().EcosLib.version())"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "v0.7.2"


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("tool", TOOLS)
def test_tool_matches_fmpy(tool, case):
    got = _result(tool, case)
    names = got["names"]
    a = np.array(got["rows"])
    b = _fmpy(case, names)
    assert a.shape == b.shape == (len(SAMPLES), len(names))
    scale = np.abs(b).max(axis=0)
    bad = [(names[j], float(np.abs(a[:, j] - b[:, j]).max()), float(scale[j])) for j in range(len(names))
           if not np.all(np.abs(a[:, j] - b[:, j]) <= 1e-6 * scale[j] + 1e-12)]
    assert not bad, f"{tool} {case}: outputs differing from fmpy's (name, max diff, scale): {bad[:10]}"
    # the modes reached the FMU through the tool
    want = {"knee": 2, "contact_left": 1, "contact_right": 1}
    want.update({k: v for k, v in CASES[case].items() if k in MODES})
    assert dict(zip(MODES, got["modes"])) == want
    col = {n: a[:, j] for j, n in enumerate(names)}
    if case == "ck_free_push":
        assert np.all(col["FzR"] == 0) and np.abs(col["q6"]).max() > 5e-3     # the foot is free, the trunk moved
    else:
        assert np.abs(col["q6"]).max() < 1e-12 and np.all(col["FzR"] > 100)    # standing still on both feet


@pytest.fixture(scope="module")
def bad_reason():
    """The reason the FMU gives for the bad parameter, as the harness (through fmpy) reports it:
    "parameter l1 = 0: must be > 0 (a mass or a length)"."""
    import biped7
    with pytest.raises(biped7.InvalidSetupError) as e:
        biped7.simulate(0.01, params=BAD, fmu=S.fmu_path())
    reason = e.value.reason
    assert "l1 = 0" in reason
    # without the name of the FMI function that met it first (libcosim reads the outputs during
    # initialisation, before fmi2ExitInitializationMode)
    return reason.split(": ", 1)[1]


def test_libcosim_bad_parameter_aborts_with_the_fmus_message(bad_reason):
    r = _spawn("libcosim", "bad")
    log = r.stdout + r.stderr
    assert r.returncode != 0 and "RUN ENDED" not in r.stdout, log[-3000:]
    assert bad_reason in log, log[-3000:]


def test_ecos_bad_parameter_logs_the_fmus_message_at_debug(bad_reason):
    """Ecos carries on after a model error (its init returns true); the FMU's message is in its debug
    log, and the FMU refuses every later step."""
    r = _spawn("ecos", "bad")
    log = r.stdout + r.stderr
    assert bad_reason in log, log[-3000:]
    assert "fmi2DoStep: not allowed in state error" in log, log[-3000:]
