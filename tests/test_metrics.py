"""The measures of `gplc metrics` (SPEC 6/7): hand-made runs with known answers, and the
KD-tree path against a brute-force O(N^2) twin of the same definitions."""

import json
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from gplc_sym import metrics
from gplc_sym.metrics import Obstacle, format_metrics, measures, metrics_of

NAN = np.nan


def run_of(position, radius=0.25, goal=None, tolerance=0.1, obstacles=(), time=None, **extra):
    """measures() of positions (n, N, 2) with scalar-or-per-agent parameters filled in."""
    position = np.asarray(position, dtype=float)
    n, n_agents = position.shape[:2]
    time = np.arange(n, dtype=float) if time is None else np.asarray(time, dtype=float)
    goal = np.full((n_agents, 2), NAN) if goal is None else np.asarray(goal, dtype=float)
    return measures(time, position, np.broadcast_to(radius, (n_agents,)), goal,
                    np.broadcast_to(tolerance, (n_agents,)), list(obstacles), **extra)


def still(points, samples=1):
    """Agents standing at ``points`` for ``samples`` samples."""
    return np.repeat(np.asarray(points, dtype=float)[None], samples, axis=0)


def assert_plain(value):
    """JSON types only, not numpy scalars that merely subclass them."""
    if isinstance(value, dict):
        for item in value.values():
            assert_plain(item)
    elif isinstance(value, list):
        for item in value:
            assert_plain(item)
    else:
        assert value is None or type(value) in (bool, int, float, str), (value, type(value))


# --------------------------------------------------------------------------- agent pairs

def test_two_agents_passing_at_a_known_closest_distance():
    x = -2.0 + 0.5 * np.arange(9)  # the two meet at x = 0 in sample 4, 0.75 m apart in y
    position = np.stack([np.stack([x, 0 * x], -1), np.stack([-x, 0 * x + 0.75], -1)], axis=1)
    m = run_of(position, radius=0.25)
    assert m["min_distance"] == 0.75
    assert m["collisions"] == 0
    assert (m["n_agents"], m["n_samples"], m["duration"]) == (2, 9, 8.0)
    assert run_of(position, radius=0.375)["collisions"] == 0  # touching is not overlapping
    assert run_of(position, radius=np.nextafter(0.375, 1))["collisions"] == 1


def test_a_collision_at_one_sample_only_counts_the_pair_once():
    gaps = [1.0, 0.75, 0.49, 0.5, 0.49, 1.0]  # overlap (< 0.5) at samples 2 and 4
    position = np.array([[[0.0, 0.0], [g, 0.0], [10.0, 0.0]] for g in gaps])
    m = run_of(position, radius=0.25)
    assert m["collisions"] == 1
    assert m["min_distance"] == 0.49
    once = np.array([[[0.0, 0.0], [g, 0.0]] for g in [1.0, 0.49, 1.0]])
    assert run_of(once, radius=0.25)["collisions"] == 1
    touching = np.array([[[0.0, 0.0], [0.5, 0.0]]])
    assert run_of(touching, radius=0.25)["collisions"] == 0


def test_collisions_use_each_pairs_own_radii():
    position = still([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [5.9, 0.0]])
    radius = np.array([0.7, 0.2, 0.3, 0.3])  # 0-1: 1.0 < 0.9 no; 2-3: 0.9 < 0.6 no
    assert run_of(position, radius=radius)["collisions"] == 0
    radius = np.array([0.85, 0.2, 0.3, 0.61])  # 0-1: 1.0 < 1.05 yes; 2-3: 0.9 < 0.91 yes
    assert run_of(position, radius=radius)["collisions"] == 2


def test_one_agent_has_no_min_distance():
    m = run_of(still([[1.0, 2.0]], 3))
    assert m["min_distance"] is None
    assert m["collisions"] == 0
    assert "n/a (one agent)" in format_metrics(m)


def test_no_samples():
    m = run_of(np.zeros((0, 3, 2)), goal=np.zeros((3, 2)))
    assert (m["min_distance"], m["duration"], m["makespan"]) == (None, None, None)
    assert m["arrival_time"] == [None, None, None]
    assert (m["with_goal"], m["arrived"]) == (3, 0)


# --------------------------------------------------------------------------- obstacles

CIRCLE = Obstacle("circle", [0.0, 0.0], [1.0, 1.0])
BOX = Obstacle("rectangle", [10.0, 0.0], [1.0, 0.5])


def hits(point, obstacle, radius=0.25):
    return run_of(still([point]), radius=radius, obstacles=[obstacle])["obstacle_hits"]


