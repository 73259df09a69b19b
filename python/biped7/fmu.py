"""The FMU behind the harness: where it is, one extraction per process, its variables by name,
and a thin wrapper around one fmpy ``FMU2Slave`` instance that captures the FMU's log.

Nothing here knows the physics; every number comes from the FMU's own functions.

    >>> from biped7.fmu import load, Instance
    >>> info = load()                      # dist/Biped7.fmu of this checkout, or $BIPED7_FMU
    >>> inst = Instance(info)
    >>> inst.initialize(knee='RK', contact_left='flat', contact_right='none', start={'q3': 0.3})
    >>> inst.outputs()['xCoM']
"""
from __future__ import annotations

import atexit
import ctypes
from collections.abc import Mapping
import itertools
import os
import shutil
import tempfile
import weakref
from pathlib import Path

import numpy as np

from .errors import InvalidSetupError, SimulationError

#: X = [q0..q6, xH, zH]: the generalised coordinates, in the order of the C core.
X_NAMES = ("q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH")
#: their rates, X'
XD_NAMES = tuple("d" + n for n in X_NAMES)
#: and accelerations X''
XDD_NAMES = tuple("dd" + n for n in X_NAMES)
STATE_NAMES = X_NAMES + XD_NAMES
INPUT_NAMES = tuple(f"Gamma{i}" for i in range(1, 7))
TH_NAMES = tuple(f"th{i}" for i in range(1, 7))
KNEES = ("CK", "RK")
CONTACT_KINDS = ("none", "flat", "heel", "toe")
#: parameters set through their own arguments, not through ``params``
MODE_PARAMS = ("knee", "contact_left", "contact_right")

_FALLBACK_ENUM = {"knee": {"CK": 1, "RK": 2},
                  "contact_left": {"none": 0, "flat": 1, "heel": 2, "toe": 3},
                  "contact_right": {"none": 0, "flat": 1, "heel": 2, "toe": 3}}


def default_fmu_path() -> Path:
    """``$BIPED7_FMU`` if set, else the FMU installed inside the package (``biped7/_bin/Biped7.fmu``:
    ``pip install ./python`` builds it), else ``dist/Biped7.fmu`` of this checkout
    (``python/biped7/../../dist``: an editable install; ``./build.sh fmu``)."""
    env = os.environ.get("BIPED7_FMU")
    if env:
        return Path(env).expanduser()
    installed = Path(__file__).resolve().parent / "_bin" / "Biped7.fmu"
    if installed.is_file():
        return installed
    return Path(__file__).resolve().parents[2] / "dist" / "Biped7.fmu"


def fmu_path(fmu=None) -> Path:
    """The FMU file to use: ``fmu`` if given, else :func:`default_fmu_path`; it must exist.

    ``biped7.fmu_path()`` says which FMU the harness runs (the installed one, ``$BIPED7_FMU`` or the
    checkout's); pass it to another FMI tool to simulate the same model."""
    p = Path(fmu).expanduser() if fmu is not None else default_fmu_path()
    p = p.resolve()
    if not p.is_file():
        hint = " (build it with ./build.sh fmu, or set BIPED7_FMU)" if fmu is None else ""
        raise FileNotFoundError(f"biped7: FMU not found at {p}{hint}")
    return p


