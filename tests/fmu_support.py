"""Shared helpers of the FMU tests (tests/test_fmu_*.py): the FMU (built if older than its
sources), one extracted copy per session, an FMU2Slave wrapper addressing variables by name and
capturing the log, consistent start poses from the core binding."""
from __future__ import annotations

import atexit
import functools
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FMU = ROOT / "dist" / "Biped7.fmu"
FMU_SRC = ROOT / "fmu_src"
CORE_LIB = ROOT / "build" / "libbiped7.so"
CONTACTS = {"none": 0, "flat": 1, "heel": 2, "toe": 3}
KNEES = {"CK": 1, "RK": 2}
X_NAMES = ["q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH"]
XD_NAMES = ["d" + n for n in X_NAMES]
XDD_NAMES = ["dd" + n for n in X_NAMES]
F_NAMES = ["FxL", "FzL", "MyL", "FxR", "FzR", "MyR"]
TH_NAMES = [f"th{i}" for i in range(1, 7)]
DTH_NAMES = [f"dth{i}" for i in range(1, 7)]
GAMMA = [f"Gamma{i}" for i in range(1, 7)]


def _newest_source() -> float:
    files = [p for p in FMU_SRC.rglob("*") if p.suffix in (".c", ".h", ".py", ".md")]
    return max(p.stat().st_mtime for p in files)


@functools.lru_cache(maxsize=None)
def fmu_path() -> Path:
    """dist/Biped7.fmu, rebuilt with ./build.sh fmu if it is missing or older than fmu_src/."""
    if not FMU.exists() or FMU.stat().st_mtime < _newest_source():
        subprocess.run([str(ROOT / "build.sh"), "fmu"], check=True, cwd=ROOT)
    return FMU


@functools.lru_cache(maxsize=None)
def core_lib() -> Path:
    """build/libbiped7.so (the ctypes binding's library), built if older than the core."""
    core = list((FMU_SRC / "core").glob("*.[ch]"))
    if not CORE_LIB.exists() or CORE_LIB.stat().st_mtime < max(p.stat().st_mtime for p in core):
        subprocess.run([str(ROOT / "build.sh"), "core"], check=True, cwd=ROOT)
    return CORE_LIB


@functools.lru_cache(maxsize=None)
def extracted() -> Path:
    """One extracted copy of the FMU for the whole session (removed at exit)."""
    from fmpy import extract

    d = Path(tempfile.mkdtemp(prefix="biped7_fmu_"))
    atexit.register(shutil.rmtree, d, ignore_errors=True)
    extract(str(fmu_path()), str(d))
    return d


@functools.lru_cache(maxsize=None)
def model_description():
    from fmpy import read_model_description

    return read_model_description(str(fmu_path()))


@functools.lru_cache(maxsize=None)
def vr_of() -> dict:
    return {v.name: v.valueReference for v in model_description().modelVariables}


def core(knee="RK", params=None):
    core_lib()
    from biped7.core import Core

    return Core(knee, params)


# ---- the FMU as an object ---------------------------------------------------------------
class Slave:
    """An instance of the FMU with variables by name and the log captured in self.log
    (a list of (instance name, status, category, message))."""

    def __init__(self, name="biped", unzipdir=None, logging=True):
        from fmpy.fmi2 import FMU2Slave

        md = model_description()
        self._callbacks()
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir or extracted()),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._cb, loggingOn=logging)
        self.t = 0.0

    def _callbacks(self):
        """self.vr, self.types, self.log and the callbacks (self._cb) that capture the log."""
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE, calloc, free)

        md = model_description()
        self.vr = vr_of()
        self.types = {v.name: v.type for v in md.modelVariables}
        self.log = []

        # The FMU formats its messages itself and passes them with '%' escaped as '%%' (the
        # message is a printf format); no varargs follow. So no fmpy logger proxy is needed (its
        # single process-wide pointer would mix the logs of concurrent instances).
        def logger(env, instance, status, category, message):
            self.log.append((instance.decode(), status, category.decode(), message.decode().replace("%%", "%")))

        self._cb = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(logger)
        self._cb.logger = self._logger
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    # values by name
    def set(self, **values):
        for name, value in values.items():
            t = self.types[name]
            if t == "Real":
                self.fmu.setReal([self.vr[name]], [float(value)])
            elif t in ("Integer", "Enumeration"):
                if isinstance(value, str):
                    value = CONTACTS[value] if value in CONTACTS else KNEES[value]
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setBoolean([self.vr[name]], [bool(value)])

    def real(self, *names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def get(self, name):
        t = self.types[name]
        if t == "Real":
            return self.fmu.getReal([self.vr[name]])[0]
        if t in ("Integer", "Enumeration"):
            return self.fmu.getInteger([self.vr[name]])[0]
        return bool(self.fmu.getBoolean([self.vr[name]])[0])

    def start(self, start=None, params=None, t0=0.0, **kw):
        """setupExperiment, start values / parameters, initialisation."""
        self.fmu.setupExperiment(startTime=t0)
        self.set(**(params or {}), **kw)
        self.fmu.enterInitializationMode()
        self.set(**(start or {}))
        self.fmu.exitInitializationMode()
        self.t = t0
        return self

    def step(self, h=1e-3):
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def state(self):
        return np.concatenate([self.real(*X_NAMES), self.real(*XD_NAMES)])

    def errors(self):
        return [m for (_, s, _, m) in self.log if s >= 3]

    def warnings(self):
        return [m for (_, s, _, m) in self.log if s == 1]

    def free(self):
        self.fmu.freeInstance()


def start_dict(X, Xd=None):
    d = {n: float(v) for n, v in zip(X_NAMES, X)}
    if Xd is not None:
        d.update({n: float(v) for n, v in zip(XD_NAMES, Xd)})
    return d


def consistent_start(c, left, right, foot_angle=0.3):
    """X of the default pose with the feet turned for heel (toe up) or toe (heel up) contacts,
    projected (core.project_position) so that every active contact point is on the ground."""
    X, _ = c.default_state()
    for i, kind in ((0, left), (5, right)):
        X[i] = {"none": 0.0, "flat": 0.0, "heel": foot_angle, "toe": -foot_angle}[kind]
    anchors = []
    for foot, kind in (("left", left), ("right", right)):
        if kind == "none":
            anchors.append(0.0)
        else:
            _, _, cval = c.contact_rows(foot, kind, X)
            anchors.append(cval[0])
    if left == "none" and right == "none":
        return X
    return c.project_position(X, left, right, tuple(anchors))
