"""`pip install ./python` gives a package that works on its own: the wheel carries the FMU and the core
library it compiled from fmu_src/, and simulate, linearize, lqr, a core call and a drawing give the
checkout's numbers from a fresh virtualenv with the checkout out of reach.

The pipeline (about half a minute): copy python/ and fmu_src/ to a
temporary folder; make an sdist from the copy (setup.py copies fmu_src/ into it); delete the copy;
build the wheel from the unpacked sdist with pip (isolated build) and delete the sdist tree; install the
wheel alone into a new virtualenv (its third-party dependencies from the test's environment); run the computation from another temporary folder with a clean environment
(no BIPED7_* variables, no PYTHONPATH)."""
import json
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# Run by the installed package and, in-process, by the checkout's: the same calls, results as JSON.
SCRIPT = r'''
import json, os, sys
import numpy as np

def compute(outdir):
    import biped7
    from biped7 import core, plotting
    res = biped7.simulate(0.1, knee="CK", contact_right="none", start={"dq6": 0.3})
    G, resid = biped7.equilibrium_torques({}, knee="RK", contact_left="flat", contact_right="flat")
    lin = biped7.linearize({}, G, knee="RK", contact_left="flat", contact_right="flat")
    ctl = biped7.lqr({}, knee="RK", contact_left="flat", contact_right="flat")
    # the flagship example's calls: a balanced one-leg pose, LQR in single support, a push in closed loop
    from biped7 import poses
    mode = dict(knee="RK", contact_left="flat", contact_right="none")
    ctl1 = biped7.lqr(poses.one_leg_stance("RK"), **mode)
    res1 = biped7.simulate(0.2, start={**ctl1.start, "dq6": 0.5}, torques=ctl1, **mode)
    X = [0.05, 0.1, 0.2, -0.15, -0.1, 0.0, 0.05, 0.0, 0.85]
    D = core.Core("CK").dynamics_terms(X)[0]
    png = plotting.snapshot(res, os.path.join(outdir, "snap.png"), times=[0.0, 0.1])
    return {"where": {"biped7": biped7.__file__, "fmu": str(biped7.fmu_path()),
                      "core": str(core.library_path()), "sys_path": sys.path},
            "sim": {n: res[n].tolist() for n in ("time", "q6", "dq6", "xH", "FzL", "xKneeR", "zAnkleR")},
            "Gamma": list(map(float, G)), "A": np.asarray(lin.A).tolist(), "B": np.asarray(lin.B).tolist(),
            "K": np.asarray(ctl.K).tolist(), "D": D.tolist(), "png": os.path.getsize(png),
            "K1": np.asarray(ctl1.K).tolist(), "loop": {n: res1[n].tolist() for n in ("q6", "Gamma1", "xCoPL")}}

if __name__ == "__main__":
    print("RESULT " + json.dumps(compute(sys.argv[1])))
'''


def _clean_env():
    # CFLAGS too: the checkout's FMU (./build.sh fmu) is built with build_fmu.py's default flags
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("BIPED7_") and k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "CFLAGS")}
    env["MPLBACKEND"] = "Agg"
    return env


def _run(cmd, cwd, **kw):
    r = subprocess.run(cmd, cwd=cwd, env=_clean_env(), capture_output=True, text=True, **kw)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    ignore = shutil.ignore_patterns("build", "*.egg-info", "__pycache__", "*.pyc", "_bin")
    shutil.copytree(ROOT / "python", src / "python", ignore=ignore)
    shutil.copytree(ROOT / "fmu_src", src / "fmu_src", ignore=ignore)
    _run([sys.executable, "setup.py", "-q", "sdist", "-d", str(tmp / "sdist")], cwd=src / "python")
    shutil.rmtree(src)
    (tarball,) = (tmp / "sdist").glob("biped7-*.tar.gz")
    with tarfile.open(tarball) as tf:
        names = tf.getnames()
        tf.extractall(tmp / "unpacked", **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
    (tree,) = (tmp / "unpacked").iterdir()
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp / "wheels"), str(tree)], cwd=tmp)
    shutil.rmtree(tmp / "unpacked")
    (wheel,) = (tmp / "wheels").glob("biped7-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=tmp)   # pip from outside: --python
    py = venv / "bin" / "python"
    # The wheel alone (--no-deps); its third-party dependencies (numpy, scipy, fmpy, ...) come from the
    # test's own environment through a .pth line: installing them again is pip's work, not the
    # package's, and costs a minute. A plain path line adds no site dir, so the editable install of the
    # checkout that environment holds (a finder started by its own .pth) stays out of reach.
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", str(wheel)], cwd=tmp)
    import sysconfig
    site_new = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         cwd=tmp).stdout.strip())
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site_new / "zz_biped7_test_deps.pth").write_text("".join(d + "\n" for d in sorted(deps)))
    run = tmp / "run"
    run.mkdir()
    (run / "job.py").write_text(SCRIPT)
    r = _run([str(py), "job.py", str(run)], cwd=run, timeout=300)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return {"wheel": wheel, "sdist_names": names, "venv": venv, "deps": sorted(deps),
            "result": json.loads(line[len("RESULT "):])}


