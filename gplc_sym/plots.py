"""Figures and animations of run files (matplotlib, Agg: no display needed).

Conventions shared by every figure, so they read alike. The paper's figures (`comparison_figure`,
`distance_figure`, `sweep_figures`): colour tells the robot (robot 1 starts at x = -10 m), line
style the formulation (the paper's solid / dashed / dotted). `gplc plot` (`runs_figure`,
`animate_run`): colour tells the agent (its own colour, from 2 to 10,000 agents), line style
the run file, and the plane is drawn to scale (equal aspect): buffers, bodies, goals with their
tolerance, leader paths and obstacles at their true sizes. Every axis carries its unit.
Functions take runs as read by `results.read_run`; `agent_figure` / `figure_of` return the
matplotlib Figure, the others write one file and return its path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import EllipseCollection, LineCollection, PatchCollection, PolyCollection  # noqa: E402
from matplotlib.colors import to_rgba_array  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Rectangle  # noqa: E402
from matplotlib.transforms import offset_copy  # noqa: E402
from PIL import Image  # noqa: E402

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
    """A legend entry from the file itself: formulation, backend, zeta and omega (those it has)."""
    p, formulation = run.parameters, str(run.attrs.get("formulation", "?"))
    parts = [NAMES.get(formulation, formulation), str(run.attrs.get("backend", "?"))]
    if _number(p.get("zeta")) is not None:
        parts.append(f"ζ = {_number(p['zeta']):g}")
    if _number(p.get("omega")) is not None:
        parts.append(f"ω = {_number(p['omega']):.4g} rad/s")
    if not run.complete:
        parts.append("INCOMPLETE")
    return ", ".join(parts)


def file_label(run: Run) -> str:
    """Which file a run came from, and what it is: `name.h5: F2 component-centralized, python, ...`."""
    name = Path(run.path).name if run.path else "run"
    return f"{name}: {run_label(run)}"


def _number(value) -> float | None:
    try:
        x = float(np.asarray(value, dtype=float).ravel()[0])
    except (TypeError, ValueError, IndexError):
        return None
    return x if math.isfinite(x) else None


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


# ------------------------------------------------------------------ the scene of an agent run

RUN_STYLES = ("-", "--", ":", "-.", (0, (6, 2, 1, 2, 1, 2)), (0, (1, 3)), (0, (9, 3)), (0, (4, 1, 1, 1)))
"""Line style of the k-th run of one `gplc plot` figure (its paths, buffers and curves)."""
AGENT_PALETTE = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown",
                 "tab:pink", "tab:olive", "tab:cyan", "#3b1f8c")
"""Up to 10 agents: distinct named colours (no grey: grey is an obstacle); robots 1 and 2 keep
the paper's blue and red. Beyond 10: the turbo colormap, evenly, so 10,000 agents still differ."""
OBSTACLE_FACE, OBSTACLE_EDGE = "0.62", "0.35"
NUMBERED_AGENTS = 40
"""Agents are numbered at their start (their index in the scenario, from 0) up to this many."""
CURVES_PER_AGENT = 10
"""Up to this many agents the force panel has a curve per agent, else max and mean."""
MAX_FRAMES = 150
"""Every animation has at most this many frames, whatever is asked."""
GIF_WIDTH, GIF_DPI, GIF_COLOURS = 7.5, 100, 128
"""Animations are 750 px wide, drawn with one palette of 128 colours for all frames."""
MAX_GIF_BYTES = 6 << 20
"""An animation larger than this keeps fewer frames (evenly, playing as long)."""


def run_style(k: int):
    return RUN_STYLES[k % len(RUN_STYLES)]


def agent_colours(n: int) -> np.ndarray:
    """(n, 4) RGBA: an own colour for each of n agents (any n >= 1)."""
    if n <= len(AGENT_PALETTE):
        return to_rgba_array(AGENT_PALETTE[:max(n, 0)])
    return _spread("turbo", n)


def _spread(name: str, n: int) -> np.ndarray:
    """n colours along a colormap, interpolated (a 256-entry table alone would repeat colours)."""
    table = plt.get_cmap(name)(np.linspace(0.0, 1.0, 256))
    x = np.linspace(0.03, 0.97, n) * 255
    return np.stack([np.interp(x, np.arange(256), table[:, c]) for c in range(4)], axis=1)


def _darker(colours: np.ndarray, factor: float = 0.7) -> np.ndarray:
    out = np.array(colours, dtype=float)
    out[..., :3] *= factor
    return out


@dataclass
class Scene:
    """What an agent run's file says about its plane, read defensively (older files lack keys).

    `half` is the buffer's half size per agent ([r, r] for a circle buffer), `radius` the body,
    `goal` NaN rows where none, `leaders` agent -> (K, 3) knots (t, x, y) of a virtual leader,
    `obstacles` (kind, center, half_size) with a circle's radius in half_size[0].
    """

    n: int
    shape: str
    half: np.ndarray
    radius: np.ndarray
    goal: np.ndarray
    tolerance: np.ndarray
    leaders: dict[int, np.ndarray] = field(default_factory=dict)
    obstacles: list[tuple[str, np.ndarray, np.ndarray]] = field(default_factory=list)

    def leader_at(self, agent: int, t: float) -> np.ndarray:
        """Where agent's leader is at time t (SPEC 7: waits at the first knot before t0 and at
        the last after the end, piecewise linear between)."""
        k = self.leaders[agent]
        return np.array([np.interp(t, k[:, 0], k[:, 1]), np.interp(t, k[:, 0], k[:, 2])])


