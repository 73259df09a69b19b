#!/usr/bin/env bash
# biped7 build entry point.
#   ./build.sh demo    venv + install + FMU + the flagship examples (push recovery, walking; pictures in out/)
#   ./build.sh test    venv + install + core library + FMU + the whole test suite
#   ./build.sh core    build/libbiped7.so: the physics core as a shared library (ctypes)
#   ./build.sh fmu     dist/Biped7.fmu
#   ./build.sh venv    only the virtualenv (.venv) with the package and its test dependencies
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)
VENV="$ROOT/.venv"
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
        echo "== installing biped7 and its dependencies into $VENV"
        "$PY" -m pip install -q --upgrade pip
        "$PY" -m pip install -q -e "python[test]"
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
    echo "== building dist/Biped7.fmu"
    "$PY" fmu_src/build_fmu.py --cc "$CC" --out dist/Biped7.fmu
}

test_all() {
    venv
    core
    if [ -f fmu_src/build_fmu.py ]; then fmu; fi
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
    venv
    core
    fmu
    echo "== running the flagship example"
    "$PY" examples/flagship_push_recovery.py
    echo "== running the walking flagship (minimum-torque gaits walked on the FMU, contact_auto)"
    "$PY" examples/walk.py --quick
}

case "${1:-}" in
    venv) venv ;;
    core) core ;;
    fmu) fmu ;;
    test) shift; test_all "$@" ;;
    demo) demo ;;
    *) echo "usage: ./build.sh demo|test|core|fmu|venv" >&2; exit 2 ;;
esac