def test_circle_obstacle_hit_and_missed_by_a_hair():
    assert hits([1.25, 0.0], CIRCLE) == 0  # |p - c| = r + R exactly: touching, not inside
    assert hits([np.nextafter(1.25, 0.0), 0.0], CIRCLE) == 1
    assert hits([0.0, -np.nextafter(1.25, 0.0)], CIRCLE) == 1
    assert hits([0.6, 0.8], CIRCLE, radius=np.nextafter(0.0, 1.0)) == 0  # |p| = 1 = R rounds to 1
    assert hits([0.0, 0.0], CIRCLE) == 1


def test_rectangle_obstacle_hit_and_missed_by_a_hair():
    assert hits([11.25, 0.0], BOX) == 0  # face at x = 11: distance 0.25 = r
    assert hits([np.nextafter(11.25, 0.0), 0.0], BOX) == 1
    assert hits([10.0, -0.75], BOX) == 0  # face at y = -0.5
    assert hits([10.0, np.nextafter(-0.75, 0.0)], BOX) == 1
    assert hits([10.3, 0.2], BOX) == 1  # centre inside the box


def test_rectangle_corner_uses_the_euclidean_distance():
    # 0.2 beyond both faces of the corner (11, 0.5): each axis gap < r, but the corner is
    # sqrt(0.08) = 0.283 > 0.25 away, so a per-axis test would be wrong here.
    assert hits([11.2, 0.7], BOX) == 0
    assert hits([11.15, 0.65], BOX) == 1  # 0.212 < 0.25
    assert hits([8.85, -0.65], BOX) == 1  # the opposite corner
    # (3/16, 4/16) from the corner (11, 0.5): exactly 5/16 away, every number exact in binary
    assert hits([11.1875, 0.75], BOX, radius=0.3125) == 0
    assert hits([11.1875, 0.75], BOX, radius=np.nextafter(0.3125, 1.0)) == 1


def test_obstacle_hits_count_agents_not_samples_or_obstacles():
    path = np.array([[[-3.0, 0.0], [20.0, 20.0]], [[0.0, 0.0], [20.0, 20.0]],
                     [[10.0, 0.0], [20.0, 20.0]], [[13.0, 0.0], [20.0, 20.0]]])
    m = run_of(path, obstacles=[CIRCLE, BOX])
    assert m["obstacle_hits"] == 1  # agent 0 meets both obstacles; agent 1 never any
    assert run_of(path)["obstacle_hits"] == 0


# --------------------------------------------------------------------------- goals

def test_arrival_that_leaves_the_tolerance_and_comes_back():
    distance = [1.0, 0.05, 0.2, 0.08, 0.1, 0.0]  # in at 1, out at 2, in for good from 3
    position = np.array([[[d, 0.0]] for d in distance])
    m = run_of(position, goal=[[0.0, 0.0]], tolerance=0.1, time=0.5 * np.arange(6))
    assert m["arrival_time"] == [1.5]
    assert (m["with_goal"], m["arrived"], m["makespan"]) == (1, 1, 1.5)


def test_leaving_at_the_end_is_not_arriving():
    position = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.5]]])
    m = run_of(position, goal=[[0.0, 0.0], [0.0, 0.0]], tolerance=0.1)
    assert m["arrival_time"] == [1.0, None]
    assert (m["with_goal"], m["arrived"], m["makespan"]) == (2, 1, None)
    assert "not every goal agent arrived" in format_metrics(m)


