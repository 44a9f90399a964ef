"""The measures of a run (SPEC 6 and 7), computed from the output samples only.

``gplc metrics`` judges a run by what was written, not by what the law intended: the measures
are functions of the sampled positions, the physical body radii, the goals and the obstacles.
Crowds of 10,000 agents over thousands of samples must be measurable on a laptop, so nothing
here is O(N^2) per sample: agent pairs come from a KD-tree per sample, everything else is
vectorized over chunks of samples so memory stays bounded whatever the run's length.

Every distance is |p_i - p_j| = sqrt(dx*dx + dy*dy) computed by :func:`_distances`. The KD-tree
only proposes candidate pairs (with a small safety margin); the distance that is compared or
reported is always recomputed by that one formula, so the result is bit for bit the one of a
brute-force evaluation of the same definition.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

OBSTACLE_KINDS = ("circle", "rectangle")
CHUNK_ELEMENTS = 1 << 22
"""Agent-samples per vectorized block (about 32 MB per float64 array): bounds memory at any N, n."""
MARGIN = 1e-9
"""Relative widening of KD-tree search radii, so that rounding in the tree's own distance can
never leave out a pair that the exact formula would accept."""
DEFAULT_RADIUS_FACTOR = 0.5
DEFAULT_TOLERANCE_FACTOR = 0.05
"""SPEC 7 defaults, times the smaller buffer extent: body radius and goal tolerance."""


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle as the result file stores it; a circle's radius is ``half_size[0]``."""

    kind: str
    center: np.ndarray
    half_size: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in OBSTACLE_KINDS:
            raise ValueError(f"obstacle kind {self.kind!r}: expected one of {', '.join(OBSTACLE_KINDS)}")
        object.__setattr__(self, "center", np.asarray(self.center, dtype=float).reshape(2))
        object.__setattr__(self, "half_size", np.asarray(self.half_size, dtype=float).reshape(2))


# --------------------------------------------------------------------------- the pure function

def measures(time: np.ndarray, position: Any, radius: np.ndarray, goal: np.ndarray,
             goal_tolerance: np.ndarray, obstacles: Iterable[Obstacle] = (),
             regularized: np.ndarray | None = None, dropped_count: np.ndarray | None = None,
             complete: bool = True) -> dict:
    """Every measure of SPEC 6/7 as a JSON-ready dict (plain floats, ints, None and lists).

    ``position`` is (n, N, 2) and only ever sliced by sample ranges, so an h5py dataset works
    as well as an array and is read one chunk at a time. ``goal`` has NaN rows for agents
    without a fixed goal (leaders and free agents), which is what keeps them out of
    ``with_goal``, ``arrived`` and ``makespan``.
    """
    time = np.asarray(time, dtype=float)
    n, n_agents = int(position.shape[0]), int(position.shape[1])
    radius = _per_agent(radius, n_agents, "radius")
    goal = np.asarray(goal, dtype=float).reshape(n_agents, 2)
    tolerance = _per_agent(goal_tolerance, n_agents, "goal_tolerance")
    obstacles = list(obstacles)
    pairs = _pair_measures(position, radius)
    arrival = _arrival_times(time, position, goal, tolerance)
    has_goal = np.all(np.isfinite(goal), axis=1)
    goal_arrivals = [arrival[i] for i in np.flatnonzero(has_goal)]
    return {
        "n_agents": n_agents,
        "n_samples": n,
        "duration": float(time[-1]) if n else None,
        "complete": bool(complete),
        "min_distance": pairs["min_distance"],
        "collisions": pairs["collisions"],
        "obstacle_hits": _obstacle_hits(position, radius, obstacles),
        "with_goal": len(goal_arrivals),
        "arrived": sum(t is not None for t in goal_arrivals),
        "arrival_time": arrival,
        "makespan": _makespan(goal_arrivals),
        "regularized_fraction": _mean_flag(regularized),
        "max_dropped": _max_count(dropped_count),
    }


