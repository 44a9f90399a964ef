"""Figures and animations of run files (matplotlib, Agg: no display needed).

Conventions shared by every figure, so they read alike: colour tells the robot (robot 1
starts at x = -10 m), line style tells the formulation (the paper's solid / dashed / dotted),
and every axis carries its unit. Functions take runs as read by `results.read_run` and write
one file; they return its path.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Rectangle  # noqa: E402

from .results import Run  # noqa: E402
from .formulations import NAMES as FORMULATIONS  # noqa: E402

NAMES = {name: f"F{number} {name}" for number, name in enumerate(FORMULATIONS, 1)}
STYLES = dict(zip(FORMULATIONS, ["-", "--", ":", "-."]))
WIDTHS = dict(zip(FORMULATIONS, [1.3, 1.3, 2.6, 1.3]))
"""F3 dotted and wider: in the symmetric case it lies exactly on F2 and must stay visible."""
END_MARKERS = dict(zip(FORMULATIONS, ["x", "+", "^", "v"]))
ROBOT_COLOURS = ("tab:blue", "tab:red")
RUN_COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]
DPI = 110


def formulation_of(run: Run) -> str:
    return run.attrs["formulation"]


def run_label(run: Run) -> str:
    """A legend entry from the file itself: formulation, backend, zeta and omega."""
    p = run.parameters
    return f"{NAMES[formulation_of(run)]}, {run.attrs['backend']}, ζ = {p['zeta']:g}, ω = {p['omega']:.4g} rad/s"


def buffer_outline(center, half_size, shape: str, **style) -> Patch:
    """The buffer around a robot: a circle of radius r (norm-based) or an r_x x r_y rectangle."""
    if shape == "circle":
        return Circle(center, half_size[0], fill=False, **style)
    return Rectangle((center[0] - half_size[0], center[1] - half_size[1]), 2 * half_size[0],
                     2 * half_size[1], fill=False, **style)


def _line(formulation: str) -> dict:
    return {"ls": STYLES[formulation], "lw": WIDTHS[formulation]}


def _robot_curves(ax: Axes, run: Run, series: np.ndarray) -> None:
    """One curve per robot: series has shape (n, N)."""
    for i in range(series.shape[1]):
        ax.plot(run.time, series[:, i], color=ROBOT_COLOURS[i % 2], **_line(formulation_of(run)))


def _key(formulations: Sequence[str], n_robots: int = 2) -> list[Line2D]:
    """Formulations by line style, robots by colour: the key every comparison panel shares."""
    handles = [Line2D([], [], color="k", label=NAMES[f], **_line(f)) for f in formulations]
    return handles + [Line2D([], [], color=ROBOT_COLOURS[i], label=f"robot {i + 1}"
                             + (" (starts at x < 0)" if i == 0 else "")) for i in range(n_robots)]


def _trajectories(ax: Axes, runs: Sequence[Run], marker_of, colour_of) -> None:
    """Paths in the plane, buffers at t = 0 (dash-dot), start squares and end markers."""
    for k, run in enumerate(runs):
        shape = run.parameters["buffer_shape"]
        for i in range(run.position.shape[1]):
            path = run.position[:, i]
            ax.plot(path[:, 0], path[:, 1], color=colour_of(k, i), **_line(formulation_of(run)))
            ax.plot(*path[0], "s", color=colour_of(k, i), mfc="none")
            ax.plot(*path[-1], marker_of(run), color=colour_of(k, i), ms=8)
            ax.add_patch(buffer_outline(path[0], run.parameters["buffer"][i], shape, ls="-.", lw=0.8,
                                        ec=colour_of(k, i), alpha=0.6))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x [m]", ylabel="y [m]")


def comparison_figure(runs: Sequence[Run], title: str, out: Path) -> Path:
    """Figures 1 and 4: the formulations side by side at one zeta, eight panels (a)-(h)."""
    fig, axes = plt.subplots(4, 2, figsize=(11, 13))
    a = axes.ravel()
    _trajectories(a[0], runs, lambda run: END_MARKERS[formulation_of(run)], lambda k, i: ROBOT_COLOURS[i % 2])
    a[0].set_title("(a) trajectories; □ start, end markers ×, +, △ (F1, F2, F3);\n"
                   "dash-dot: buffers at t = 0", fontsize=9)
    for run in runs:
        a[1].plot(run.time, run.energy, color="k", **_line(formulation_of(run)))
        for panel, series in zip(a[2:], (run.control_force[..., 0], run.control_force[..., 1],
                                         run.position[..., 0], run.position[..., 1],
                                         run.velocity[..., 0], run.velocity[..., 1])):
            _robot_curves(panel, run, series)
    labels = [("(b) work done by the control forces", "energy [J]"),
              ("(c) control force along x", "f_c,x [N]"), ("(d) control force along y", "f_c,y [N]"),
              ("(e) position along x", "x [m]"), ("(f) position along y", "y [m]"),
              ("(g) velocity along x", "v_x [m/s]"), ("(h) velocity along y", "v_y [m/s]")]
    for panel, (name, unit) in zip(a[1:], labels):
        panel.set(title=name, xlabel="time [s]", ylabel=unit)
        panel.grid(alpha=0.3)
    key = _key([formulation_of(run) for run in runs])
    fig.legend(handles=key, loc="upper center", ncol=len(key), fontsize=8, bbox_to_anchor=(0.5, 0.965))
    return _save(fig, title, out, top=0.945)


def _pair_offsets(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid distance |dp|, |dp_x| and |dp_y| of robots 1 and 2 over time."""
    dp = run.position[:, 0] - run.position[:, 1]
    return np.linalg.norm(dp, axis=1), np.abs(dp[:, 0]), np.abs(dp[:, 1])