def _per_agent(value, n: int, width: int, default: np.ndarray) -> np.ndarray:
    """A per-agent parameter as (n,) or (n, width) floats; the default when absent or misshapen."""
    if value is None:
        return default
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return default
    if array.size == 1:
        return np.broadcast_to(array.ravel()[0], default.shape).astype(float)
    if array.size != n * width:
        return default
    return array.reshape(default.shape)


def scene_of(run: Run) -> Scene:
    """The buffers, bodies, goals, leaders and obstacles of an agent run."""
    n, p = run.layout.n_agents, run.parameters
    buffer = _per_agent(p.get("buffer"), n, 2, np.zeros((n, 2)))
    shape = str(p.get("buffer_shape") or ("circle" if str(run.attrs.get("formulation", "")).startswith("norm")
                                          else "rectangle"))
    shape = "circle" if shape == "circle" else "rectangle"
    half = np.column_stack([buffer[:, 0], buffer[:, 0]]) if shape == "circle" else buffer
    small = np.min(half, axis=1)
    radius = _per_agent(p.get("radius"), n, 1, 0.5 * small)
    goal = _per_agent(p.get("goal"), n, 2, np.full((n, 2), np.nan)).copy()
    tolerance = _per_agent(p.get("goal_tolerance"), n, 1, 0.05 * small)
    return Scene(n, shape, half, radius, goal, tolerance, _leaders(p, n, goal), _obstacles(run.obstacles))


def _leaders(p: dict, n: int, goal: np.ndarray) -> dict[int, np.ndarray]:
    """Agents following a virtual leader: a target `path` (N, L, 3) that is not a goal.

    A target path of one point is a goal (written into `goal`); agents without a target
    (`has_target` 0, or no `path`) have none.
    """
    raw = p.get("path")
    if raw is None:
        return {}
    try:
        path = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        return {}
    if path.size == 0 or path.size % (3 * n):
        return {}
    path = path.reshape(n, -1, 3)
    has_target = _per_agent(p.get("has_target"), n, 1, np.full(n, np.nan))
    leaders = {}
    for a in range(n):
        if (np.isfinite(has_target[a]) and has_target[a] < 0.5) or np.isfinite(goal[a]).all():
            continue
        knots = path[a][np.isfinite(path[a]).all(axis=1)]
        if len(knots) == 0:
            continue
        distinct = len(_distinct_points(knots[:, 1:]))
        if distinct >= 2:
            leaders[a] = knots
        elif np.isfinite(has_target[a]):  # a target of one point: a goal
            goal[a] = knots[0, 1:]
    return leaders


def _distinct_points(points: np.ndarray) -> np.ndarray:
    """The points without consecutive repeats (a padded path waits at its last knot)."""
    if len(points) == 0:
        return points
    keep = np.r_[True, np.any(np.abs(np.diff(points, axis=0)) > 1e-12, axis=1)]
    return points[keep]


def _obstacles(table: dict) -> list[tuple[str, np.ndarray, np.ndarray]]:
    if not table or "center" not in table:
        return []
    try:
        center = np.asarray(table["center"], dtype=float).reshape(-1, 2)
        m = len(center)
        kind = np.atleast_1d(np.asarray(table.get("kind", ["circle"] * m)))
        half = np.asarray(table.get("half_size", np.ones((m, 2))), dtype=float).reshape(m, -1)
    except (TypeError, ValueError):
        return []
    kinds = [k.decode() if isinstance(k, bytes) else str(k) for k in np.broadcast_to(kind, (m,))]
    half = np.column_stack([half[:, 0], half[:, -1]])
    return [(kinds[j], center[j], half[j]) for j in range(m)]


def _limits(runs: Sequence[Run], scenes: Sequence[Scene]) -> tuple[tuple[float, float], tuple[float, float]]:
    """Data limits showing every path with its buffer, goal, leader knot and obstacle."""
    lows, highs = [], []
    for run, scene in zip(runs, scenes):
        position = run.position
        if position.size:
            lows.append(np.nanmin(position - scene.half[None], axis=(0, 1)))
            highs.append(np.nanmax(position + scene.half[None], axis=(0, 1)))
        goals = np.isfinite(scene.goal).all(axis=1)
        if goals.any():
            lows.append(np.min(scene.goal[goals] - scene.tolerance[goals, None], axis=0))
            highs.append(np.max(scene.goal[goals] + scene.tolerance[goals, None], axis=0))
        for knots in scene.leaders.values():
            lows.append(knots[:, 1:].min(axis=0))
            highs.append(knots[:, 1:].max(axis=0))
        for _, center, half in scene.obstacles:
            lows.append(center - half)
            highs.append(center + half)
    lows = [v for v in lows if np.isfinite(v).all()]
    highs = [v for v in highs if np.isfinite(v).all()]
    low = np.min(lows, axis=0) if lows else np.array([-1.0, -1.0])
    high = np.max(highs, axis=0) if highs else np.array([1.0, 1.0])
    span = high - low
    size = max(float(span.max()), 1e-9)
    span = np.maximum(span, 0.05 * size)  # a line of agents still gets some height
    middle = (low + high) / 2
    low, high = middle - 0.52 * span - 0.02 * size, middle + 0.52 * span + 0.02 * size
    return (float(low[0]), float(high[0])), (float(low[1]), float(high[1]))


