"""biped7.study.gait_sweep: gaits on Dask, the store, resuming a killed sweep, failures as rows, and
bad arguments refused before any work.

References are independent of the sweep's code: the direct biped7.gait.optimize calls in this process
(the same deterministic computation, so the same cost to 1e-12), the gaits the store keeps read back
with biped7.gait.load, and the store's files as the file system sees them (names, bytes, times).
The optimiser runs with CI-size options (study_support.CHEAP: a few SLSQP iterations, about 1 s a
point), real, not a fake.
"""
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from biped7 import gait as G
from biped7 import study
from study_support import CHEAP, CHEAP_STRICT, direct as direct_calls, env

KNEES = ["CK", "RK"]
SPEEDS = [0.4]
PARAMS = [{}, {"m3": 22.0}, {"m3": 18.0}]          # trunk 10 % heavier, lighter: changes both knees' gaits
POINTS = list(itertools.product(KNEES, SPEEDS, PARAMS))


@pytest.fixture(scope="module")
def client():
    """A cluster of two worker processes the tests share (the sweep must not close it)."""
    from dask.distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def direct(tmp_path_factory):
    """The direct optimize() calls of every point (in a subprocess: BLAS on one thread, as on the
    workers; see study_support.ONE_THREAD)."""
    gaits = direct_calls(POINTS, CHEAP, tmp_path_factory.mktemp("direct"))
    return {(k, v, json.dumps(p)): g for (k, v, p), g in zip(POINTS, gaits)}


