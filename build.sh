#!/usr/bin/env bash
# biped7 build entry point.
#   ./build.sh demo    venv + core library + FMU + the flagship examples (push recovery, walking; pictures in out/)
#   ./build.sh test    venv with the test extras + core library + FMU + the whole test suite
#   ./build.sh core    build/libbiped7.so: the physics core as a shared library (ctypes)
#   ./build.sh fmu     dist/Biped7.fmu and build/libbiped7.so: everything the harness (import biped7) runs on
#   ./build.sh venv    only the virtualenv (.venv) with the package and its runtime dependencies
#   ./build.sh venv-test   the same plus the test extras (Pinocchio, sympy, libcosimpy, ecospy: about 1 GB)
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)
VENV="${BIPED7_VENV:-$ROOT/.venv}"   # BIPED7_VENV: another virtualenv (the tests build a copy with theirs)
PY="$VENV/bin/python"
CC=${CC:-cc}
CFLAGS=${CFLAGS:-"-std=c99 -O2 -Wall -Wextra -pedantic"}
CORE_SRC=$(echo fmu_src/core/*.c)   # the physics core: every C file of fmu_src/core/

venv() {
    if [ ! -x "$PY" ]; then
        echo "== creating $VENV"
        python3 -m venv "$VENV"
    fi
    # Install only when pyproject.toml changed since the last install (the stamp records it).
    local stamp="$VENV/.biped7-installed"
    if [ ! -f "$stamp" ] || [ python/pyproject.toml -nt "$stamp" ]; then
        echo "== installing biped7 and its runtime dependencies into $VENV (numpy, scipy, fmpy, python-control,"
        echo "   matplotlib, tqdm, pillow, cyipopt-wheels (IPOPT), dask[distributed], pandas; a minute or two the first time)"
        # pip >= 21.3 for an editable install from pyproject.toml (an older bundled pip is upgraded);
        # --no-compile: the modules used are byte-compiled when first imported, instead of all of scipy
        # and matplotlib up front
        "$PY" -m pip install -q "pip>=21.3"
        "$PY" -m pip install -q --no-compile -e python
        touch "$stamp"
    fi
}

venv_test() {
    venv
    local stamp="$VENV/.biped7-test-installed"
    if [ ! -f "$stamp" ] || [ python/pyproject.toml -nt "$stamp" ]; then
        echo "== installing the test extras into $VENV (pytest, Pinocchio, sympy, libcosimpy, ecospy; a few minutes"
        echo "   the first time)"
        "$PY" -m pip install -q --no-compile -e "python[test]"
        touch "$stamp"
    fi
}

core() {
    mkdir -p build
    echo "== building build/libbiped7.so"
    # shellcheck disable=SC2086
    $CC $CFLAGS -fPIC -shared -o build/libbiped7.so $CORE_SRC -lm
}

fmu() {
    venv
    core        # the harness needs both: the FMU for the physics, the core library for the gaits
    echo "== building dist/Biped7.fmu"
    "$PY" fmu_src/build_fmu.py --cc "$CC" --out dist/Biped7.fmu
}

test_all() {
    venv_test
    fmu
    echo "== running the tests"
    set +e
    "$PY" -m pytest -q tests "$@"
    local rc=$?
    set -e
    if [ $rc -eq 5 ]; then
        echo "pytest collected no tests: failing" >&2
        exit 1
    fi
    exit $rc
}

demo() {
    echo "== biped7 demo: set-up (virtualenv with the runtime dependencies, about a minute the first time;"
    echo "   core and FMU, about 20 s), push recovery (about 15 s), walking (about 20 s); pictures in out/"
    local t0=$SECONDS
    venv
    fmu
    echo "   (set-up: $((SECONDS - t0)) s)"
    echo "== 1/2 push recovery on one foot: LQR on the FMU, 3 s after a trunk push (examples/flagship_push_recovery.py)"
    local t1=$SECONDS
    "$PY" examples/flagship_push_recovery.py
    echo "   (push recovery: $((SECONDS - t1)) s)"
    echo "== 2/2 walking: the shipped minimum-torque gaits (CK, RK, 0.4 m/s) walked 6 steps each on the FMU with"
    echo "   contact_auto (examples/walk.py --quick; the full study, about 10 minutes: .venv/bin/python examples/walk.py)"
    "$PY" examples/walk.py --quick
    echo "== demo done in $((SECONDS - t0)) s; pictures in out/"
}

case "${1:-}" in
    venv) venv ;;
    venv-test) venv_test ;;
    core) core ;;
    fmu) fmu ;;
    test) shift; test_all "$@" ;;
    demo) demo ;;
    *) echo "usage: ./build.sh demo|test|core|fmu|venv|venv-test" >&2; exit 2 ;;
esac