class FMUInfo:
    """An extracted FMU and its variables (parsed once per process and file version).

    Attributes
    ----------
    path : Path
        The .fmu file.
    unzipdir : str
        Where it was extracted (removed at exit).
    model_description : fmpy ModelDescription
    variables : dict name -> fmpy ScalarVariable
    outputs : tuple of str
        Every variable with causality 'output', in the order of the modelDescription.
    states : tuple of str
        The outputs whose start value is the initial state (initial = 'exact').
    parameters : tuple of str
        Every variable with causality 'parameter'.
    """

    def __init__(self, path: Path, unzipdir: str):
        from fmpy import read_model_description
        self.path = path
        self.unzipdir = unzipdir
        md = read_model_description(str(path))
        if md.coSimulation is None:
            raise ValueError(f"biped7: {path} is not a Co-Simulation FMU")
        self.model_description = md
        self.model_identifier = md.coSimulation.modelIdentifier
        self.guid = md.guid
        self.variables = {v.name: v for v in md.modelVariables}
        self.outputs = tuple(v.name for v in md.modelVariables if v.causality == "output")
        self.states = tuple(v.name for v in md.modelVariables
                            if v.causality == "output" and v.initial == "exact")
        if not self.states:     # an FMU that does not mark its states: the documented list
            self.states = tuple(n for n in STATE_NAMES if n in self.variables)
        self.parameters = tuple(v.name for v in md.modelVariables if v.causality == "parameter")
        self.inputs = tuple(v.name for v in md.modelVariables if v.causality == "input")
        missing = [n for n in STATE_NAMES + XDD_NAMES + INPUT_NAMES + MODE_PARAMS
                   if n not in self.variables]
        if missing:
            raise ValueError(f"biped7: {path} lacks the variables {', '.join(missing)} of the biped7 interface (README.md, 'Every variable')")
        self.enums = {}
        for name in MODE_PARAMS:
            v = self.variables[name]
            items = getattr(getattr(v, "declaredType", None), "items", None) or []
            self.enums[name] = ({it.name: int(it.value) for it in items} if items
                                else dict(_FALLBACK_ENUM[name]))
        self.output_kind = {n: self.variables[n].type for n in self.outputs}

    def vr(self, name):
        return self.variables[name].valueReference

    def default(self, name):
        """The start value of a variable as a float (None if it has none)."""
        s = self.variables[name].start
        if s is None:
            return None
        if isinstance(s, str):
            if s.lower() in ("true", "false"):
                return float(s.lower() == "true")
            try:
                return float(s)
            except ValueError:
                return None
        return float(s)

    def enum_value(self, param, label):
        return self.enums[param][label]


_cache: dict = {}


def _cleanup():
    for info in _cache.values():
        shutil.rmtree(info.unzipdir, ignore_errors=True)


atexit.register(_cleanup)


def load(fmu=None) -> FMUInfo:
    """The :class:`FMUInfo` of ``fmu`` (default: :func:`default_fmu_path`), extracted once per process
    and file version (a rebuilt FMU with a new modification time is extracted again)."""
    from fmpy import extract
    p = fmu_path(fmu)
    st = p.stat()
    key = (str(p), st.st_mtime_ns, st.st_size)
    info = _cache.get(key)
    if info is None:
        unzipdir = extract(str(p), tempfile.mkdtemp(prefix="biped7_fmu_"))
        info = FMUInfo(p, unzipdir)
        _cache[key] = info
    return info


# One logger for all instances, alive for the whole process, which dispatches each message to its
# instance through the componentEnvironment pointer the FMU passes back (an instance number here).
# fmpy's logger proxy (fmpy.logging.addLoggerProxy, a C function that formats printf-style messages)
# is not used: it keeps ONE process-wide pointer to the last Python logger registered, so with it our
# instances' messages went wherever the process's latest fmpy.simulate_fmu(logger=...) pointed it (a
# freed callback: a crash), and fmpy's own default logger printed them. This FMU formats its messages
# itself and passes them as a format without arguments ('%' escaped as '%%').
_instances = weakref.WeakValueDictionary()
_numbers = itertools.count(1)


def _dispatch(env, instance_name, status, category, message):
    inst = _instances.get(int(env or 0))
    if inst is not None:
        inst._logger(status, category, message)


_logger_callback = None


def _shared_logger():
    global _logger_callback
    if _logger_callback is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE
        _logger_callback = fmi2CallbackLoggerTYPE(_dispatch)
    return _logger_callback