def test_makespan_is_the_last_arrival_and_arrival_at_time_zero():
    position = np.array([[[0.0, 0.0], [5.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]])
    m = run_of(position, goal=[[0.0, 0.0], [1.0, 0.0]], time=[0.0, 0.25, 0.5])
    assert m["arrival_time"] == [0.0, 0.25]
    assert m["makespan"] == 0.25


def test_no_goals():
    m = run_of(still([[0.0, 0.0], [3.0, 0.0]], 4))
    assert (m["with_goal"], m["arrived"], m["makespan"]) == (0, 0, None)
    assert m["arrival_time"] == [None, None]
    assert "n/a (no goals)" in format_metrics(m)


def test_leader_agents_are_not_counted():
    # agent 1 follows a virtual leader: its goal row is NaN (SPEC 5), whatever it does.
    position = still([[0.0, 0.0], [4.0, 4.0]], 3)
    m = run_of(position, goal=[[0.0, 0.0], [NAN, NAN]])
    assert m["arrival_time"] == [0.0, None]
    assert (m["with_goal"], m["arrived"], m["makespan"]) == (1, 1, 0.0)


# --------------------------------------------------------------------------- from a run

def agent_run(position, parameters, **fields):
    run = SimpleNamespace(time=np.arange(len(position), dtype=float), position=np.asarray(position, float),
                          regularized=None, dropped_count=None, parameters=parameters,
                          obstacles=[], attrs={"complete": True})
    for key, value in fields.items():
        setattr(run, key, value)
    return run


def test_metrics_of_applies_the_spec_defaults():
    # buffers [1, 0.6] and [2, 2]: radius 0.3 and 1.0, tolerance 0.03 and 0.1; no goals.
    buffer = np.array([[1.0, 0.6], [2.0, 2.0]])
    touching = agent_run(still([[0.0, 0.0], [1.3, 0.0]]), {"buffer": buffer})
    assert metrics_of(touching)["collisions"] == 0
    assert metrics_of(touching)["with_goal"] == 0
    closer = agent_run(still([[0.0, 0.0], [1.29, 0.0]]), {"buffer": buffer})
    assert metrics_of(closer)["collisions"] == 1
    goals = {"buffer": buffer, "goal": np.array([[0.03, 0.0], [1.4, 0.0]])}
    m = metrics_of(agent_run(still([[0.0, 0.0], [1.29, 0.0]]), goals))
    assert m["arrival_time"] == [0.0, None]  # 0.03 <= 0.03; 0.11 > 0.1


def test_metrics_of_reads_given_parameters_obstacles_and_flags():
    parameters = {"buffer": np.full((2, 2), 1.0), "radius": np.array([0.1, 0.1]),
                  "goal": np.array([[0.0, 0.0], [NAN, NAN]]), "goal_tolerance": np.array([0.2, 0.2])}
    obstacles = [{"kind": b"circle", "center": [0.0, 3.0], "half_size": [1.0, 1.0]},
                 SimpleNamespace(kind="rectangle", center=np.array([5.0, 0.0]), half_size=np.array([0.5, 0.5]))]
    run = agent_run(still([[0.15, 0.0], [5.55, 0.0]], 4), parameters, obstacles=obstacles,
                    regularized=np.array([0, 1, 0, 0], np.uint8), dropped_count=np.array([0, 3, 2, 0], np.int32),
                    attrs={"complete": np.bool_(False)})
    m = metrics_of(run)
    assert m["arrival_time"] == [0.0, None]
    assert (m["with_goal"], m["arrived"], m["obstacle_hits"], m["collisions"]) == (1, 1, 1, 0)
    assert (m["regularized_fraction"], m["max_dropped"], m["complete"]) == (0.25, 3, False)
    assert_plain(m)
    json.dumps(m)
    assert "interrupted" in format_metrics(m)


def test_metrics_of_old_files_have_no_flags():
    m = metrics_of(agent_run(still([[0.0, 0.0], [2.0, 0.0]], 2), {"buffer": np.ones((2, 2))}))
    assert (m["regularized_fraction"], m["max_dropped"]) == (None, None)
    assert format_metrics(m).count("not recorded") == 2


def test_metrics_of_a_system_run_is_refused():
    run = SimpleNamespace(time=np.arange(3.0), position=None, parameters={}, attrs={"complete": True})
    with pytest.raises(ValueError, match=r"metrics need an agent run \(positions\), pend\.h5 is a system run"):
        metrics_of(run, "pend.h5")
    del run.position
    run.path = "other.h5"
    with pytest.raises(ValueError, match="other.h5 is a system run"):
        metrics_of(run)


def test_unknown_obstacle_kind_is_refused():
    with pytest.raises(ValueError, match="triangle"):
        Obstacle("triangle", [0, 0], [1, 1])


def test_positions_straight_from_an_hdf5_dataset(tmp_path):
    rng = np.random.default_rng(3)
    position = rng.normal(size=(30, 12, 2))
    with h5py.File(tmp_path / "p.h5", "w") as handle:
        handle["position"] = position
    with h5py.File(tmp_path / "p.h5", "r") as handle:
        lazy = run_of(handle["position"], goal=np.zeros((12, 2)), tolerance=2.0, obstacles=[CIRCLE])
    assert lazy == run_of(position, goal=np.zeros((12, 2)), tolerance=2.0, obstacles=[CIRCLE])


def test_format_metrics_names_every_measure():
    m = run_of(still([[0.0, 0.0], [0.4, 0.0]], 2), goal=[[0.0, 0.0], [0.0, 0.0]], tolerance=0.5,
               regularized=np.array([1, 0], np.uint8), dropped_count=np.array([0, 1]))
    text = format_metrics(m)
    for label in ("agents", "samples", "complete", "min distance", "collisions", "obstacle hits",
                  "arrived", "makespan", "regularized", "max dropped"):
        assert label in text
    assert "0.4 m" in text and "1 pair\n" in text and "2 of 2" in text and "50 %" in text


# --------------------------------------------------------------------------- KD-tree vs brute force

def brute_force(position, radius):
    """O(N^2) per sample: every pair i < j, the same distance formula |p_i - p_j|."""
    i, j = np.triu_indices(position.shape[1], k=1)
    delta = position[:, i] - position[:, j]
    distance = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)
    colliding = np.any(distance < radius[i] + radius[j], axis=0)
    return float(distance.min()), int(colliding.sum())