def _frame(ax: Axes, xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
    """Show at least xlim x ylim at equal aspect: the longer way fills the axes, the other grows."""
    ax.dataLim.set_points(np.array([[xlim[0], ylim[0]], [xlim[1], ylim[1]]]))
    ax.ignore_existing_data_limits = False
    ax.set_xmargin(0)
    ax.set_ymargin(0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale(True)
    ax.set(xlabel="x [m]", ylabel="y [m]")


def _subsample(n: int, most: int) -> np.ndarray:
    """At most `most` sample indices, evenly, always the first and the last."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, most).round().astype(int))


def _path_width(n: int) -> float:
    return 1.7 if n <= 10 else 1.1 if n <= 50 else 0.6 if n <= 500 else 0.3 if n <= 3000 else 0.15


class _Shapes:
    """Circles or axis-aligned rectangles at given half sizes, all in one movable collection."""

    CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])

    def __init__(self, ax: Axes, centres: np.ndarray, half: np.ndarray, shape: str, **style):
        self.half, self.shape = np.asarray(half, float), shape
        if shape == "circle":
            d = 2 * self.half[:, 0]
            self.artist = EllipseCollection(d, d, np.zeros(len(d)), units="xy", offsets=centres,
                                            offset_transform=ax.transData, **style)
        else:
            self.artist = PolyCollection(self._corners(centres), closed=True, **style)
        ax.add_collection(self.artist, autolim=False)

    def _corners(self, centres: np.ndarray) -> np.ndarray:
        return np.asarray(centres)[:, None, :] + self.CORNERS[None] * self.half[:, None, :]

    def move(self, centres: np.ndarray) -> None:
        if self.shape == "circle":
            self.artist.set_offsets(centres)
        else:
            self.artist.set_verts(self._corners(centres))


def _draw_obstacles(ax: Axes, scene: Scene) -> None:
    style = dict(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE, lw=0.8, zorder=1)
    patches = [Circle(c, h[0]) if kind == "circle" else Rectangle(c - h, 2 * h[0], 2 * h[1])
               for kind, c, h in scene.obstacles]
    if len(patches) <= 200:
        for patch in patches:
            patch.set(gid="obstacle", **style)
            ax.add_patch(patch)
    elif patches:
        ax.add_collection(PatchCollection(patches, gid="obstacle", **style), autolim=False)


def _draw_targets(ax: Axes, scene: Scene, colours: np.ndarray) -> list:
    """Goals (a star and the dashed tolerance circle) and leader paths (dashed, knot markers);
    returns the goal stars."""
    n, stars = scene.n, []
    heavy = n > 300  # rasterized inside an SVG or PDF
    goals = np.flatnonzero(np.isfinite(scene.goal).all(axis=1))
    if len(goals):
        d = 2 * scene.tolerance[goals]
        ax.add_collection(EllipseCollection(d, d, np.zeros(len(goals)), units="xy", offsets=scene.goal[goals],
                                            offset_transform=ax.transData, facecolors="none",
                                            edgecolors=colours[goals], linewidths=0.9 if n <= 200 else 0.4,
                                            linestyles="--", zorder=4, gid="goal-tolerance", rasterized=heavy),
                          autolim=False)
        stars.append(ax.scatter(*scene.goal[goals].T, marker="*", s=110 if n <= 20 else 40 if n <= 200 else 6,
                                c=colours[goals], edgecolors="k" if n <= 200 else "none", linewidths=0.5, zorder=7,
                                gid="goal", rasterized=heavy))
    if scene.leaders:
        agents = sorted(scene.leaders)
        lines = [_distinct_points(scene.leaders[a][:, 1:]) for a in agents]
        ax.add_collection(LineCollection(lines, colors=colours[agents], linestyles="--",
                                         linewidths=1.0 if n <= 50 else 0.4, zorder=4, gid="leader-path",
                                         rasterized=heavy),
                          autolim=False)
        knots = np.concatenate(lines)
        ax.scatter(*knots.T, marker="D", s=22 if n <= 50 else 5, facecolors="none", linewidths=0.9,
                   edgecolors=np.concatenate([np.repeat(colours[[a]], len(line), axis=0)
                                              for a, line in zip(agents, lines)]), zorder=6, gid="leader-knot",
                   rasterized=heavy)
    return stars


def _number_agents(ax: Axes, positions: np.ndarray, scene: Scene, colours: np.ndarray,
                   fontsize: float, away: np.ndarray | None = None) -> list:
    """Each agent's index beside its buffer: towards `away` (a unit vector), by default away
    from its nearest neighbours (up when they stand on both sides alike)."""
    if away is None:
        away = _away_from_neighbours(positions)
    away = np.broadcast_to(away, positions.shape)
    reach = np.max(scene.half, axis=1)
    texts = []
    for i in range(len(positions)):
        texts.append(ax.annotate(str(i), positions[i] + away[i] * reach[i], xytext=7 * away[i],
                                 textcoords="offset points", ha="center", va="center", fontsize=fontsize,
                                 fontweight="bold", color=_darker(colours[i]), zorder=9, gid="agent-number",
                                 annotation_clip=False,
                                 path_effects=[patheffects.withStroke(linewidth=2.5, foreground="w")]))
    return texts


def _away_from_neighbours(positions: np.ndarray) -> np.ndarray:
    """(n, 2) unit vectors from the mean of each point's (up to 4) nearest others to the point."""
    n = len(positions)
    up = np.tile([0.0, 1.0], (n, 1))
    if n < 2:
        return up
    distance = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
    np.fill_diagonal(distance, np.inf)
    nearest = np.argsort(distance, axis=1)[:, :min(n - 1, 4)]
    away = positions - positions[nearest].mean(axis=1)
    length = np.linalg.norm(away, axis=1)
    spacing = np.maximum(distance.min(axis=1), 1e-12)
    clear = length > 0.25 * spacing
    up[clear] = away[clear] / length[clear, None]
    return up


def draw_scene(ax: Axes, runs: Sequence[Run], scenes: Sequence[Scene] | None = None,
               colours: np.ndarray | None = None) -> list:
    """The plane of agent runs, to scale: obstacles, targets, paths (line style per run),
    buffers at start (thin) and end (thick), bodies at start (light) and end, agent numbers.

    Returns legend handles for what was drawn.
    """
    scenes = [scene_of(run) for run in runs] if scenes is None else scenes
    n_max = max(scene.n for scene in scenes)
    colours = agent_colours(n_max) if colours is None else colours
    width = _path_width(n_max)
    drawn_targets = []
    for k, (run, scene) in enumerate(zip(runs, scenes)):
        if not any(_same_targets(scene, other) for other in drawn_targets):
            _draw_obstacles(ax, scene)
            _draw_targets(ax, scene, colours)
            drawn_targets.append(scene)
        position, style, c = run.position, run_style(k), colours[:scene.n]
        if not len(position):
            continue
        heavy = scene.n > 300  # many shapes: a raster inside an SVG or PDF, not 10^4 vector paths
        index = _subsample(len(position), int(np.clip(2e6 / scene.n, 60, 2000)))
        ax.add_collection(LineCollection(np.swapaxes(position[index], 0, 1), colors=c, linewidths=width,
                                         linestyles=style, zorder=3, gid="path", rasterized=heavy), autolim=False)
        start = runs[0].position[0]
        new_start = k == 0 or start.shape != position[0].shape or not np.allclose(position[0], start)
        outline = dict(facecolors="none", edgecolors=c, linestyles=style, zorder=5, rasterized=heavy)
        if new_start:
            _Shapes(ax, position[0], scene.half, scene.shape, linewidths=0.5 * width, alpha=0.55,
                    gid="buffer-start", **outline)
            _Shapes(ax, position[0], scene.radius[:, None], "circle", facecolors=c, edgecolors="none",
                    alpha=0.25, zorder=5, gid="body-start", rasterized=heavy)
            if scene.n <= NUMBERED_AGENTS:
                _number_agents(ax, position[0], scene, c, 10 if scene.n <= 10 else 7.5)
        _Shapes(ax, position[-1], scene.half, scene.shape, linewidths=0.9 * width, gid="buffer-end", **outline)
        _Shapes(ax, position[-1], scene.radius[:, None], "circle", facecolors=c, edgecolors=_darker(c),
                linewidths=0.4, alpha=0.8, zorder=6, gid="body-end", rasterized=heavy)
    return _scene_key(scenes)


def _same_targets(a: Scene, b: Scene) -> bool:
    """Whether two runs share goals, leaders and obstacles (drawn once then)."""
    if a.n != b.n or len(a.obstacles) != len(b.obstacles) or sorted(a.leaders) != sorted(b.leaders):
        return False
    same = np.allclose(a.goal, b.goal, equal_nan=True) and np.allclose(a.tolerance, b.tolerance)
    same = same and all(np.array_equal(a.leaders[i], b.leaders[i]) for i in a.leaders)
    return same and all(x[0] == y[0] and np.allclose(x[1], y[1]) and np.allclose(x[2], y[2])
                        for x, y in zip(a.obstacles, b.obstacles))


def _scene_key(scenes: Sequence[Scene]) -> list:
    """Legend handles explaining the symbols of `draw_scene`."""
    shapes = sorted({s.shape for s in scenes})  # "circle", "rectangle"
    key = [Line2D([], [], ls="none", marker="o" if shape == "circle" else "s", ms=11, mfc="none", mec="0.25",
                  mew=1.2, label=f"{shape} buffer, at start (thin) and end (thick)" if len(shapes) > 1 else
                  "buffer, at start (thin) and end (thick)") for shape in shapes]
    key.append(Line2D([], [], ls="none", marker="o", ms=7, mfc="0.45", mec="0.2", alpha=0.8,
                      label="body (radius), at start (light) and end"))
    if any(np.isfinite(s.goal).all(axis=1).any() for s in scenes):
        key.append(Line2D([], [], ls="none", marker="*", ms=11, mfc="0.5", mec="k", mew=0.5,
                          label="goal, dashed circle: tolerance"))
    if any(s.leaders for s in scenes):
        key.append(Line2D([], [], ls="--", color="0.3", marker="D", ms=5, mfc="none",
                          label="virtual leader path and knots"))
    if any(s.obstacles for s in scenes):
        key.append(Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE, label="obstacle"))
    return key


# ------------------------------------------------------------------ `gplc plot` figures


def figure_of(runs: Sequence[Run]) -> Figure:
    """The `gplc plot` figure of agent runs (`agent_figure`) or System runs (`system_plot`)."""
    kinds = {run.layout.is_agents for run in runs}
    if not runs:
        raise ValueError("no runs to plot")
    if len(kinds) > 1:
        raise ValueError("cannot plot agent runs and system runs in one figure; plot them separately")
    return agent_figure(runs) if kinds == {True} else system_plot(runs)


def runs_figure(runs: Sequence[Run], out: Path) -> Path:
    """`gplc plot RUN.h5 ... --out FIG.png|.svg|.pdf`: `figure_of(runs)` written to `out`."""
    fig = figure_of(runs)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI, format=out.suffix.lower().lstrip(".") or None)
    plt.close(fig)
    return out