def _per_agent(values: Any, n_agents: int, name: str) -> np.ndarray:
    """One float per agent; a scalar is broadcast because scenarios give defaults that way."""
    array = np.broadcast_to(np.asarray(values, dtype=float), (n_agents,))
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(f"{name}: expected finite values >= 0 per agent, got {array}")
    return array


def _chunks(n: int, n_agents: int, per_agent: int = 1) -> Iterator[slice]:
    """Sample ranges holding about CHUNK_ELEMENTS agent-values each (at least one sample)."""
    step = max(1, CHUNK_ELEMENTS // max(1, n_agents * per_agent))
    for start in range(0, n, step):
        yield slice(start, min(n, start + step))


def _distances(points: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """|p_i - p_j| for each row (i, j) of ``pairs``: the one distance formula of this module."""
    delta = points[pairs[:, 0]] - points[pairs[:, 1]]
    return np.sqrt(delta[:, 0] * delta[:, 0] + delta[:, 1] * delta[:, 1])


# --------------------------------------------------------------------------- agent pairs

def _pair_measures(position: Any, radius: np.ndarray) -> dict:
    """Smallest centre distance and number of colliding pairs, one KD-tree per sample."""
    n, n_agents = position.shape[0], position.shape[1]
    if n_agents < 2 or n == 0:
        return {"min_distance": None, "collisions": 0}
    reach = 2.0 * float(radius.max()) * (1.0 + MARGIN)
    best, previous = math.inf, None
    colliding: list[np.ndarray] = []
    for block in _chunks(n, n_agents, 2):
        for points in np.asarray(position[block], dtype=float):
            best, keys = _sample_pairs(points, previous, radius, reach, best)
            previous = points
            if keys.size:
                colliding.append(keys)
        colliding = [np.unique(np.concatenate(colliding))] if colliding else []
    return {"min_distance": best, "collisions": int(colliding[0].size) if colliding else 0}


def _sample_pairs(points: np.ndarray, previous: np.ndarray | None, radius: np.ndarray,
                  reach: float, best: float) -> tuple[float, np.ndarray]:
    """One sample: the new running minimum distance and the keys i*N + j of colliding pairs.

    Only pairs closer than the running minimum can lower it, and one pair search out to
    max(collision reach, minimum) finds them together with the collision candidates. That search
    is cheap only while few pairs fall inside the minimum, which holds when no agent moved more
    than a quarter of it since the previous sample (every pair was at least the minimum there,
    so is at least half of it now: a packing bound), or when the minimum is already 0 and
    cannot fall. Otherwise, and at the first sample, the
    tree's nearest-neighbour distance of this sample bounds the search instead. The minimum is
    always taken over distances recomputed by :func:`_distances`.
    """
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    if previous is not None and (best == 0.0 or 4.0 * _largest_step(points, previous) < best):
        candidate = best
    else:
        candidate = float(tree.query(points, k=2)[0][:, 1].min())
    may_improve = candidate <= best * (1.0 + MARGIN)
    search = max(reach, candidate * (1.0 + MARGIN)) if may_improve else reach
    pairs = tree.query_pairs(search, output_type="ndarray")
    if pairs.size == 0:
        return best, np.empty(0, dtype=np.int64)
    pairs = pairs.astype(np.int64)
    distance = _distances(points, pairs)
    if may_improve:
        best = min(best, float(distance.min()))
    hit = distance < radius[pairs[:, 0]] + radius[pairs[:, 1]]
    low, high = np.minimum(pairs[hit, 0], pairs[hit, 1]), np.maximum(pairs[hit, 0], pairs[hit, 1])
    return best, low * len(points) + high


def _largest_step(points: np.ndarray, previous: np.ndarray) -> float:
    """Largest displacement of any agent between two samples."""
    delta = points - previous
    return float(np.sqrt(np.max(delta[:, 0] * delta[:, 0] + delta[:, 1] * delta[:, 1])))


# --------------------------------------------------------------------------- obstacles

def _obstacle_hits(position: Any, radius: np.ndarray, obstacles: list[Obstacle]) -> int:
    """Agents whose body disc met any obstacle at some sample (each agent counted once)."""
    n, n_agents = position.shape[0], position.shape[1]
    hit = np.zeros(n_agents, dtype=bool)
    if not obstacles:
        return 0
    for block in _chunks(n, n_agents, 2):
        points = np.asarray(position[block], dtype=float)
        for obstacle in obstacles:
            hit |= np.any(_body_meets(points, radius, obstacle), axis=0)
    return int(hit.sum())


def _body_meets(points: np.ndarray, radius: np.ndarray, obstacle: Obstacle) -> np.ndarray:
    """(samples, N) booleans: circle |p - c| < r + R; box: Euclidean distance to the box < r.

    The box distance clamps each axis at the half-size, so a centre diagonal to a corner is
    measured to the corner point, not by the larger axis gap (a component test would count
    bodies that only touch the bounding square of the corner).
    """
    delta = points - obstacle.center
    if obstacle.kind == "circle":
        distance = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])
        return distance < radius + obstacle.half_size[0]
    gap = np.maximum(np.abs(delta) - obstacle.half_size, 0.0)
    return np.sqrt(gap[..., 0] * gap[..., 0] + gap[..., 1] * gap[..., 1]) < radius


