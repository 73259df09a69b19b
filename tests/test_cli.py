"""The command line (`python -m biped7 ...` in subprocesses): the files it writes and their numbers
against the Python API (the same computations run directly), its help, its one-line errors and exit
codes, and which heavy modules each subcommand imports.
"""
import csv
import json
import subprocess
import sys
import zipfile
import xml.etree.ElementTree as ET
from importlib import metadata

import numpy as np
import pytest

import biped7
from biped7 import cli
from biped7 import core as _core
from biped7 import gait as G
from study_support import CHEAP, GAIT, direct, env

KNEE, SPEED = "CK", 0.4


def run(*args, check_rc=0, **kw):
    p = subprocess.run([sys.executable, "-m", "biped7", *map(str, args)], env=env(), capture_output=True,
                       text=True, **kw)
    if check_rc is not None:
        assert p.returncode == check_rc, p.stderr[-3000:]
    return p


def _opts(options):
    """An options dict as the command line's -o NAME=VALUE arguments."""
    out = []
    for k, v in options.items():
        out += ["-o", f"{k}={json.dumps(v)}"]
    return out


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """`biped7 gait CK 0.4` with the CI-size options of tests/test_gait.py: the file and stdout."""
    d = tmp_path_factory.mktemp("cli_gait")
    p = run("gait", KNEE, SPEED, *_opts(GAIT), "--out", d / "ck.npz", "-q")
    return d / "ck.npz", p.stdout


def test_gait_saves_the_gait_of_the_api(saved, tmp_path):
    path, stdout = saved
    g = G.load(path)
    (ref,) = direct([[KNEE, SPEED, {}]], GAIT, tmp_path)
    assert g.knee == KNEE and g.speed == SPEED and g.feasible
    assert g.cost == pytest.approx(ref.cost, rel=1e-12, abs=0)
    assert np.array_equal(g.X, ref.X) and np.array_equal(g.Gamma, ref.Gamma)
    assert ref.summary() in stdout and f"saved {path}" in stdout


def test_walk_writes_the_run_of_the_api_as_csv_and_pictures(saved, tmp_path):
    path, _ = saved
    out = tmp_path / "walk"
    p = run("walk", path, "--steps", 2, "--out", out, "-q")
    g = G.load(path)
    ref = G.walk(g, 2, progress=False)
    names, rows = read_csv(out / "walk.csv")
    assert names == list(ref.dtype.names) and len(rows) == len(ref)
    a = np.array(rows, dtype=float)
    for j, n in enumerate(names):
        assert np.allclose(a[:, j], ref[n], rtol=0, atol=1e-9), n
    # the CSV keeps every digit: time and the hip's path read back exactly
    assert np.max(np.abs(a[:, names.index("time")] - ref["time"])) < 1e-15
    en, erows = read_csv(out / "walk_events.csv")
    assert en == list(ref.events.dtype.names) and len(erows) == len(ref.events)
    assert [r[en.index("what")] for r in erows] == list(ref.events["what"])
    assert len(ref.touchdowns) == 2 and "walked 2 step(s)" in p.stdout
    for name in ("walk.png", "walk_snapshot.png", "walk_contacts.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name


def test_sweep_writes_the_table_of_the_api(tmp_path):
    store, table = tmp_path / "store", tmp_path / "t.csv"
    args = ("sweep", "--knees", "RK", "--speeds", "0.4", "--param", "r1=0.03,0.05", *_opts(CHEAP),
            "--workers", 1, "--store", store, "--out", table, "-q")
    p = run(*args)
    names, rows = read_csv(table)
    assert names[:3] == ["knee", "speed", "r1"]
    for c in ("cost", "cot", "period", "step_length", "feasible", "reason", "seconds", "cpu_seconds", "cached", "file"):
        assert c in names
    refs = direct([["RK", 0.4, {"r1": 0.03}], ["RK", 0.4, {"r1": 0.05}]], CHEAP, tmp_path / "direct")
    assert len(rows) == 2
    for r, ref in zip(rows, refs):
        assert float(r[names.index("r1")]) in (0.03, 0.05)
        assert float(r[names.index("cost")]) == pytest.approx(ref.cost, rel=1e-12, abs=0)
        assert float(r[names.index("period")]) == pytest.approx(ref.period, rel=1e-12, abs=0)
        assert G.load(r[names.index("file")]).cost == ref.cost
    assert refs[0].cost != refs[1].cost
    assert "2 points" in p.stdout and "0 from the store" in p.stdout
    p = run(*args)                                  # again: everything from the store
    assert "2 from the store" in p.stdout
    assert read_csv(table)[1][0][names.index("cost")] == rows[0][names.index("cost")]


def test_sweep_on_a_running_cluster(tmp_path):
    """--scheduler: the points run on the cluster at that address (here one in this process)."""
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      dashboard_address=":0") as cluster:
        table = tmp_path / "t.csv"
        run("sweep", "--knees", "CK", "--speeds", "0.4", *_opts(CHEAP), "--scheduler", cluster.scheduler_address,
            "--out", table, "-q")
        with cluster.get_client() as c:
            done = c.run_on_scheduler(lambda dask_scheduler: [str(k) for k in dask_scheduler.task_prefixes])
    assert any(k.startswith("gait") for k in done)
    names, rows = read_csv(table)
    assert len(rows) == 1 and rows[0][0] == "CK"