def agent_figure(runs: Sequence[Run]) -> Figure:
    """Agent runs: (a) the plane to scale, the large panel; (b) work of the control forces,
    (c) control force magnitude, (d) smallest clearance between bodies and to obstacles.

    Colour tells the agent, line style the run; the legend names each run's file and label.
    """
    scenes = [scene_of(run) for run in runs]
    n_max = max(scene.n for scene in scenes)
    colours = agent_colours(n_max)
    (x0, x1), (y0, y1) = _limits(runs, scenes)
    aspect = (y1 - y0) / (x1 - x0)
    legend_rows = math.ceil((len(runs) if len(runs) > 1 else 0) / 2) + 2
    if aspect < 0.5:  # a wide plane: across the top, the time panels in a row below it
        height = float(np.clip(14.4 * aspect, 2.8, 7.0))
        fig = plt.figure(figsize=(15, height + 4.3 + 0.22 * legend_rows), layout="constrained")
        grid = fig.add_gridspec(2, 3, height_ratios=[height + 0.22 * legend_rows + 0.6, 3.7])
        main = fig.add_subplot(grid[0, :])
        side = [fig.add_subplot(grid[1, k]) for k in range(3)]
        stacked = False
    else:
        tall = aspect > 1.4
        fig = plt.figure(figsize=(13.5 if tall else 15.5, 10.5 if tall else 9.6), layout="constrained")
        grid = fig.add_gridspec(3, 2, width_ratios=[1.35 if tall else 1.8, 1])
        main = fig.add_subplot(grid[:, 0])
        side = [fig.add_subplot(grid[0, 1])]
        side += [fig.add_subplot(grid[k, 1], sharex=side[0]) for k in (1, 2)]
        stacked = True
    key = draw_scene(main, runs, scenes, colours)
    _frame(main, (x0, x1), (y0, y1))
    main.grid(alpha=0.25)
    numbered = n_max <= NUMBERED_AGENTS
    main.set_title(f"(a) paths in the plane, to scale; {n_max} agent{'s' * (n_max != 1)}"
                   + (", numbered at their start" if numbered else ", colour = agent index"), fontsize=10)
    if n_max > len(AGENT_PALETTE):
        bar = plt.cm.ScalarMappable(cmap="turbo", norm=plt.Normalize(0, n_max - 1))
        fig.colorbar(bar, ax=main, shrink=0.6, pad=0.01, label="agent index")
    handles = [Line2D([], [], color="0.2", ls=run_style(k), lw=1.6, label=file_label(run))
               for k, run in enumerate(runs)] if len(runs) > 1 else []
    below_label = offset_copy(main.transAxes, fig=fig, y=-0.52, units="inches")  # under the x label
    main.legend(handles=handles + key, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=below_label,
                fontsize=8.5, ncol=2, frameon=False)
    _energy_panel(side[0], runs)
    _force_panel(side[1], runs, colours)
    _clearance_panel(side[2], runs, scenes)
    for k, ax in enumerate(side):
        ax.grid(alpha=0.3)
        if not stacked or k == 2:
            ax.set_xlabel("time [s]")
        else:
            ax.tick_params(labelbottom=False)
    title = (file_label(runs[0]) if len(runs) == 1 else
             f"{len(runs)} runs of {n_max} agents: line style tells the run, colour the agent")
    fig.suptitle(title, fontsize=12)
    return fig