@pytest.fixture(scope="module")
def swept(client, tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    df = study.gait_sweep(KNEES, SPEEDS, PARAMS, client=client, store=store, progress=False, **CHEAP)
    return df, store


def _same_as_direct(df, direct):
    assert len(df) == len(POINTS)
    for (_, row), (k, v, p) in zip(df.iterrows(), POINTS):
        assert (row["knee"], row["speed"], row["m3"]) == (k, v, p.get("m3", 20.0))
        g = direct[k, v, json.dumps(p)]
        assert row["cost"] == pytest.approx(g.cost, rel=1e-12, abs=0)
        assert row["cot"] == pytest.approx(g.cost_of_transport, rel=1e-12, abs=0)
        assert row["period"] == pytest.approx(g.period, rel=1e-12, abs=0)
        assert row["step_length"] == pytest.approx(g.step_length, rel=1e-12, abs=0)
        assert row["feasible"] == g.feasible
        assert (row["reason"] == "") == g.feasible


def test_sweep_equals_the_direct_optimize_calls(swept, direct, client):
    df, store = swept
    assert list(df.columns[:3]) == ["knee", "speed", "m3"]
    for c in ("cost", "cot", "period", "step_length", "feasible", "reason", "limit", "seconds", "cpu_seconds",
              "cached", "file", "key"):
        assert c in df.columns
    _same_as_direct(df, direct)
    assert not df["cached"].any()
    assert (df["seconds"] > 0).all() and (df["cpu_seconds"] > 0).all()
    # the costs really differ between points (a sweep of one repeated point would pass the above)
    assert df["cost"].nunique() == len(POINTS)
    # the client given is still usable: the sweep did not close it
    assert client.submit(sum, [1, 2], pure=False).result() == 3


def test_store_keeps_a_record_and_the_gait_of_each_point(swept, direct):
    df, store = swept
    names = sorted(p.name for p in store.iterdir())
    assert names == sorted([f"{k}.json" for k in df["key"]] + [f"{k}.npz" for k in df["key"]])
    for (_, row), (k, v, p) in zip(df.iterrows(), POINTS):
        rec = json.loads((store / f"{row['key']}.json").read_text())
        assert (rec["knee"], rec["speed"], rec["params"]) == (k, v, p)
        assert rec["cost"] == row["cost"]
        g = G.load(row["file"])          # the saved gait: the direct call's, array for array
        ref = direct[k, v, json.dumps(p)]
        assert g.knee == k and g.params == ref.params
        assert np.array_equal(g.X, ref.X) and np.array_equal(g.Gamma, ref.Gamma)
    # keys: stable (the same inputs give the same key), distinct per point and per option set
    assert df["key"].nunique() == len(POINTS)
    assert study.point_key("RK", 0.4, {}, {"degree": 4}) == study.point_key("RK", 0.1 * 4, {}, {"degree": 4})
    assert study.point_key("RK", 0.4, {}, {"degree": 4}) != study.point_key("RK", 0.4, {}, {"degree": 5})


def test_a_sweep_run_again_reads_the_store(swept, client, monkeypatch):
    df, store = swept
    before = {p.name: p.stat().st_mtime_ns for p in store.iterdir()}

    def no_work(*a, **k):
        raise AssertionError("a point was computed again")
    monkeypatch.setattr(study, "_run_point", no_work)
    again = study.gait_sweep(KNEES, SPEEDS, PARAMS, client=client, store=store, progress=False, **CHEAP)
    assert again["cached"].all()
    assert again["cost"].tolist() == df["cost"].tolist()
    assert {p.name: p.stat().st_mtime_ns for p in store.iterdir()} == before


_KILLED_SWEEP = textwrap.dedent("""
    import sys
    from biped7.study import gait_sweep
    from study_support import CHEAP
    if __name__ == "__main__":
        gait_sweep({knees!r}, {speeds!r}, {params!r}, store=sys.argv[1], n_workers=1, progress=False,
                   **CHEAP)
        print("FINISHED")
""")


def test_a_killed_sweep_resumed_computes_only_the_missing_points(tmp_path, direct, client):
    """The sweep runs in a subprocess (its own local cluster of one worker: the points finish one by
    one); SIGKILL to its process group once the store holds some but not all points. Run again, the
    sweep computes exactly the missing points, leaves the finished ones untouched, and gives the table
    of the direct calls."""
    store = tmp_path / "store"
    script = tmp_path / "sweep.py"
    script.write_text(_KILLED_SWEEP.format(knees=KNEES, speeds=SPEEDS, params=PARAMS))
    proc = subprocess.Popen([sys.executable, str(script), str(store)], env=env(), start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            if store.is_dir() and len(list(store.glob("*.json"))) >= 2:
                break
            time.sleep(0.02)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)     # the sweep and its worker processes
        except ProcessLookupError:
            pass
        out, err = proc.communicate()
    assert b"FINISHED" not in out, "the sweep finished before it could be killed"
    assert proc.returncode == -signal.SIGKILL, err.decode()[-2000:]
    kept = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in store.glob("*.json")}
    assert 2 <= len(kept) < len(POINTS)
    for text, _ in kept.values():                   # every record present is whole (atomic writes)
        json.loads(text)
    t_kill = time.time()

    df = study.gait_sweep(KNEES, SPEEDS, PARAMS, client=client, store=store, progress=False, **CHEAP)
    assert int(df["cached"].sum()) == len(kept)
    assert int((~df["cached"]).sum()) == len(POINTS) - len(kept)
    recs = {p.name: p for p in store.glob("*.json")}
    assert len(recs) == len(POINTS)
    for name, p in recs.items():
        created = json.loads(p.read_text())["created"]
        if name in kept:                            # untouched: same bytes, same time stamp
            assert (p.read_bytes(), p.stat().st_mtime_ns) == kept[name]
            assert created < t_kill
        else:
            assert created > t_kill
    assert set(df.loc[df["cached"], "key"] + ".json") == set(kept)
    _same_as_direct(df, direct)


