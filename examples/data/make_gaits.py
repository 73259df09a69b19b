"""Writes the gaits shipped with the examples: the minimum-torque CK and RK gaits at 0.4 m/s of
biped7.gait.optimize (default limits and parameters), as gait_CK_0.4.npz and gait_RK_0.4.npz beside
this file (Gait.save; biped7.gait.load reads them). examples/walk.py --quick walks them instead of
optimising. Takes 1-3 minutes per gait on 2 cores.

Run: .venv/bin/python examples/data/make_gaits.py
"""
from pathlib import Path

from biped7 import gait

HERE = Path(__file__).resolve().parent


def main():
    for knee in ("CK", "RK"):
        g = gait.optimize(knee, 0.4)
        print(g.summary(), f"[{g.solve_time:.0f} s]", flush=True)
        print("  wrote", g.save(HERE / f"gait_{knee}_0.4.npz"))


if __name__ == "__main__":
    main()