class OutputView(Mapping):
    """The FMU's outputs at one communication point, name -> value (Real: float, Boolean: bool,
    Integer: int), read-only: a dict's reading interface over arrays read once, without building a
    dict of ~130 entries at every step of a feedback law. Each view holds its own copy of the values
    (it stays valid after the step); :meth:`copy` gives a plain dict."""

    __slots__ = ("_index", "_arrays", "_gather")

    def __init__(self, index, gather, real, boolean, integer):
        self._index = index        # name -> (0 Real / 1 Boolean / 2 Integer, position)
        self._gather = gather      # cache shared by the views of one instance: names -> positions
        self._arrays = (real, boolean, integer)

    def __getitem__(self, name):
        kind, j = self._index[name]
        v = self._arrays[kind][j]
        return float(v) if kind == 0 else (bool(v) if kind == 1 else int(v))

    def array(self, names):
        """The Real outputs ``names`` (a tuple) as a new float array, in that order (one gather)."""
        idx = self._gather.get(names)
        if idx is None:
            bad = [n for n in names if self._index[n][0] != 0]
            if bad:
                raise KeyError(f"OutputView.array: only Real outputs, not {bad}")
            idx = self._gather[names] = np.array([self._index[n][1] for n in names])
        return self._arrays[0][idx]

    def __iter__(self):
        return iter(self._index)

    def __len__(self):
        return len(self._index)

    def __contains__(self, name):
        return name in self._index

    def copy(self):
        """A plain dict of the current values."""
        return dict(self.items())

    def __repr__(self):
        return f"OutputView({len(self)} outputs)"