def test_a_failing_point_is_a_row_with_its_reason(client, tmp_path):
    """An impossible speed: the row says why (the GaitInfeasible of the direct call, word for word)
    and which limit; the other point of the sweep is computed as usual."""
    fast = 2.5       # Froude number 0.7 for this robot: no gait within the limits
    ref_bad, ref_ok = direct_calls([["RK", fast, {}], ["RK", 0.4, {}]], CHEAP_STRICT, tmp_path)
    assert isinstance(ref_bad, dict), "the direct call found a gait at 2.5 m/s"
    df = study.gait_sweep("RK", [0.4, fast], client=client, progress=False, **CHEAP_STRICT)
    bad = df[df["speed"] == fast].iloc[0]
    assert not bad["feasible"] and math.isnan(bad["cost"])
    assert bad["reason"] == ref_bad["message"] and f"{fast} m/s" in bad["reason"]
    assert bad["limit"] == ref_bad["constraint"]
    good = df[df["speed"] == 0.4].iloc[0]
    if isinstance(ref_ok, dict):    # strict: the early-stopped gait may be infeasible too
        assert not good["feasible"] and good["reason"] == ref_ok["message"]
    else:
        assert good["feasible"] and good["cost"] == pytest.approx(ref_ok.cost, rel=1e-12, abs=0)


def test_an_exception_in_a_point_is_recorded_not_raised(client, tmp_path):
    """The optimiser refusing an option value: every point records the exception, the sweep ends, and
    the record is in the store (a rerun does not repeat it)."""
    with pytest.raises(ValueError) as e:
        G.optimize("CK", 0.4, method="bogus")
    df = study.gait_sweep(["CK"], [0.3, 0.4], client=client, store=tmp_path, progress=False, method="bogus")
    assert (~df["feasible"]).all()
    assert (df["reason"] == f"ValueError: {e.value}").all()
    assert len(list(tmp_path.glob("*.json"))) == 2
    again = study.gait_sweep(["CK"], [0.3, 0.4], client=client, store=tmp_path, progress=False, method="bogus")
    assert again["cached"].all()


@pytest.mark.parametrize("kw, words", [
    (dict(knees=["CK", "XK"]), "'XK'"),
    (dict(knees=[]), "knees"),
    (dict(speeds=[0.3, -0.1]), "-0.1"),
    (dict(speeds=[float("nan")]), "nan"),
    (dict(speeds=["fast"]), "'fast'"),
    (dict(params={"r1": 0.03}), "list of dicts"),
    (dict(params=[{}, "r1=0.03"]), "params[1]"),
    (dict(params=[{"r1": 0.03}, {"bogus": 1.0}]), "'bogus'"),
    (dict(params=[{"r1": float("inf")}]), "r1"),
    (dict(params=[{"r1": 0.45}]), "r1"),          # r1 >= l1: no such model
    (dict(bogus_option=3), "'bogus_option'"),
    (dict(progress_bar=True), "'progress_bar'"),
    (dict(n_workers=0), "n_workers"),
])
def test_a_bad_argument_is_a_value_error_before_any_work(kw, words, tmp_path, monkeypatch):
    def no_work(*a, **k):
        raise AssertionError("work started")
    monkeypatch.setattr(study, "_compute", no_work)
    args = dict(knees=["CK"], speeds=[0.4], params=None)
    args.update({k: kw.pop(k) for k in list(kw) if k in args})
    store = tmp_path / "store"
    with pytest.raises(ValueError) as e:
        study.gait_sweep(args["knees"], args["speeds"], args["params"], store=store, **kw)
    assert words in str(e.value)
    assert not store.exists()


def test_import_biped7_does_not_import_dask_or_pandas():
    code = "import sys, biped7, biped7.study; print(sorted(m for m in ('dask', 'distributed', 'pandas') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], env=env(), capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_points_of_another_code_version_are_reused_with_a_warning(swept, client, tmp_path, monkeypatch):
    import shutil
    df, store = swept
    copy = tmp_path / "store"
    shutil.copytree(store, copy)
    rec_path = copy / f"{df['key'][0]}.json"
    rec = json.loads(rec_path.read_text())
    assert rec["code"] == study.code_fingerprint()
    rec["code"] = "0" * 16                           # as if computed by another optimiser
    rec_path.write_text(json.dumps(rec))
    monkeypatch.setattr(study, "_run_point", None)   # nothing may be computed
    with pytest.warns(UserWarning, match="1 point"):
        again = study.gait_sweep(KNEES, SPEEDS, PARAMS, client=client, store=copy, progress=False, **CHEAP)
    assert again["cached"].all() and again["cost"].tolist() == df["cost"].tolist()