def _energy_panel(ax: Axes, runs: Sequence[Run]) -> None:
    for k, run in enumerate(runs):
        ax.plot(run.time, run.energy, color="k", ls=run_style(k), lw=1.3)
    ax.set_title("(b) work done by the control forces", fontsize=10)
    ax.set_ylabel("energy [J]")


def _force_panel(ax: Axes, runs: Sequence[Run], colours: np.ndarray) -> None:
    per_agent = max(run.layout.n_agents for run in runs) <= CURVES_PER_AGENT
    for k, run in enumerate(runs):
        force = run.control_force
        if force is None or not len(force):
            continue
        magnitude = np.linalg.norm(force, axis=2)
        style = dict(ls=run_style(k), lw=1.1)
        if per_agent:
            for i in range(magnitude.shape[1]):
                ax.plot(run.time, magnitude[:, i], color=colours[i], **style)
        else:
            ax.plot(run.time, magnitude.max(axis=1), color="k", label="max over agents" if k == 0 else None, **style)
            ax.plot(run.time, magnitude.mean(axis=1), color="tab:orange", label="mean" if k == 0 else None, **style)
        regularized = run.regularized
        if regularized is not None and len(regularized) == len(run.time) and np.any(regularized):
            ax.fill_between(run.time, 0, 1, where=np.asarray(regularized) > 0, color="tab:red", alpha=0.12,
                            transform=ax.get_xaxis_transform(), lw=0,
                            label="law regularized" if k == 0 else None)
    ax.set_title("(c) control force |f_c|" + (" per agent" if per_agent else ""), fontsize=10)
    ax.set_ylabel("|f_c| [N]")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7.5, loc="upper right")


