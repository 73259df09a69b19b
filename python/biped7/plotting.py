"""Pictures of simulation results: stick figures drawn from the FMU's outputs alone, GIF animations
and standard time-series plots.

No geometry is derived here and no second binary is needed: every point of the stick figure is an
FMU output recorded in the result (hip xH, zH; knees xKneeL, zKneeL, ...; ankles xAnkleL, ...; sole
corners xHeelL, xToeL, ...; trunk CoM xCoMTrunk, zCoMTrunk; whole-body CoM xCoM, zCoM). Functions take
a result of :func:`biped7.simulate` (a structured array) or one row / output dict of it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .fmu import X_NAMES

LEFT, RIGHT, TRUNK = "tab:blue", "tab:red", "0.2"

#: the FMU outputs a drawing reads (besides xH, zH)
FIGURE_OUTPUTS = tuple(f"{a}{p}{s}" for p in ("Knee", "Ankle", "Heel", "Toe") for s in "LR" for a in "xz") \
    + ("xCoMTrunk", "zCoMTrunk", "xCoM", "zCoM")


def _point(row, name):
    try:
        return np.array([float(row["x" + name]), float(row["z" + name])])
    except (KeyError, ValueError) as e:
        raise KeyError(f"biped7.plotting: the result has no output x{name}/z{name} (an FMU built before the "
                       "kinematic outputs were added? rebuild it with ./build.sh fmu)") from e


def figure_points(row):
    """The stick figure of one result row (or output dict) as point arrays (m), from its FMU outputs.

    Returns a dict: 'left', 'right': leg polylines hip-knee-ankle (3 x 2); 'foot_left', 'foot_right':
    ankle-heel-toe-ankle (4 x 2); 'trunk': hip and the point twice the trunk CoM distance above it
    (2 x 2); 'com': the whole-body CoM (2,).
    """
    hip = np.array([float(row["xH"]), float(row["zH"])])
    out = {}
    for side, s in (("left", "L"), ("right", "R")):
        ankle = _point(row, "Ankle" + s)
        out[side] = np.array([hip, _point(row, "Knee" + s), ankle])
        out["foot_" + side] = np.array([ankle, _point(row, "Heel" + s), _point(row, "Toe" + s), ankle])
    out["trunk"] = np.array([hip, hip + 2 * (_point(row, "CoMTrunk") - hip)])
    out["com"] = _point(row, "CoM")
    return out


class StickFigure:
    """Matplotlib artists of the robot on an axes; :meth:`update` moves them to another row."""

    def __init__(self, ax, row=None, *, alpha=1.0, show_com=True, lw=3):
        self.ax = ax
        self.lines = {
            "left": ax.plot([], [], "-o", color=LEFT, lw=lw, ms=4, alpha=alpha)[0],
            "right": ax.plot([], [], "-o", color=RIGHT, lw=lw, ms=4, alpha=alpha)[0],
            "foot_left": ax.plot([], [], "-", color=LEFT, lw=lw - 1, alpha=alpha)[0],
            "foot_right": ax.plot([], [], "-", color=RIGHT, lw=lw - 1, alpha=alpha)[0],
            "trunk": ax.plot([], [], "-", color=TRUNK, lw=lw + 2, alpha=alpha, solid_capstyle="round")[0],
        }
        self.com = ax.plot([], [], "x", color="k", ms=8, mew=2, alpha=alpha)[0] if show_com else None
        if row is not None:
            self.update(row)

    def update(self, row):
        pts = figure_points(row)
        for key, line in self.lines.items():
            line.set_data(pts[key][:, 0], pts[key][:, 1])
        if self.com is not None:
            self.com.set_data([pts["com"][0]], [pts["com"][1]])
        return list(self.lines.values()) + ([self.com] if self.com is not None else [])


def _save(fig, path):
    """Write the figure as a PNG (creating the folder), close it, return the path."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _robot_axes(ax, result, title):
    """Equal-aspect x-z axes framing the whole run, with the ground line."""
    xlim, zlim = _frame_limits(result)
    ax.set_xlim(*xlim)
    ax.set_ylim(*zlim)
    ax.set_aspect("equal")
    ax.axhline(0.0, color="0.5", lw=1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    if title:
        ax.set_title(title, fontsize=10)


def _frame_limits(result, margin=0.15):
    xs, zs = [], []
    for row in result[:: max(1, len(result) // 50)]:
        pts = figure_points(row)
        for v in pts.values():
            v = np.atleast_2d(v)
            xs.append(v[:, 0])
            zs.append(v[:, 1])
    xs, zs = np.concatenate(xs), np.concatenate(zs)
    cx = 0.5 * (xs.min() + xs.max())
    half = max(0.5 * (xs.max() - xs.min()) + margin, 0.45)
    return (cx - half, cx + half), (-0.05, max(zs.max(), 1.0) + 0.1)


def draw_robot(ax, row, *, knee=None, params=None, alpha=1.0, ground=True):
    """Draw the robot of one result row on ``ax`` (returns the :class:`StickFigure`). ``knee`` and
    ``params`` are not needed (the row's outputs carry the geometry); accepted for old callers."""
    fig = StickFigure(ax, row, alpha=alpha)
    if ground:
        ax.axhline(0.0, color="0.5", lw=1)
    ax.set_aspect("equal")
    return fig


def animate(result, path, *, knee=None, params=None, fps=25, speed=1.0, title=None, dpi=80):
    """Write a GIF of the stick figure over the result (PillowWriter). ``speed`` > 1 plays faster
    than real time. Returns the path. (``knee``, ``params``: not needed, as in :func:`draw_robot`.)"""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    t = result["time"]
    frames = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-12, speed / fps))
    frames = np.clip(frames, 0, len(t) - 1)
    fig, ax = plt.subplots(figsize=(5, 5))
    _robot_axes(ax, result, title)
    ghost = StickFigure(ax, result[0], alpha=0.2, show_com=False, lw=2)
    stick = StickFigure(ax, result[0])
    label = ax.text(0.97, 0.03, "", transform=ax.transAxes, ha="right", va="bottom")

    def update(i):
        label.set_text(f"t = {t[i]:.2f} s")
        return stick.update(result[i]) + [label]

    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    del ghost
    return path


def plot_run(result, path, *, title="", foot="L", reference=None):
    """A 4-panel PNG: angles q0..q6 (deviation from ``reference``, a dict of the operating point, if
    given), torques Gamma1..Gamma6, the ground wrench of ``foot`` (Fx, Fz, My) and its centre of
    pressure against the sole's limits (xHeel, xToe). Returns the path."""
    import matplotlib.pyplot as plt
    t = result["time"]
    fig, axs = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    ax = axs[0]
    for n in X_NAMES[:7]:
        ref = reference.get(n, 0.0) if reference else 0.0
        ax.plot(t, result[n] - ref, label=n)
    ax.set_ylabel("q - q* (rad)" if reference else "q (rad)")
    ax.legend(ncol=7, fontsize=8, loc="upper right")
    ax = axs[1]
    for i in range(1, 7):
        ax.plot(t, result[f"Gamma{i}"], label=f"Gamma{i}")
    ax.set_ylabel("torque (N.m)")
    ax.legend(ncol=6, fontsize=8, loc="upper right")
    ax = axs[2]
    ax.plot(t, result["Fx" + foot], label="Fx" + foot + " (N)")
    ax.plot(t, result["Fz" + foot], label="Fz" + foot + " (N)")
    ax.plot(t, 10 * result["My" + foot], label="10 x My" + foot + " (N.m)")
    ax.set_ylabel("ground wrench")
    ax.legend(ncol=3, fontsize=8, loc="upper right")
    ax = axs[3]
    ax.plot(t, result["xCoP" + foot], label="xCoP" + foot)
    ax.plot(t, result["xHeel" + foot], "k--", lw=1, label="xHeel" + foot)
    ax.plot(t, result["xToe" + foot], "k:", lw=1, label="xToe" + foot)
    ax.plot(t, result["xCoM"], color="0.6", lw=1, label="xCoM")
    ax.set_ylabel("x (m)")
    ax.set_xlabel("time (s)")
    ax.legend(ncol=4, fontsize=8, loc="upper right")
    if title:
        axs[0].set_title(title)
    return _save(fig, path)


def snapshot(result, path, *, knee=None, params=None, times=None, title=""):
    """A PNG of stick figures at a few times (default: 6 evenly spaced), overlaid with fading.
    (``knee``, ``params``: not needed, as in :func:`draw_robot`.)"""
    import matplotlib.pyplot as plt
    t = result["time"]
    times = np.linspace(t[0], t[-1], 6) if times is None else np.asarray(times)
    fig, ax = plt.subplots(figsize=(6, 5))
    for j, ti in enumerate(times):
        i = int(np.clip(np.searchsorted(t, ti), 0, len(t) - 1))
        StickFigure(ax, result[i], alpha=0.25 + 0.75 * (j + 1) / len(times), show_com=True)
    _robot_axes(ax, result, title)
    return _save(fig, path)


def plot_contacts(result, path, *, knee, params=None, title=""):
    """A 3-panel PNG of a contact_auto run: the heights of the four sole corners, their normal forces
    (a flat foot's Fz split onto heel and toe by the statics of the sole, biped7.core), and the modes
    of both feet (mode_left/mode_right; none 0, flat 1, heel 2, toe 3) with the events (result.events,
    if any) as ticks. Returns the path."""
    import matplotlib.pyplot as plt
    from .core import Core
    core = Core(knee, params)
    t = result["time"]
    names = {0: "none", 1: "flat", 2: "heel", 3: "toe"}
    N = np.zeros((len(t), 4))
    for k, row in enumerate(result):
        X = np.array([row[n] for n in X_NAMES])
        for f, s in enumerate("LR"):
            mode = names[int(row["mode_left" if f == 0 else "mode_right"])]
            F = np.array([row["Fx" + s], row["Fz" + s], row["My" + s]])
            N[k, 2 * f:2 * f + 2] = core.corner_forces(X, f, mode, F)
    fig, axs = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    labels = ("left heel", "left toe", "right heel", "right toe")
    for c, (lab, col) in enumerate(zip(labels, ("zHeelL", "zToeL", "zHeelR", "zToeR"))):
        axs[0].plot(t, 1e3 * result[col], label=lab)
        axs[1].plot(t, N[:, c], label=lab)
    axs[0].set_ylabel("corner height (mm)")
    axs[0].axhline(0, color="0.5", lw=0.8)
    axs[0].legend(ncol=4, fontsize=8, loc="upper right")
    axs[1].set_ylabel("normal force (N)")
    axs[1].legend(ncol=4, fontsize=8, loc="upper right")
    axs[2].step(t, result["mode_left"], where="post", label="mode_left")
    axs[2].step(t, result["mode_right"] + 0.05, where="post", label="mode_right (+0.05)")
    axs[2].set_yticks([0, 1, 2, 3], ["none", "flat", "heel", "toe"])
    ev = getattr(result, "events", None)
    if ev is not None and len(ev):
        axs[2].plot(ev["time"], np.full(len(ev), -0.3), "|", color="k", ms=6, label="events")
    axs[2].set_ylabel("contact mode")
    axs[2].set_xlabel("time (s)")
    axs[2].legend(ncol=3, fontsize=8, loc="upper right")
    if title:
        axs[0].set_title(title)
    return _save(fig, path)