def crowd(rng, kind, n=25, n_agents=60):
    """Random crowds; "grid" puts agents on a coarse lattice so that many distances tie,
    points coincide and distances equal radius sums exactly."""
    if kind == "grid":
        position = rng.integers(0, 16, size=(n, n_agents, 2)) * 0.5
        radius = rng.choice([0.25, 0.5, 0.75], size=n_agents)
    elif kind == "walk":  # small steps: the search bounded by the running minimum
        start = rng.random((n_agents, 2)) * 20.0
        position = start + np.cumsum(rng.normal(scale=0.01, size=(n, n_agents, 2)), axis=0)
        radius = rng.uniform(0.05, 0.4, size=n_agents)
    elif kind == "drift":  # a jittered lattice drifting slowly, bodies overlapping at times
        start = np.stack(np.meshgrid(np.arange(8.0), np.arange(8.0)), -1).reshape(-1, 2)[:n_agents]
        start = start + rng.normal(scale=0.05, size=start.shape)
        position = start + np.cumsum(rng.normal(scale=0.004, size=(n, n_agents, 2)), axis=0)
        radius = rng.uniform(0.3, 0.55, size=n_agents)
    else:  # jumps: every sample independent
        position = rng.normal(scale=3.0, size=(n, n_agents, 2))
        radius = rng.uniform(0.0, 0.3, size=n_agents)
    return position, radius


@pytest.mark.parametrize("kind", ["grid", "walk", "drift", "jump"])
@pytest.mark.parametrize("seed", range(6))
def test_kd_tree_equals_brute_force(kind, seed):
    position, radius = crowd(np.random.default_rng(seed), kind)
    m = run_of(position, radius=radius)
    assert (m["min_distance"], m["collisions"]) == brute_force(position, radius)


def test_kd_tree_equals_brute_force_with_coincident_agents():
    position = np.zeros((3, 5, 2))
    position[:, 3:] = [1.0, 1.0]
    m = run_of(position, radius=np.full(5, 0.1))
    assert (m["min_distance"], m["collisions"]) == brute_force(position, np.full(5, 0.1)) == (0.0, 4)


def test_chunking_changes_nothing(monkeypatch):
    rng = np.random.default_rng(11)
    position, radius = crowd(rng, "walk", n=40, n_agents=30)
    goal = position[-1] + rng.normal(scale=0.02, size=(30, 2))
    goal[::4] = NAN
    args = dict(radius=radius, goal=goal, tolerance=0.03, obstacles=[CIRCLE, BOX],
                regularized=rng.integers(0, 2, 40).astype(np.uint8), dropped_count=rng.integers(0, 9, 40))
    whole = run_of(position, **args)
    monkeypatch.setattr(metrics, "CHUNK_ELEMENTS", 7)
    assert run_of(position, **args) == whole
    assert whole["collisions"] == brute_force(position, radius)[1]


def test_ten_thousand_agents_on_a_lattice():
    # every neighbour of a unit lattice ties at distance 1: 19,800 pairs at the minimum per sample
    lattice = np.stack(np.meshgrid(np.arange(100.0), np.arange(100.0)), -1).reshape(-1, 2)
    position = still(lattice, 5)
    position[3, 0] = [0.25, 0.0]  # one agent steps towards its neighbour (1, 0) at one sample
    m = run_of(position, radius=0.4, goal=lattice, tolerance=0.0)
    assert m["min_distance"] == 0.75
    assert m["collisions"] == 1  # 0.75 < 0.8 for agent 0 with (1, 0); 1 >= 0.8 everywhere else
    assert m["arrival_time"][:2] == [4.0, 0.0]  # agent 0 is back on its goal at the last sample
    assert (m["with_goal"], m["arrived"], m["makespan"]) == (10_000, 10_000, 4.0)