def _clearance_panel(ax: Axes, runs: Sequence[Run], scenes: Sequence[Scene]) -> None:
    """Smallest gap between two bodies (|p_i - p_j| - ρ_i - ρ_j) and from a body to an obstacle."""
    shown = False
    for k, (run, scene) in enumerate(zip(runs, scenes)):
        t, pairs, obstacles = _clearances(run, scene)
        style = dict(ls=run_style(k), lw=1.2)
        if pairs is not None:
            ax.plot(t, pairs, color="k", label="between bodies" if k == 0 else None, **style)
            shown = True
        if obstacles is not None:
            ax.plot(t, obstacles, color="tab:brown", label="body to obstacle" if k == 0 else None, **style)
            shown = True
    if shown:
        ax.axhline(0.0, color="tab:red", lw=0.9, label="contact")
        ax.set_title("(d) smallest clearance: < 0 is a collision", fontsize=10)
        ax.set_ylabel("clearance [m]")
        ax.legend(fontsize=7.5, loc="best")
    else:  # one agent and no obstacles: nothing to clear; show the constraint activity instead
        for k, run in enumerate(runs):
            ax.step(run.time, run.active_count, where="post", color="k", ls=run_style(k), lw=1.1)
        ax.set_title("(d) active constraint rows", fontsize=10)
        ax.set_ylabel("rows")


def _clearances(run: Run, scene: Scene) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Sample times and, at those, the smallest body gap between agents and to obstacles.

    Every sample for small crowds; above that an even subsample (at most 400 samples, nearest
    neighbours by k-d tree beyond 300 agents: exact for equal radii, close otherwise).
    """
    n_samples, n = len(run.time), scene.n
    most = int(np.clip(4e6 / (n * n), 400, 200_000)) if n <= 300 else 400
    index = _subsample(n_samples, most)
    position = run.position[index]
    pairs = obstacles = None
    if n >= 2 and len(index):
        if n <= 300:
            reach = scene.radius[:, None] + scene.radius[None]
            np.fill_diagonal(reach, -np.inf)  # an agent is no pair with itself
            chunk = max(1, int(2e6 // (n * n)))
            pairs = np.concatenate([
                (np.linalg.norm(position[s:s + chunk, :, None] - position[s:s + chunk, None], axis=-1)
                 - reach[None]).min(axis=(1, 2)) for s in range(0, len(index), chunk)])
        else:
            pairs = np.array([_nearest_gap(p, scene.radius) for p in position])
    if scene.obstacles and len(index):
        gaps = []
        for kind, center, half in scene.obstacles:
            d = position - center
            if kind == "circle":
                signed = np.linalg.norm(d, axis=-1) - half[0]
            else:
                q = np.abs(d) - half
                signed = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)
            gaps.append((signed - scene.radius).min(axis=1))
        obstacles = np.min(gaps, axis=0)
    return run.time[index], pairs, obstacles


def _nearest_gap(p: np.ndarray, radius: np.ndarray) -> float:
    from scipy.spatial import cKDTree
    if not np.isfinite(p).all():
        return float("nan")
    distance, j = cKDTree(p).query(p, k=min(len(p), 9))
    return float((distance[:, 1:] - radius[:, None] - radius[j[:, 1:]]).min())


def _palette(n: int) -> np.ndarray:
    return to_rgba_array(RUN_COLOURS[:n]) if n <= len(RUN_COLOURS) else _spread("turbo", n)


def system_plot(runs: Sequence[Run]) -> Figure:
    """System runs (SPEC 8): q, constraint values, multipliers and energy over time.

    Colour tells the coordinate or the row, line style the run; the legend names both (up to
    12 coordinates or rows; beyond, colours run along the turbo colormap).
    """
    fig, axes = plt.subplots(2, 2, figsize=(13, 9), sharex=True, layout="constrained")
    a = axes.ravel()
    nq = max(run.q.shape[1] for run in runs)
    names = []
    for run in runs:
        names += [name for name in (run.constraint_names or []) if name not in names]
    q_colours, row_colours = _palette(nq), _palette(max(len(names), 1))
    for k, run in enumerate(runs):
        style = dict(ls=run_style(k), lw=1.3)
        for i in range(run.q.shape[1]):
            a[0].plot(run.time, run.q[:, i], color=q_colours[i], label=f"q[{i}]" if k == 0 else None, **style)
        for j, name in enumerate(run.constraint_names or []):
            colour = row_colours[names.index(name)]
            a[1].plot(run.time, run.constraint_value[:, j], color=colour, label=name if k == 0 else None, **style)
            a[2].plot(run.time, run.constraint_multiplier[:, j], color=colour, **style)
        a[3].plot(run.time, run.energy, color="k", **style)
        regularized = run.regularized
        if regularized is not None and len(regularized) == len(run.time) and np.any(regularized):
            a[2].fill_between(run.time, 0, 1, where=np.asarray(regularized) > 0, color="tab:red", alpha=0.12, lw=0,
                              transform=a[2].get_xaxis_transform(), label="regularized" if k == 0 else None)
    if not names:
        for panel in a[1:3]:
            panel.text(0.5, 0.5, "constraints not recorded in the file", transform=panel.transAxes,
                       ha="center", va="center", color="0.4")
    for panel, (name, unit) in zip(a, [("(a) coordinates", "q"), ("(b) constraint values", "g"),
                                       ("(c) multipliers", "λ"), ("(d) work done by the control forces", "energy [J]")]):
        panel.set_title(name, fontsize=10)
        panel.set_ylabel(unit)
        panel.grid(alpha=0.3)
    for panel in a[2:]:
        panel.set_xlabel("time [s]")
    for panel in a[:3]:
        handles, labels = panel.get_legend_handles_labels()
        if 0 < len(handles) <= 12:
            panel.legend(fontsize=7.5, loc="best")
    runs_key = [Line2D([], [], color="0.2", ls=run_style(k), lw=1.5, label=file_label(run)) for k, run in enumerate(runs)]
    a[3].legend(handles=runs_key, fontsize=7.5, loc="best")
    fig.suptitle(f"System run{'s' * (len(runs) > 1)}: coordinates, constraints, multipliers, work "
                 f"(line style tells the run)" if len(runs) > 1 else f"System run {file_label(runs[0])}", fontsize=12)
    return fig


def system_figure(runs: Sequence[Run], out: Path) -> Path:
    """`system_plot(runs)` written to `out`."""
    return runs_figure(runs, out)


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


# ------------------------------------------------------------------ animations


def gif_timing(run: Run, fps: int = 20) -> tuple[int, int]:
    """Frames and frame rate for an animation of `run`: real time up to MAX_FRAMES frames (a
    longer run plays faster), at least 30 frames when the run has that many samples."""
    n = len(run.time)
    duration = float(run.time[-1] - run.time[0]) if n > 1 else 0.0
    frames = int(np.clip(round(duration * fps) + 1, min(30, n), MAX_FRAMES))
    return max(1, min(frames, n)), fps


def animate_run(run: Run, title: str, out: Path, frames: int, fps: int) -> Path:
    """A GIF of a run: agents moving in the plane to scale (each in its colour, with buffer,
    body, trail, goal, leader target and obstacles), or a System's coordinates over time with a
    moving time cursor. At most MAX_FRAMES frames, 750 px wide, the time stamp above the plot.
    """
    n = len(run.time)
    if n == 0:
        raise ValueError(f"{run.path or 'the run'}: no samples to animate")
    frames = int(np.clip(frames, 1, min(MAX_FRAMES, n)))
    index = np.unique(np.linspace(0, n - 1, frames).round().astype(int))
    fig, draw, moving = (_agent_animation if run.layout.is_agents else _system_animation)(run, title)
    try:
        stamp = _stamp_format(run.time[index])
        _write_gif(fig, lambda k: draw(k, stamp.format(run.time[k])), moving, index, Path(out), fps)
    finally:
        plt.close(fig)
    return Path(out)


def _stamp_format(times: np.ndarray) -> str:
    """`t = 1.23 s`, with enough decimals that consecutive frames show different times, padded
    to the width of the last one (in a monospace font the stamp does not jitter)."""
    step = float(np.min(np.diff(times))) if len(times) > 1 else 1.0
    decimals = int(np.clip(math.ceil(-math.log10(step / 2)), 1, 6)) if step > 0 else 3
    return f"t = {{:{len(f'{times[-1]:.{decimals}f}')}.{decimals}f}} s"


def _details(run: Run, title: str) -> str:
    """The line under an animation's title: what the file says and the title does not."""
    parts = [part for part in run_label(run).split(", ") if part not in title]
    what = f"{run.layout.n_agents} agents" if run.layout.is_agents else f"{run.q.shape[1]} coordinates"
    return ", ".join(parts + [what])


