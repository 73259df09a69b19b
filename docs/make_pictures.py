"""Writes the pictures of README.md that come from runs (the others: docs/draw_conventions.py,
docs/gait_cost_vs_speed.png from examples/gait_ck_vs_rk.py, docs/model_exchange.png from
examples/model_exchange.py, docs/walk_orbit.png from examples/walk_orbit.py, docs/design_sweep.png from
examples/design_sweep.py):

- docs/flagship.gif: examples/flagship_push_recovery.py (the full 3 s run);
- docs/walk.gif: the shipped RK gait at 0.4 m/s (examples/data/gait_RK_0.4.npz) walked 20 steps on the
  FMU with contact_auto, every step, played at twice real time;
- docs/walk_limit_cycle.png: the shipped CK gait at 0.4 m/s walked 20 steps (examples/walk.py's picture).

Run: .venv/bin/python docs/make_pictures.py   (about 2 minutes)
"""
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib
matplotlib.use("Agg")

from biped7 import gait as G  # noqa: E402
from biped7 import plotting  # noqa: E402

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT / "examples"))
import walk  # noqa: E402  (examples/walk.py: its limit-cycle picture)

STEPS = 20


def main():
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, str(ROOT / "examples" / "flagship_push_recovery.py"), "--out", tmp],
                       check=True, stdout=subprocess.DEVNULL)
        shutil.copy(Path(tmp) / "flagship_push_recovery.gif", DOCS / "flagship.gif")
        print(DOCS / "flagship.gif")
        for knee in ("RK", "CK"):
            g = G.load(ROOT / "examples" / "data" / f"gait_{knee}_0.4.npz")
            r = G.walk(g, STEPS)
            print(f"{knee}: walked {len(r.touchdowns)} steps in {r['time'][-1]:.1f} s")
            if knee == "RK":
                print(plotting.animate(r, DOCS / "walk.gif", fps=15, speed=2.0, dpi=70,
                                       title=f"RK 0.4 m/s, all {len(r.touchdowns)} steps on the FMU "
                                             "(contact_auto), 2x real time"))
            else:
                p = walk.plot_limit_cycle(r, g, "CK_0.4", Path(tmp))
                shutil.copy(p, DOCS / "walk_limit_cycle.png")
                print(DOCS / "walk_limit_cycle.png")


if __name__ == "__main__":
    main()
