"""Build hook of the biped7 package (the metadata is in pyproject.toml).

``pip install ./python`` and ``pip wheel ./python`` compile the C sources of fmu_src/ with the platform's
C compiler ($CC, default cc) and put the results inside the package:

    biped7/_bin/Biped7.fmu       the FMU (fmu_src/build_fmu.py), found by biped7.fmu_path()
    biped7/_bin/libbiped7.so     the physics core alone (.dylib, .dll), found by biped7.core.library_path()

so an installed biped7 needs neither the checkout nor ./build.sh. fmu_src/ is looked for inside the
source tree first (an sdist carries a copy, see ``sdist`` below), then beside python/ in a checkout (pip
builds a local folder in place). An editable install (``pip install -e``, what ./build.sh does) builds
nothing here: it uses the checkout's build/libbiped7.so and dist/Biped7.fmu.

The wheel holds a native library, so it is tagged for this platform (py3-none-<platform>: the library
is loaded with ctypes, it does not depend on the Python version).
"""
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

try:                                    # setuptools >= 70.1 ships bdist_wheel itself
    from setuptools.command.bdist_wheel import bdist_wheel
except ImportError:                     # older setuptools: the wheel package's, if any (not for sdist)
    try:
        from wheel.bdist_wheel import bdist_wheel
    except ImportError:
        bdist_wheel = None

HERE = Path(__file__).resolve().parent
BIN = "_bin"                            # biped7/_bin/: the compiled FMU and core library


def fmu_src() -> Path:
    """fmu_src/ of the sdist (python/fmu_src) or of the checkout (python/../fmu_src)."""
    for d in (HERE / "fmu_src", HERE.parent / "fmu_src"):
        if (d / "build_fmu.py").is_file() and (d / "core").is_dir():
            return d
    sys.exit("biped7: cannot build: the C sources fmu_src/ (with build_fmu.py and core/) are neither in "
             f"{HERE} (an sdist) nor beside it in {HERE.parent} (a checkout of biped7). Build from a "
             "checkout or from an sdist made with `python -m build --sdist python`.")


class build_py_with_binaries(build_py):
    """build_py, then the FMU and the core library compiled into the package's _bin/."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        src = fmu_src()
        cc = os.environ.get("CC", "cc")
        if shutil.which(shlex.split(cc)[0]) is None:
            sys.exit(f"biped7: cannot build: no C compiler {cc!r} found (install one, e.g. gcc, or set CC)")
        out = Path(self.build_lib).resolve() / "biped7" / BIN
        scratch = Path(self.get_finalized_command("build").build_temp).resolve() / "biped7_fmu"
        cmd = [sys.executable, str(src / "build_fmu.py"), "--cc", cc, "--out", str(out / "Biped7.fmu"),
               "--build-dir", str(scratch), "--core-lib-dir", str(out)]
        if os.environ.get("CFLAGS"):
            cmd += ["--cflags", os.environ["CFLAGS"]]
        self.announce("building the FMU and the core library: " + " ".join(map(shlex.quote, cmd)), level=2)
        r = subprocess.run(cmd)
        if r.returncode != 0:
            sys.exit(f"biped7: cannot build: {src / 'build_fmu.py'} failed (exit status {r.returncode}; "
                     "its message is above)")


class sdist_with_fmu_src(sdist):
    """The sdist carries fmu_src/ (outside python/ in the checkout, so MANIFEST.in cannot name it)."""

    def make_release_tree(self, base_dir, files):
        super().make_release_tree(base_dir, files)
        target = Path(base_dir) / "fmu_src"
        if not target.exists():
            shutil.copytree(fmu_src(), target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.o", "*.so"))


class BinaryDistribution(Distribution):
    """The package carries native code (not a Python extension): install it to platlib, and make
    bdist_wheel build a platform wheel."""

    def has_ext_modules(self):
        return True


COMMANDS = {"build_py": build_py_with_binaries, "sdist": sdist_with_fmu_src}
if bdist_wheel is not None:
    class bdist_wheel_platform(bdist_wheel):
        """A platform wheel for any Python 3: ctypes loads the library, no Python ABI is involved."""

        def get_tag(self):
            return ("py3", "none", super().get_tag()[2])

    COMMANDS["bdist_wheel"] = bdist_wheel_platform

setup(distclass=BinaryDistribution, cmdclass=COMMANDS)