# --------------------------------------------------------------------------- goals

def _arrival_times(time: np.ndarray, position: Any, goal: np.ndarray,
                   tolerance: np.ndarray) -> list[float | None]:
    """Per agent, the first sample time from which it stays within tolerance to the end.

    Only the last sample at which each agent was outside matters, so the chunks are scanned in
    order keeping that index; "within" is |p - goal| <= tolerance (on the boundary counts).
    """
    n, n_agents = position.shape[0], position.shape[1]
    has_goal = np.all(np.isfinite(goal), axis=1)
    agents = np.flatnonzero(has_goal)
    last_outside = np.full(agents.size, -1, dtype=np.int64)
    if agents.size:
        for block in _chunks(n, agents.size, 2):
            delta = np.asarray(position[block], dtype=float)[:, agents] - goal[agents]
            outside = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1]) > tolerance[agents]
            rows = np.arange(block.start, block.stop)[:, None]
            last_outside = np.maximum(last_outside, np.max(np.where(outside, rows, -1), axis=0))
    arrival: list[float | None] = [None] * n_agents
    for agent, last in zip(agents.tolist(), last_outside.tolist()):
        if last + 1 < n:
            arrival[agent] = float(time[last + 1])
    return arrival


def _makespan(goal_arrivals: list[float | None]) -> float | None:
    """Latest arrival, only when every goal agent arrived; no goal agents means no makespan."""
    if not goal_arrivals or any(t is None for t in goal_arrivals):
        return None
    return max(goal_arrivals)


def _mean_flag(flags: np.ndarray | None) -> float | None:
    """Fraction of samples flagged nonzero; None for old files that did not record the flag."""
    if flags is None or np.size(flags) == 0:
        return None
    return float(np.mean(np.asarray(flags) != 0))


def _max_count(counts: np.ndarray | None) -> int | None:
    """Largest count, None when not recorded (old files) or no samples."""
    if counts is None or np.size(counts) == 0:
        return None
    return int(np.max(counts))


# --------------------------------------------------------------------------- from a run

