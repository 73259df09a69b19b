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