def test_info_names_the_versions_and_files_in_use(built_fmu):
    p = run("info", "--json")
    info = json.loads(p.stdout)
    assert info["biped7"] == biped7.__version__
    for dist in ("fmpy", "numpy", "scipy", "control"):
        assert info[dist] == metadata.version(dist)
    assert info["fmu"] == str(biped7.fmu_path())
    assert info["core_library"] == str(_core.library_path()) and info["core_library_exists"]
    # the summary against the FMU's modelDescription.xml read here with the standard library
    with zipfile.ZipFile(info["fmu"]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    md = info["model_description"]
    sv = root.findall("./ModelVariables/ScalarVariable")
    assert md["variables"] == len(sv)
    assert md["by_causality"]["input"] == sum(v.get("causality") == "input" for v in sv) == 6
    assert md["guid"] == root.get("guid") and md["modelName"] == root.get("modelName")
    assert md["coSimulation"] == root.find("CoSimulation").get("modelIdentifier") == "Biped7"
    assert md["modelExchange"] == "Biped7"
    assert md["continuous_states"] == len(root.findall("./ModelStructure/Derivatives/Unknown"))
    text = run("info").stdout
    assert info["fmu"] in text and "numpy" in text and "FMU model description" in text


def main(args, capsys):
    """cli.main in this process (a subprocess costs seconds of imports): (exit code, stdout, stderr)."""
    try:
        rc = cli.main([str(a) for a in args])
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_help_documents_every_option(capsys):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) >= {"info", "gait", "walk", "sweep"}
    texts = {}
    for name, sp in sub.choices.items():
        for a in sp._actions:
            if a.dest == "help":
                continue
            assert a.help and len(a.help) > 10, (name, a.dest)
        rc, texts[name], _ = main([name, "--help"], capsys)
        assert rc == 0
        for a in sp._actions:
            for s in a.option_strings:
                assert s in texts[name], (name, s)
    # units where a quantity has one
    assert "(m/s, > 0)" in texts["gait"] and "(s; default 0.001)" in texts["walk"]
    assert "in m/s" in texts["sweep"] and "N^2.m^2.s/m" in texts["sweep"]
    top = run("--help").stdout                       # and the real entry point
    assert all(c in top for c in ("info", "gait", "walk", "sweep"))


@pytest.mark.parametrize("args, words", [
    (("gait", "XK", "0.4"), "'XK'"),
    (("gait", "RK", "-1"), "'-1'"),
    (("gait", "RK", "nan"), "'nan'"),
    (("gait", "RK", "0.4", "--param", "bogus=1"), "bogus"),
    (("gait", "RK", "0.4", "--param", "r1=0.5"), "r1"),          # r1 >= l1: refused by the model
    (("gait", "RK", "0.4", "-o", "bogus=1"), "bogus"),
    (("gait", "RK", "0.4", "-o", "degree"), "NAME=VALUE"),
    (("walk", "no_such_folder/g.npz"), "g.npz"),
    (("walk", "x.npz", "--steps", "0"), "'0'"),
    (("sweep", "--speeds", "0.2,abc"), "--speeds"),
    (("sweep", "--knees", "CK,XK", "--speeds", "0.3"), "'XK'"),
    (("sweep", "--speeds", "0.3", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"), "--workers"),
    (("sweep", "--speeds", "0.3", "--param", "r1=0.45"), "r1"),
    (("frobnicate",), "frobnicate"),
    ((), "COMMAND"),
])
def test_a_bad_argument_is_one_line_and_exit_code_2(args, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if args and args[0] == "sweep":
        args = args + ("--out", tmp_path / "o.csv", "--store", tmp_path / "store")
    rc, out, err = main(args, capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert words in lines[0] and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []           # nothing written, no store made


def test_exit_codes_and_one_line_errors_of_the_real_command(tmp_path):
    for args, rc in ((("gait", "XK", "0.4"), 2), (("gait", "RK", "0.4", "--param", "r1=0.5"), 2)):
        p = run(*args, check_rc=rc, cwd=tmp_path)
        assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    p = run("gait", "RK", 2.5, *_opts({k: v for k, v in CHEAP.items() if k != "strict"}),
            "--out", tmp_path / "g.npz", "-q", check_rc=1)           # a failed computation: 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "no RK gait at 2.5 m/s" in lines[0] and "Traceback" not in p.stderr
    assert not (tmp_path / "g.npz").exists()


def test_heavy_modules_only_where_needed():
    """`biped7 info` runs without dask and pandas (matplotlib: python-control, which `import biped7`
    imports, brings it in already)."""
    code = ("import sys\nfrom biped7 import cli\nrc = cli.main(sys.argv[1:])\n"
            "print(sorted(m for m in ('dask', 'distributed', 'pandas') if m in sys.modules))\n")
    p = subprocess.run([sys.executable, "-c", code, "info"], env=env(), capture_output=True, text=True, check=True)
    assert p.stdout.strip().splitlines()[-1] == "[]"


def test_the_console_script_is_installed_with_the_package():
    """pyproject's [project.scripts]: installing biped7 puts a `biped7` command beside the interpreter."""
    try:
        eps = metadata.distribution("biped7").entry_points
    except metadata.PackageNotFoundError:
        # ./build.sh test installs the package (editable): in CI a missing install fails, elsewhere a visible skip
        from conftest import missing_tool
        missing_tool("biped7 is not installed (tests run from the checkout's python/ only)")
    (ep,) = [e for e in eps if e.group == "console_scripts" and e.name == "biped7"]
    assert ep.value == "biped7.cli:main"
    from pathlib import Path
    exe = Path(sys.executable).parent / "biped7"
    p = subprocess.run([str(exe), "--help"], env=env(), capture_output=True, text=True)
    assert p.returncode == 0 and "sweep" in p.stdout