class Instance:
    """One ``FMU2Slave`` of the biped FMU with its log captured.

    The log (``self.log``: a list of (status, category, message)) is filled by the FMU's logger
    callback; a failed FMI call raises :class:`biped7.SimulationError` whose reason is what the FMU
    logged during that call. :meth:`initialize` may be called again at any time: the instance is
    reset first, so one instance serves many runs (probes of :func:`biped7.linearize`).
    """

    def __init__(self, info: FMUInfo):
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions)
        from fmpy import calloc, free
        self.info = info
        self.log = []
        self.time = 0.0
        self.number = next(_numbers)
        _instances[self.number] = self
        cb = fmi2CallbackFunctions()
        cb.logger = _shared_logger()
        cb.componentEnvironment = self.number
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb
        self.fmu = FMU2Slave(guid=info.guid, unzipDirectory=info.unzipdir,
                             modelIdentifier=info.model_identifier, instanceName=f"biped7_{self.number}")
        self._call("fmi2Instantiate", self.fmu.instantiate, callbacks=cb, loggingOn=True)
        self._fresh = True
        self._alive = True
        # value references, grouped by type
        self._out_real = [n for n in info.outputs if info.output_kind[n] == "Real"]
        self._out_bool = [n for n in info.outputs if info.output_kind[n] == "Boolean"]
        self._out_int = [n for n in info.outputs if info.output_kind[n] in ("Integer", "Enumeration")]
        self._vr_real = [info.vr(n) for n in self._out_real]
        self._vr_bool = [info.vr(n) for n in self._out_bool]
        self._vr_int = [info.vr(n) for n in self._out_int]
        self._vr_inputs = [info.vr(n) for n in INPUT_NAMES]
        self._vr_contacts = [info.vr("contact_left"), info.vr("contact_right")]
        self._bind_fast_calls()
        self._view_index = None

    def _bind_fast_calls(self):
        """The calls of every communication step go straight to the FMU's ctypes functions with
        value-reference arrays and value buffers made once (fmpy's wrappers convert lists each call:
        ~30 us of a ~40 us step). Errors are raised exactly as :meth:`_call` raises them."""
        from ctypes import POINTER, c_double, c_int, c_uint
        fns = self.fmu._functions
        self._c_get_real, self._c_get_int = fns["fmi2GetReal"], fns["fmi2GetInteger"]
        self._c_get_bool, self._c_set_real = fns["fmi2GetBoolean"], fns["fmi2SetReal"]
        self._c_do_step = fns["fmi2DoStep"]

        def vrs(v):
            return (c_uint * max(len(v), 1))(*v)
        self._cvr_real, self._cvr_bool = vrs(self._vr_real), vrs(self._vr_bool)
        self._cvr_int, self._cvr_inputs = vrs(self._vr_int), vrs(self._vr_inputs)
        self._buf_real = np.zeros(len(self._vr_real))
        self._buf_bool = np.zeros(max(len(self._vr_bool), 1), dtype=np.int32)
        self._buf_int = np.zeros(max(len(self._vr_int), 1), dtype=np.int32)
        self._buf_inputs = np.zeros(6)
        self._p_real = self._buf_real.ctypes.data_as(POINTER(c_double))
        self._p_bool = self._buf_bool.ctypes.data_as(POINTER(c_int))
        self._p_int = self._buf_int.ctypes.data_as(POINTER(c_int))
        self._p_inputs = self._buf_inputs.ctypes.data_as(POINTER(c_double))

    def _check_status(self, what, status, mark):
        if status > 1:   # fmi2Discard, fmi2Error, fmi2Fatal
            raise self._error(what, mark, status)

    # ---- log -----------------------------------------------------------------------------
    def _logger(self, status, category, message):
        def s(b):
            return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)
        self.log.append((int(status), s(category), s(message).replace("%%", "%")))

    def messages(self, since=0, min_status=0):
        """The logged messages from index ``since`` with status >= ``min_status``."""
        return [m for st, _, m in self.log[since:] if st >= min_status]

    def _call(self, what, fn, *args, **kwargs):
        from fmpy.fmi1 import FMICallException
        mark = len(self.log)
        try:
            return fn(*args, **kwargs)
        except FMICallException as e:
            raise self._error(what, mark, e.status) from None
        except Exception as e:   # fmpy raises a plain Exception when instantiation fails
            if what == "fmi2Instantiate":
                raise self._error(what, mark, 3, str(e)) from None
            raise

    def _error(self, what, mark, status, extra=""):
        bad = self.messages(mark, min_status=2) or self.messages(mark) or self.messages(0, 2)
        reason = "; ".join(bad) if bad else (extra or "the FMU logged no reason")
        return SimulationError(reason, function=what, status=status, time=self.time,
                               log=list(self.log))

    # ---- life cycle ------------------------------------------------------------------------
    def initialize(self, *, knee, contact_left, contact_right, start=None, params=None, inputs=None,
                   t0=0.0):
        """(Re)start: reset, set the knee, contacts, parameters, start values and inputs, run the
        FMU's initialisation (which projects the start onto the contacts). Arguments are assumed
        validated (see :mod:`biped7._check`)."""
        if not self._fresh:
            try:
                self._call("fmi2Reset", self.fmu.reset)
            except SimulationError:
                self._reinstantiate()
        self._fresh = False
        self.log = []           # one run's messages (a probe instance is reinitialised many times)
        self.time = t0
        info = self.info
        self._call("fmi2SetupExperiment", self.fmu.setupExperiment, startTime=t0)
        ints = {"knee": info.enum_value("knee", knee),
                "contact_left": info.enum_value("contact_left", contact_left),
                "contact_right": info.enum_value("contact_right", contact_right)}
        try:
            self._call("fmi2SetInteger", self.fmu.setInteger, [info.vr(n) for n in ints], list(ints.values()))
            values = dict(params or {})
            values.update(start or {})
            self.set_values(values)
            if inputs is not None:
                self.set_inputs(inputs)
            self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)
            self._call("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)
        except SimulationError as e:
            raise InvalidSetupError(e.reason, function=e.function, status=e.status, time=e.time,
                                    log=e.log) from None

    def _reinstantiate(self):
        try:
            self.fmu.freeInstance()
        except Exception:
            pass
        self._call("fmi2Instantiate", self.fmu.instantiate, callbacks=self._callbacks, loggingOn=True)

    def set_values(self, values):
        """Set variables by name (Real, Integer/Enumeration, Boolean), grouped by type."""
        groups = {"Real": ([], []), "Integer": ([], []), "Boolean": ([], [])}
        for n, v in values.items():
            t = self.info.variables[n].type
            t = "Integer" if t == "Enumeration" else t
            groups[t][0].append(self.info.vr(n))
            groups[t][1].append(v)
        if groups["Real"][0]:
            self._call("fmi2SetReal", self.fmu.setReal, groups["Real"][0], [float(v) for v in groups["Real"][1]])
        if groups["Integer"][0]:
            self._call("fmi2SetInteger", self.fmu.setInteger, groups["Integer"][0],
                       [int(v) for v in groups["Integer"][1]])
        if groups["Boolean"][0]:
            self._call("fmi2SetBoolean", self.fmu.setBoolean, groups["Boolean"][0],
                       [bool(v) for v in groups["Boolean"][1]])

    def set_inputs(self, gamma):
        """Gamma1..Gamma6 (N.m), held over the next step."""
        self._buf_inputs[:] = gamma
        mark = len(self.log)
        self._check_status("fmi2SetReal", self._c_set_real(self.fmu.component, self._cvr_inputs, 6, self._p_inputs),
                           mark)

    def set_contacts(self, contact_left, contact_right):
        """Mode switch at the current communication point (tunable parameters)."""
        info = self.info
        self._call("fmi2SetInteger", self.fmu.setInteger, self._vr_contacts,
                   [info.enum_value("contact_left", contact_left),
                    info.enum_value("contact_right", contact_right)])

    def do_step(self, t, h):
        mark = len(self.log)
        self._check_status("fmi2DoStep", self._c_do_step(self.fmu.component, t, h, 1), mark)
        self.time = t + h

    def real_outputs(self, out=None):
        """The Real outputs (``self._out_real`` order) as a float array (written into ``out`` if given)."""
        mark = len(self.log)
        self._check_status("fmi2GetReal", self._c_get_real(self.fmu.component, self._cvr_real, len(self._vr_real),
                                                           self._p_real), mark)
        if out is None:
            return self._buf_real.copy()
        out[:] = self._buf_real
        return out

    def other_outputs(self):
        """(Boolean outputs, Integer outputs) as int32 arrays (views of reused buffers: copy to keep)."""
        mark = len(self.log)
        fmu = self.fmu
        if self._vr_bool:
            self._check_status("fmi2GetBoolean", self._c_get_bool(fmu.component, self._cvr_bool, len(self._vr_bool),
                                                                  self._p_bool), mark)
        if self._vr_int:
            self._check_status("fmi2GetInteger", self._c_get_int(fmu.component, self._cvr_int, len(self._vr_int),
                                                                 self._p_int), mark)
        return self._buf_bool[:len(self._vr_bool)], self._buf_int[:len(self._vr_int)]

    def output_view(self):
        """Every output at the current time as a read-only :class:`OutputView` (a mapping name ->
        value, float/bool/int): what a feedback law gets at every step."""
        if self._view_index is None:
            index = {n: (0, j) for j, n in enumerate(self._out_real)}
            index.update({n: (1, j) for j, n in enumerate(self._out_bool)})
            index.update({n: (2, j) for j, n in enumerate(self._out_int)})
            self._view_index, self._view_gather = index, {}
        real = self.real_outputs()
        b, i = self.other_outputs()
        return OutputView(self._view_index, self._view_gather, real, b.copy(), i.copy())

    def outputs(self):
        """Every output at the current time, as a dict name -> value (float, bool or int)."""
        y = dict(zip(self._out_real, self.real_outputs().tolist()))
        b, i = self.other_outputs()
        y.update(zip(self._out_bool, (v != 0 for v in b.tolist())))
        y.update(zip(self._out_int, i.tolist()))
        return y

    def get_real(self, names):
        return np.array(self._call("fmi2GetReal", self.fmu.getReal, [self.info.vr(n) for n in names]),
                        dtype=float)

    def free(self):
        """Terminate and free the instance (errors ignored)."""
        if not self._alive:
            return
        self._alive = False
        for fn in (self.fmu.terminate, self.fmu.freeInstance):
            try:
                fn()
            except Exception:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()


_probe_instances: dict = {}


def probe_instance(info: FMUInfo) -> Instance:
    """A cached :class:`Instance` of ``info`` for many short probes (reset + initialise each time)."""
    key = (str(info.path), info.unzipdir)
    inst = _probe_instances.get(key)
    if inst is None or not inst._alive:
        inst = Instance(info)
        _probe_instances[key] = inst
    return inst