def test_sdist_carries_fmu_src(installed):
    names = installed["sdist_names"]
    for f in ("fmu_src/build_fmu.py", "fmu_src/biped7_fmu_vars.h", "fmu_src/core/biped7.h", "fmu_src/fmi/fmi2_cs.c",
              "setup.py", "pyproject.toml"):
        assert any(n.endswith("/" + f) for n in names), f


def test_wheel_is_a_platform_wheel_with_the_fmu_and_the_core(installed):
    wheel = installed["wheel"]
    assert wheel.name.endswith("-py3-none-linux_x86_64.whl"), wheel.name
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        assert {"biped7/_bin/Biped7.fmu", "biped7/_bin/libbiped7.so", "biped7/__init__.py"} <= names
        wheel_meta = z.read(next(n for n in names if n.endswith(".dist-info/WHEEL"))).decode()
        fmu = z.read("biped7/_bin/Biped7.fmu")
    assert "Root-Is-Purelib: false" in wheel_meta
    import io
    with zipfile.ZipFile(io.BytesIO(fmu)) as f:
        assert {"modelDescription.xml", "binaries/linux64/Biped7.so"} <= set(f.namelist())


def test_installed_package_uses_its_own_files(installed):
    """The package, its FMU and its core library all come from the new venv; the checkout is not on
    the path."""
    where = installed["result"]["where"]
    site = installed["venv"].resolve()
    for k in ("biped7", "fmu", "core"):
        assert Path(where[k]).resolve().is_relative_to(site), (k, where[k])
    assert Path(where["fmu"]).name == "Biped7.fmu" and Path(where["fmu"]).parent.name == "_bin"
    deps = {Path(p).resolve() for p in installed["deps"]}      # the test environment's third-party packages
    assert not any(p and Path(p).resolve().is_relative_to(ROOT) and Path(p).resolve() not in deps
                   for p in where["sys_path"]), where["sys_path"]


def test_installed_package_gives_the_checkouts_numbers(installed, tmp_path):
    """simulate (CK, right foot free, a push dq6 = 0.3), equilibrium_torques, linearize, lqr, the
    flagship example's closed loop on one foot, the core's D and a drawing: equal to the checkout's
    (same sources, same compiler) to round-off."""
    ns = {}
    exec(compile(SCRIPT, "job.py", "exec"), ns)
    ref = ns["compute"](str(tmp_path))
    got = installed["result"]
    assert Path(ref["where"]["fmu"]).resolve().is_relative_to(ROOT)     # the reference is the checkout's
    for n, v in ref["sim"].items():
        a, b = np.array(got["sim"][n]), np.array(v)
        assert a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max()), n
    assert np.abs(np.array(ref["sim"]["q6"])).max() > 1e-3              # the push moved the trunk
    for n, v in ref["loop"].items():
        a, b = np.array(got["loop"][n]), np.array(v)
        assert a.shape == b.shape and np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max()), n
    for k in ("Gamma", "A", "B", "K", "D", "K1"):
        a, b = np.array(got[k]), np.array(ref[k])
        assert a.shape == b.shape and np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max()), k
    assert got["png"] > 1000


def test_build_without_fmu_src_fails_clearly(tmp_path):
    """python/ alone (an sdist made without setup.py's copy step, say) cannot build: the hook says
    which folder it looked for, instead of shipping a package without its FMU."""
    shutil.copytree(ROOT / "python", tmp_path / "python",
                    ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__", "_bin"))
    r = subprocess.run([sys.executable, "setup.py", "build_py", "--build-lib", str(tmp_path / "lib")],
                       cwd=tmp_path / "python", env=_clean_env(), capture_output=True, text=True)
    assert r.returncode != 0
    assert "fmu_src/" in r.stderr and str(tmp_path) in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "lib" / "biped7" / "_bin").exists()


def test_environment_overrides_the_installed_files(installed, tmp_path):
    """$BIPED7_FMU and $BIPED7_CORE_LIB still choose other files over the installed ones."""
    py = installed["venv"] / "bin" / "python"
    env = dict(_clean_env(), BIPED7_FMU=str(tmp_path / "other.fmu"), BIPED7_CORE_LIB=str(tmp_path / "other.so"))
    r = subprocess.run([str(py), "-c", "import biped7.fmu as f, biped7.core as c; "
                        "print(f.default_fmu_path()); print(c.library_path())"],
                       cwd=tmp_path, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(tmp_path / "other.fmu"), str(tmp_path / "other.so")]