def distance_figure(panels: Sequence[tuple[str, Sequence[Run]]], title: str, out: Path,
                    target: float) -> Path:
    """Figures 2, 3, 5, 6: the distance the analysis predicts, one panel (title, runs) per omega.

    Norm-based runs show the centroid distance; component-based ones the x and y distances,
    since their rows act per axis. The line at `target` is the chosen minimum distance D.
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4.5), squeeze=False)
    for ax, (name, runs) in zip(axes[0], panels):
        for run in runs:
            line, label = _line(formulation_of(run)), NAMES[formulation_of(run)]
            norm, x, y = _pair_offsets(run)
            if formulation_of(run).startswith("norm"):
                ax.plot(run.time, norm, color="k", label=f"{label}: centroid distance |Δp|", **line)
            else:
                ax.plot(run.time, x, color="tab:purple", label=f"{label}: x distance |Δx|", **line)
                ax.plot(run.time, y, color="tab:green", label=f"{label}: y distance |Δy|", **line)
        ax.axhline(target, color="tab:orange", lw=1, ls="-.", label=f"D = {target:g} m")
        ax.axhline(0.0, color="grey", lw=0.6)
        ax.set(title=name, xlabel="time [s]", ylabel="distance [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, title, out)


def runs_figure(runs: Sequence[Run], out: Path) -> Path:
    """`gplc plot`: trajectories, energy and control forces of any runs, labelled from the files.

    Colour tells the run here (the runs need not be one per formulation), robot 2 is drawn
    thinner; the legend says which file is which. System runs get `system_figure`.
    """
    kinds = {run.layout.is_agents for run in runs}
    if kinds == {False}:
        return system_figure(runs, out)
    if len(kinds) > 1:
        raise ValueError("cannot plot agent runs and system runs in one figure; plot them separately")
    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    a = axes.ravel()
    colour = lambda k: RUN_COLOURS[k % len(RUN_COLOURS)]
    _trajectories(a[0], runs, lambda run: "x", lambda k, i: colour(k))
    for k, run in enumerate(runs):
        style = STYLES[formulation_of(run)]
        a[1].plot(run.time, run.energy, style, color=colour(k), label=run_label(run))
        for panel, axis in ((a[2], 0), (a[3], 1)):
            for i in range(run.control_force.shape[1]):
                panel.plot(run.time, run.control_force[:, i, axis], style, color=colour(k), lw=1.6 if i == 0 else 0.8)
    a[0].set_title("trajectories; □ start, × end, dash-dot: buffers at t = 0")
    for panel, (name, unit) in zip(a[1:], [("work done by the control forces", "energy [J]"),
                                           ("control force along x (robot 1 thick)", "f_c,x [N]"),
                                           ("control force along y (robot 1 thick)", "f_c,y [N]")]):
        panel.set(title=name, xlabel="time [s]", ylabel=unit)
        panel.grid(alpha=0.3)
    a[1].legend(fontsize=7)
    return _save(fig, f"Trajectories, work and control forces of {len(runs)} run file(s); legend: formulation, backend, ζ, ω", out)


def system_figure(runs: Sequence[Run], out: Path) -> Path:
    """`gplc plot` of System runs (SPEC 8): q, constraint values, multipliers and energy over time.

    Colour tells the coordinate or the row, line style the run (file); the legend names both.
    """
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    a = axes.ravel()
    styles = ["-", "--", ":", "-."]
    for k, run in enumerate(runs):
        style = styles[k % len(styles)]
        label = f"{run.attrs['formulation']}, {run.attrs['backend']}"
        for i in range(run.q.shape[1]):
            a[0].plot(run.time, run.q[:, i], style, color=RUN_COLOURS[i % len(RUN_COLOURS)],
                      label=f"q[{i}] ({label})")
        for j, name in enumerate(run.constraint_names or []):
            colour = RUN_COLOURS[j % len(RUN_COLOURS)]
            a[1].plot(run.time, run.constraint_value[:, j], style, color=colour, label=f"{name} ({label})")
            a[2].plot(run.time, run.constraint_multiplier[:, j], style, color=colour, label=f"{name} ({label})")
        a[3].plot(run.time, run.energy, style, color="k", label=label)
        regularized = run.regularized
        if regularized is not None and regularized.any():
            a[2].fill_between(run.time, 0, 1, where=regularized > 0, color="tab:red", alpha=0.12,
                              transform=a[2].get_xaxis_transform(), label=f"regularized ({label})")
    for panel, (name, unit) in zip(a, [("coordinates", "q"), ("constraint values g", "g"),
                                       ("multipliers", "λ"), ("work done by the control forces", "energy")]):
        panel.set(title=name, xlabel="time [s]", ylabel=unit)
        panel.grid(alpha=0.3)
        if panel.get_legend_handles_labels()[0]:
            panel.legend(fontsize=7)
    return _save(fig, f"{len(runs)} system run file(s): coordinates, constraints, multipliers, work", out)


def sweep_figures(sweep, heat_out: Path, error_out: Path) -> tuple[Path, Path]:
    """The parameter map (a `sweep.SweepResult`): simulated minimum, and simulated - predicted.

    The dashed curve is omega_crit(zeta), the pass-through edge; the error map greys out the
    cells where the prediction is not meant to hold, so its colour scale shows the agreement.
    """
    heat = _sweep_map(sweep, sweep.simulated, heat_out, "viridis", "simulated minimum distance [m]",
                      "Simulated minimum approach distance of the head-on pair "
                      "(white contours: analytic prediction, eq. 25-26)", None)
    error = _sweep_map(sweep, sweep.error, error_out, "coolwarm", "simulated - predicted [m]",
                       "Simulated minus analytic (eq. 25-26) minimum distance", sweep.regular)
    return heat, error


def _sweep_map(sweep, values: np.ndarray, out: Path, cmap: str, unit: str, title: str,
               regular: np.ndarray | None) -> Path:
    fig, axes = plt.subplots(1, len(sweep.formulations), figsize=(6.5 * len(sweep.formulations), 4.8), squeeze=False)
    for k, (ax, formulation) in enumerate(zip(axes[0], sweep.formulations)):
        shown = values[k] if regular is None else np.ma.masked_where(~regular[k], values[k])
        limit = None if regular is None else float(np.abs(shown).max())
        ax.set_facecolor("0.85")
        mesh = ax.pcolormesh(sweep.omega, sweep.zeta, shown, cmap=cmap, shading="nearest",
                             vmin=None if limit is None else -limit, vmax=limit)
        fig.colorbar(mesh, ax=ax, label=unit)
        if regular is None and len(sweep.zeta) > 1:
            levels = ax.contour(sweep.omega, sweep.zeta, sweep.predicted[k], levels=[2, 4, 6, 8, 10],
                                colors="w", linewidths=0.7)
            ax.clabel(levels, fmt="%g m", fontsize=7)
        ax.plot(sweep.omega_crit(formulation), sweep.zeta, "w--" if regular is None else "k--", lw=1.2,
                label="ω_crit(ζ): predicted pass-through edge")
        metric = "centroid distance" if formulation.startswith("norm") else "x distance"
        ax.set(title=f"{NAMES[formulation]} ({metric})", xlabel="ω [rad/s]", ylabel="ζ")
        ax.legend(fontsize=7, loc="upper right")
    if regular is not None:
        title += "\n(grey: predicted distance below the edge margin, prediction not meant to hold)"
    return _save(fig, title, out)


def animate_run(run: Run, title: str, out: Path, frames: int, fps: int) -> Path:
    """A GIF of the robots and their buffers moving along their paths."""
    shape, half = run.parameters["buffer_shape"], run.parameters["buffer"]
    n = run.position.shape[1]
    extent = np.abs(run.position).max(axis=(0, 1)) + half.max(axis=0)
    fig, ax = plt.subplots(figsize=(5.0, float(np.clip(5.0 * extent[1] / extent[0], 2.8, 5.5))), dpi=72)
    ax.set(xlim=(-extent[0], extent[0]), ylim=(-extent[1], extent[1]), xlabel="x [m]", ylabel="y [m]", title=title)
    ax.set_aspect("equal")
    trails = [ax.plot([], [], color=ROBOT_COLOURS[i % 2], lw=1)[0] for i in range(n)]
    buffers = [ax.add_patch(buffer_outline(run.position[0, i], half[i], shape, ec=ROBOT_COLOURS[i % 2], lw=1.5))
               for i in range(n)]
    dots = [ax.plot([], [], "o", color=ROBOT_COLOURS[i % 2])[0] for i in range(n)]
    clock = ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, va="top")
    indices = np.linspace(0, len(run.time) - 1, frames).round().astype(int)

    def draw(k: int):
        for i in range(n):
            p = run.position[k, i]
            trails[i].set_data(run.position[:k + 1, i, 0], run.position[:k + 1, i, 1])
            dots[i].set_data([p[0]], [p[1]])
            if shape == "circle":
                buffers[i].center = p
            else:
                buffers[i].set_xy((p[0] - half[i][0], p[1] - half[i][1]))
        clock.set_text(f"t = {run.time[k]:.2f} s")
        return [*trails, *buffers, *dots, clock]

    out.parent.mkdir(parents=True, exist_ok=True)
    FuncAnimation(fig, draw, frames=indices).save(out, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return out


def _save(fig, title: str, out: Path, top: float = 1.0) -> Path:
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, top))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out
