"""Dropped, caught, standing: the FMU decides the contacts itself (contact_auto).

The robot starts at rest 5 cm above the ground, both feet tilted toe-up by 0.05 rad. In flight a
PD holds that posture; once a foot touches, a PD with soft ankles (the feet roll flat under the
load) and the standing posture's equilibrium torques; once both feet are flat, the LQR balance of
the flat double support (biped7.lqr) takes over. The controller reads the FMU's mode_left and
mode_right outputs: nothing outside the FMU times the touchdowns.

Out: out/drop_and_stand.png (corner heights, normal forces, modes and events over time),
out/drop_and_stand_run.png (angles, torques, left wrench), out/drop_and_stand.gif, out/drop_and_stand_events.csv
(the FMU's events).
Run: .venv/bin/python examples/drop_and_stand.py [--quick] [--out DIR]   (--quick: 0.3 s instead of 1 s)
"""
import argparse
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import numpy as np  # noqa: E402

import biped7  # noqa: E402
from biped7 import plotting  # noqa: E402
from biped7.core import Core  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
KNEE = "RK"
HEIGHT, TILT, T_END = 0.05, 0.05, 1.0
STAND = dict(knee=KNEE, contact_left="flat", contact_right="flat")


def dropped_start(core):
    X, _ = core.default_state()
    X[0] = X[5] = TILT
    z, _ = core.corners(X)
    X[8] += HEIGHT - z.min()          # lowest corner (the heels) HEIGHT above the ground
    return X


class Catch:
    """Flight: PD to the dropped posture. Touching: PD to the standing posture with soft ankles, plus
    the standing equilibrium torques. Both feet flat: the LQR of the flat double support."""

    def __init__(self, core, stand, X_drop):
        X_stand = np.array([stand[n] for n in biped7.X_NAMES])
        self.th_stand = core.kinematics(X_stand)["th"]
        self.th_drop = core.kinematics(X_drop)["th"]
        self.G_eq, _ = biped7.equilibrium_torques(stand, **STAND)
        self.lqr = biped7.lqr(stand, **STAND)
        self.Kp_fly, self.Kd_fly = np.array([30, 300, 300, 300, 300, 30.]), np.array([1, 20, 20, 20, 20, 1.])
        self.Kp, self.Kd = np.array([1, 300, 300, 300, 300, 1.]), np.array([0.1, 20, 20, 20, 20, 0.1])
        self.caught_at = None

    def __call__(self, t, y):
        th = np.array([y[f"th{i}"] for i in range(1, 7)])
        dth = np.array([y[f"dth{i}"] for i in range(1, 7)])
        if self.caught_at is None and y["mode_left"] == 1 and y["mode_right"] == 1:
            self.caught_at = t
        if self.caught_at is not None:
            return self.lqr(t, y)
        if y["mode_left"] == 0 and y["mode_right"] == 0:
            return -self.Kp_fly * (th - self.th_drop) - self.Kd_fly * dth
        return self.G_eq - self.Kp * (th - self.th_stand) - self.Kd * dth


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="0.3 s instead of 1 s: the landing only (what the tests run)")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the pictures and the events (default: out/)")
    args = ap.parse_args(argv)
    out, t_end = args.out, (0.3 if args.quick else T_END)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    core = Core(KNEE)
    X_stand, _ = core.default_state()
    stand = {n: float(v) for n, v in zip(biped7.X_NAMES, X_stand)}
    X_drop = dropped_start(core)
    start = {n: float(v) for n, v in zip(biped7.X_NAMES, X_drop)}
    ctrl = Catch(core, stand, X_drop)
    res = biped7.simulate(t_end, start=start, torques=ctrl, knee=KNEE, contact_left="none",
                          contact_right="none", contact_auto=True)
    ev = res.events
    first = ev[0]
    print(f"{KNEE}: dropped from {HEIGHT * 100:g} cm with the feet tilted {TILT} rad; {len(ev)} corner events")
    t_first = res["last_event_time"][np.argmax(res["event_count"] >= 1)]
    print(f"first touchdown (the FMU's last_event_time at event_count 1): t = {t_first:.6f} s "
          f"(free fall sqrt(2h/g) = {np.sqrt(2 * HEIGHT / core.params['g']):.6f} s)")
    print(f"first event of the log's table: {first['foot']} {first['corner']} {first['what']} at "
          f"t = {first['time']:.6f} s, impulse {first['impulse']:.4f} N.s")
    print("the first events of the table:")
    for e in ev[:8]:
        print(f"  t = {e['time']:.6f} s  {e['foot']:5s} {e['corner']:4s} {e['what']:9s} impulse {e['impulse']:8.4f} N.s  "
              f"{e['mode_before']} -> {e['mode_after']}")
    rolls = ev[ev["what"] == "roll-over"]
    caught = "never" if ctrl.caught_at is None else f"from t = {ctrl.caught_at:.3f} s"
    print(f"roll-overs: {len(rolls)}; both feet flat (LQR on) {caught}")
    print(f"at t = {t_end:g} s: modes ({biped7.CONTACT_KINDS[res['mode_left'][-1]]}, "
          f"{biped7.CONTACT_KINDS[res['mode_right'][-1]]}), hip {1e3 * (res['zH'][-1] - stand['zH']):+.2f} mm from "
          f"standing, FzL = {res['FzL'][-1]:.1f} N, FzR = {res['FzR'][-1]:.1f} N, "
          f"|dq|max = {max(abs(res[n][-1]) for n in biped7.XD_NAMES):.2e}")
    print(f"lowest corner over the run: {min(res[c].min() for c in ('zHeelL', 'zToeL', 'zHeelR', 'zToeR')):.2e} m; "
          f"friction ok throughout: {bool(np.all(res['contact_ok_L']) and np.all(res['contact_ok_R']))}")
    title = f"{KNEE} dropped {HEIGHT * 100:g} cm, feet tilted {TILT} rad, contact_auto"
    files = [plotting.plot_contacts(res, out / "drop_and_stand.png", knee=KNEE, title=title),
             plotting.plot_run(res, out / "drop_and_stand_run.png", title=title, reference=stand),
             plotting.animate(res[res["time"] <= 0.6], out / "drop_and_stand.gif", knee=KNEE, speed=0.25,
                              title=title),
             out / "drop_and_stand_events.csv"]
    np.savetxt(files[-1], np.column_stack([ev["time"], ev["impulse"], ev["Ekin_before"], ev["Ekin_after"]]),
               delimiter=",", header="time,impulse,Ekin_before,Ekin_after", comments="")
    print("wrote", ", ".join(str(f) for f in files), f"({time.time() - t0:.1f} s)")


if __name__ == "__main__":
    main()