def metrics_of(run: Any, source: str | None = None) -> dict:
    """The measures of a run read back from a result file (duck-typed, see module notes).

    ``source`` names the file in error messages; by default ``run.path`` when the run has one.
    SPEC 7 defaults stand in for parameters an older file does not carry: radius = half the
    smaller buffer extent, goal_tolerance = 0.05 x that extent, no goals.
    """
    name = source if source is not None else str(getattr(run, "path", None) or "the run")
    position = getattr(run, "position", None)
    if position is None or np.ndim(position) != 3:
        raise ValueError(f"metrics need an agent run (positions), {name} is a system run")
    n_agents = int(position.shape[1])
    parameters = run.parameters
    extent = np.min(np.asarray(parameters["buffer"], dtype=float).reshape(n_agents, 2), axis=1)
    radius = _parameter(parameters, "radius", DEFAULT_RADIUS_FACTOR * extent)
    tolerance = _parameter(parameters, "goal_tolerance", DEFAULT_TOLERANCE_FACTOR * extent)
    goal = _parameter(parameters, "goal", np.full((n_agents, 2), np.nan))
    return measures(run.time, position, radius, goal, tolerance,
                    obstacles=_obstacles(getattr(run, "obstacles", None)),
                    regularized=getattr(run, "regularized", None),
                    dropped_count=getattr(run, "dropped_count", None),
                    complete=bool(run.attrs.get("complete", False)))


def _parameter(parameters: dict, key: str, default: np.ndarray) -> np.ndarray:
    """A per-agent parameter, or its SPEC default when the file predates it."""
    value = parameters.get(key)
    return default if value is None else np.asarray(value, dtype=float)


def _obstacles(table: Any) -> list[Obstacle]:
    """Obstacles from a result file's `obstacles` group (a dict of per-obstacle arrays kind,
    center, half_size, as results.read_run gives it) or from a list of obstacles."""
    if not table:
        return []
    if isinstance(table, dict) and "kind" in table:
        return [Obstacle(str(k.decode() if isinstance(k, bytes) else k), c, h)
                for k, c, h in zip(table["kind"], table["center"], table["half_size"])]
    return [_as_obstacle(o) for o in table]


def _as_obstacle(item: Any) -> Obstacle:
    """An Obstacle from a reader's object or dict with kind, center and half_size."""
    if isinstance(item, Obstacle):
        return item
    get = item.get if isinstance(item, dict) else lambda key: getattr(item, key)
    kind = get("kind")
    kind = kind.decode() if isinstance(kind, bytes) else str(kind)
    return Obstacle(kind, get("center"), get("half_size"))


# --------------------------------------------------------------------------- text

def format_metrics(m: dict) -> str:
    """The terminal text of ``gplc metrics``: one measure per line, units and counts spelt out."""
    lines = [
        f"agents               {m['n_agents']}",
        f"samples              {m['n_samples']}" + _duration(m["duration"]),
        f"complete             {'yes' if m['complete'] else 'no (interrupted run: measures cover the samples written)'}",
        f"min distance         {_number(m['min_distance'], ' m', _no_distance(m))}",
        f"collisions           {m['collisions']} pair{'' if m['collisions'] == 1 else 's'}",
        f"obstacle hits        {m['obstacle_hits']} agent{'' if m['obstacle_hits'] == 1 else 's'}",
        f"arrived              {m['arrived']} of {m['with_goal']} with a goal",
        f"makespan             {_number(m['makespan'], ' s', _no_makespan(m))}",
        f"regularized          {_fraction(m['regularized_fraction'])}",
        f"max dropped          {'not recorded' if m['max_dropped'] is None else m['max_dropped']}",
    ]
    return "\n".join(lines)


def _number(value: float | None, unit: str, missing: str) -> str:
    return missing if value is None else f"{value:.6g}{unit}"


def _duration(duration: float | None) -> str:
    return "" if duration is None else f" over {duration:.6g} s"


def _no_distance(m: dict) -> str:
    return "n/a (one agent)" if m["n_agents"] < 2 else "n/a (no samples)"


def _no_makespan(m: dict) -> str:
    return "n/a (no goals)" if m["with_goal"] == 0 else "n/a (not every goal agent arrived)"


def _fraction(value: float | None) -> str:
    return "not recorded" if value is None else f"{100.0 * value:.3g} % of samples"