def _agent_animation(run: Run, title: str) -> tuple[Figure, Callable[[int, str], None], list]:
    scene = scene_of(run)
    n, colours, position = scene.n, agent_colours(scene.n), run.position
    (x0, x1), (y0, y1) = _limits([run], [scene])
    left, right, top, bottom = 0.8, 0.25, 0.62, 0.55
    width = GIF_WIDTH - left - right
    height = float(np.clip(width * (y1 - y0) / (x1 - x0), 2.5, 6.0))
    fig = plt.figure(figsize=(GIF_WIDTH, height + top + bottom), dpi=GIF_DPI)
    total = height + top + bottom
    ax = fig.add_axes((left / GIF_WIDTH, bottom / total, width / GIF_WIDTH, height / total))
    ax.grid(alpha=0.2)
    fig.text(0.5, 1 - 0.06 / total, title, ha="center", va="top", fontsize=11)
    ax.set_title(_details(run, title), loc="left", fontsize=8)
    clock = ax.set_title("", loc="right", fontsize=9, family="monospace")
    _draw_obstacles(ax, scene)
    stars = _draw_targets(ax, scene, colours)  # drawn over the bodies (arrived?) unless very many
    stars = stars if n <= 500 else []
    pixels_per_metre = min(width / (x1 - x0), height / (y1 - y0)) * GIF_DPI
    grid = _subsample(len(run.time), 400)
    trail_length = None if n <= 200 else 12 if n <= 2000 else 0
    trails = LineCollection([], colors=colours, linewidths=_path_width(n), alpha=0.8, zorder=3)
    ax.add_collection(trails, autolim=False)
    buffers = None
    if n <= 2000 or np.median(np.max(scene.half, axis=1)) * pixels_per_metre >= 2:
        buffers = _Shapes(ax, position[0], scene.half, scene.shape, facecolors="none", edgecolors=colours,
                          linewidths=1.3 if n <= 50 else 0.5, zorder=5)
    bodies = _Shapes(ax, position[0], scene.radius[:, None], "circle", facecolors=colours,
                     edgecolors=_darker(colours), linewidths=0.5 if n <= 200 else 0, zorder=6)
    leaders = sorted(scene.leaders)
    start = np.array([scene.leader_at(a, run.time[0]) for a in leaders]).reshape(-1, 2)
    targets = ax.scatter(*start.T, marker="D", s=30 if n <= 50 else 6, c=colours[leaders] if leaders else "k",
                         edgecolors="k", linewidths=0.5, zorder=7)
    up_right = np.array([0.6, 0.8])
    numbers = _number_agents(ax, position[0], scene, colours, 8, up_right) if n <= 20 else []
    _frame(ax, (x0, x1), (y0, y1))
    reach = np.max(scene.half, axis=1)[:, None] * up_right

    def draw(k: int, stamp: str) -> None:
        p = position[k]
        if trail_length != 0:
            past = grid[grid <= k]
            if trail_length:
                past = past[-trail_length:]
            trails.set_segments(list(np.swapaxes(np.concatenate([position[past], p[None]]), 0, 1)))
        if buffers is not None:
            buffers.move(p)
        bodies.move(p)
        if leaders:
            targets.set_offsets([scene.leader_at(a, run.time[k]) for a in leaders])
        for i, text in enumerate(numbers):
            text.xy = p[i] + reach[i]
        clock.set_text(stamp)

    moving = [trails, bodies.artist, targets, *stars, *numbers, clock] + ([buffers.artist] if buffers else [])
    return fig, draw, moving


