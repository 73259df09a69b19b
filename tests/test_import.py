"""`import biped7` stays light (issue 14: it took 6 s, python-control, scipy.signal and matplotlib
imported up front): the heavy modules are imported by the functions that need them. A work bound,
not a timing: after the import, none of them is loaded; they come with the first call that uses them."""
import subprocess
import sys

HEAVY = ("control", "matplotlib", "matplotlib.pyplot", "scipy.signal", "scipy.linalg", "scipy.optimize",
         "scipy.integrate", "pandas", "dask", "sympy", "pinocchio", "fmpy", "tqdm")


def loaded_after(code):
    r = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint(' '.join(sorted(sys.modules)))"],
                       capture_output=True, text=True, check=True)
    return set(r.stdout.split())


def test_import_biped7_loads_no_heavy_module():
    mods = loaded_after("import biped7")
    assert "biped7" in mods and "biped7.gait" in mods
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))


def test_heavy_modules_come_with_their_first_use():
    """The lazy module stands in until used: linearize's control.ss and scipy.linalg.null_space load them."""
    mods = loaded_after("import biped7\nfrom biped7 import poses\n"
                        "s = poses.one_leg_stance('RK')\n"
                        "g, _ = biped7.equilibrium_torques(s, knee='RK', contact_left='flat', contact_right='none')\n"
                        "biped7.linearize(s, g, knee='RK', contact_left='flat', contact_right='none')")
    assert {"control", "scipy.linalg"} <= mods
