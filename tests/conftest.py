"""Shared pytest set-up: make the package in python/ importable without installing it.
Keep additions small: every test file shares this conftest."""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "python") not in sys.path:
    sys.path.insert(0, str(ROOT / "python"))


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def built_fmu():
    """The FMU the harness tests run: missing is a failure, not a skip (./build.sh test builds it)."""
    from biped7.fmu import default_fmu_path
    path = default_fmu_path()
    assert path.is_file(), f"FMU not built ({path}): run ./build.sh fmu"
    return path


def missing_tool(reason):
    """A check tool (sanitizer runtime, valgrind) is missing: in CI (CI set, as .ci/run runs) that is a
    failure, since the check would silently vanish there; on a developer's machine a visible skip."""
    import os
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI must run this check)")
    pytest.skip(reason)


_FMPY_DEFAULT_LOGGER = []


@pytest.fixture(autouse=True)
def _fmpy_default_logger_restored():
    """fmpy (0.3.32) formats an FMU's printf-style messages through one process-wide pointer to a Python
    logger (fmpy.logging.addLoggerProxy, which puts its C proxy in the callbacks and keeps the Python
    logger in that pointer): simulate_fmu(logger=f) points it at f's ctypes callback and frees that
    callback when it returns, so a later simulate_fmu without a logger (fmpy's default callbacks, whose
    logger is the proxy) crashes on the FMU's first message. After each test the pointer goes back to
    fmpy's default logger (kept alive here)."""
    yield
    if "fmpy.fmi2" in sys.modules:
        import ctypes
        from fmpy.fmi2 import defaultCallbacks, fmi2CallbackLoggerTYPE, printLogMessage
        from fmpy.logging import addLoggerProxy
        if not _FMPY_DEFAULT_LOGGER:
            _FMPY_DEFAULT_LOGGER.append(fmi2CallbackLoggerTYPE(printLogMessage))
        defaultCallbacks.logger = _FMPY_DEFAULT_LOGGER[0]
        addLoggerProxy(ctypes.byref(defaultCallbacks))