def _system_animation(run: Run, title: str) -> tuple[Figure, Callable[[int, str], None], list]:
    nq = run.q.shape[1]
    rows = run.constraint_names or []
    fig, axes = plt.subplots(2, 1, figsize=(GIF_WIDTH, 5.6), dpi=GIF_DPI, sharex=True, layout="constrained")
    q_colours, row_colours = _palette(nq), _palette(max(len(rows), 1))
    for i in range(nq):
        axes[0].plot(run.time, run.q[:, i], color=q_colours[i], lw=1.3, label=f"q[{i}]")
    lower = run.constraint_value if rows else run.energy[:, None]
    for j in range(lower.shape[1]):
        axes[1].plot(run.time, lower[:, j], color=row_colours[j] if rows else "k", lw=1.3,
                     label=rows[j] if rows else None)
    axes[0].set(ylabel="q", title="")
    axes[1].set(xlabel="time [s]", ylabel="g" if rows else "energy [J]")
    axes[1].set_title("constraint values" if rows else "work done by the control forces", loc="left", fontsize=9)
    for ax, count in zip(axes, (nq, len(rows))):
        ax.grid(alpha=0.3)
        if 0 < count <= 8:
            ax.legend(fontsize=7.5, loc="upper right", ncol=2)
    axes[0].set_title(_details(run, title), loc="left", fontsize=8)
    clock = axes[0].set_title("t = " + "0" * 8 + " s", loc="right", fontsize=9, family="monospace")
    fig.suptitle(title, fontsize=11)
    cursors = [ax.axvline(run.time[0], color="0.3", lw=1) for ax in axes]
    dots = [axes[0].scatter(np.full(nq, run.time[0]), run.q[0], c=q_colours, s=30, zorder=5, edgecolors="k",
                            linewidths=0.5),
            axes[1].scatter(np.full(lower.shape[1], run.time[0]), lower[0], c=row_colours if rows else "k",
                            s=30, zorder=5, edgecolors="k", linewidths=0.5)]
    fig.canvas.draw()
    fig.set_layout_engine("none")  # freeze the layout: frames must not jitter

    def draw(k: int, stamp: str) -> None:
        t = run.time[k]
        for cursor in cursors:
            cursor.set_xdata([t, t])
        dots[0].set_offsets(np.column_stack([np.full(nq, t), run.q[k]]))
        dots[1].set_offsets(np.column_stack([np.full(lower.shape[1], t), lower[k]]))
        clock.set_text(stamp)

    return fig, draw, [*cursors, *dots, clock]


def _write_gif(fig: Figure, draw: Callable[[int], None], moving: list, index: np.ndarray, out: Path,
               fps: int) -> None:
    """Draw each frame and write them as one looping GIF with one palette (small files).

    What does not move is drawn once; each frame restores it and draws the `moving` artists.
    """
    for artist in moving:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames, palette = [], None
    for k in index:
        canvas.restore_region(background)
        draw(int(k))
        for artist in sorted(moving, key=lambda a: a.get_zorder()):
            fig.draw_artist(artist)
        image = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])
        if palette is None:
            palette = image.quantize(colors=GIF_COLOURS, method=Image.Quantize.MEDIANCUT)
        frames.append(image.quantize(palette=palette, dither=Image.Dither.NONE))
    out.parent.mkdir(parents=True, exist_ok=True)
    period = 1000 / max(fps, 1)
    while True:  # Pillow writes each frame after the first as its changed box, unchanged pixels transparent
        frames[0].save(out, format="GIF", save_all=True, append_images=frames[1:], loop=0, optimize=True,
                       duration=max(20, round(period)))
        size = out.stat().st_size
        if size <= MAX_GIF_BYTES or len(frames) <= 12:
            return
        keep = max(12, int(len(frames) * 0.9 * MAX_GIF_BYTES / size))  # fewer frames, same playing time
        chosen = np.unique(np.linspace(0, len(frames) - 1, keep).round().astype(int))
        period *= (len(frames) - 1) / max(len(chosen) - 1, 1)
        frames = [frames[i] for i in chosen]


def _save(fig, title: str, out: Path, top: float = 1.0) -> Path:
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, top))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out
