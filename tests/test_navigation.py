"""Navigation (SPEC 7) against formulas and independent truth.

Goals and virtual leaders against the closed form of their linear target dynamics, the circle
obstacle against the overshoot analysis of Section 3 (eq. 24-26), the paper's head-on deadlock
claim, the neighbour limit against a brute-force count of its definition, every backend against
the Python reference, and the bad input of SPEC 7 at the command line.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from gplc_sym.analysis import overshoot_factor
from gplc_sym.cli import main
from gplc_sym.formulations import Structure, build_controller
from gplc_sym.laws import Law, law_of
from gplc_sym.metrics import metrics_of
from gplc_sym.navigation import path_state
from gplc_sym.record import Samples
from gplc_sym.results import read_run
from gplc_sym.run import run_scenario, samples_for
from gplc_sym.scenario import load_scenario
from gplc_sym.simulate import rk4

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "experiments" / "scenarios"
NORM = ["norm-centralized", "norm-decentralized"]
COMPONENT = ["component-centralized", "component-decentralized"]

SAME = 1e-9
"""python against fmu-cs: the same CasADi arithmetic in C, only the order of sums may differ
(measured: bit for bit on every case here but the formation, 4e-13 there)."""
ME_LEADER_BOUND = 4e-3
"""fmu-me against python on the leader scenario [m]: measured 1.6e-3 m. The difference is the
Python run's own error: fixed-step RK4 straddles each knot, where the leader's velocity jumps
(an O(h) kink), while ME stops at the knot (a time event): ME is 9.9e-9 m from the closed form."""
ME_CLOSED_FORM = 1e-6
"""fmu-me against the leader's closed form [m] (the ME solver's tolerance); measured 9.9e-9 m."""
COSIM_LEADER_BOUND = 0.05
"""fmu-cosim against python on the formation [m], the largest distance between the two runs'
positions: measured 3.2e-2 m (the zero-order hold of the navigation force over each 0.05 s
communication step; the robots never touch, so no control force acts)."""


def scenario_text(agents: list[dict], formulation: str = "norm-decentralized", duration: float = 10.0,
                  step: float = 0.01, output_interval: float | None = None, obstacles: list[dict] = (),
                  **parameters) -> str:
    """A scenario file: buffer 0.9, omega 4, zeta 1, max_speed 1.5, relax_time 0.5 unless given."""
    values = dict(mass=10.0, buffer=0.9, omega=4.0, zeta=1.0, max_speed=1.5, relax_time=0.5) | parameters
    lines = [f'formulation = "{formulation}"', f"duration = {duration!r}", f"step = {step!r}"]
    if output_interval is not None:
        lines.append(f"output_interval = {output_interval!r}")
    lines += ["", "[parameters]"] + [f"{k} = {_toml(v)}" for k, v in values.items()]
    for table, entries in (("obstacles", obstacles), ("agents", agents)):
        for entry in entries:
            lines += ["", f"[[{table}]]"] + [f"{k} = {_toml(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"


def _toml(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else repr(value)


def agent(position, goal=None, velocity=(0.0, 0.0), **more) -> dict:
    entry = {"position": list(map(float, position)), "velocity": list(map(float, velocity))}
    if goal is not None:
        entry["goal"] = list(map(float, goal))
    return entry | more


@pytest.fixture
def write(tmp_path):
    def write(text: str, name: str = "case.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path
    return write


def run(path: Path, backend: str = "python", formulation: str | None = None, overrides=()) -> Samples:
    """The samples of a run, straight from the backend (no file)."""
    scenario = load_scenario(path, formulation, overrides)
    return Samples.concatenate(list(samples_for(scenario, backend)[1]))


def positions(s: Samples) -> np.ndarray:
    return s.q.reshape(len(s), -1, 2)


def velocities(s: Samples) -> np.ndarray:
    return s.qd.reshape(len(s), -1, 2)


# ---------------------------------------------------------------- goals: the linear target dynamics

def target_dynamics(T: float) -> np.ndarray:
    """State matrix of u = p - p_T with v_pref = v_T + e / T unsaturated: u'' = -u'/T - u/T^2."""
    return np.array([[0.0, 1.0], [-1.0 / T ** 2, -1.0 / T]])


def test_lone_agent_near_its_goal_follows_the_closed_form(write):
    """Within max_speed * relax_time of the goal, v_pref = e / T: a linear 2nd-order system
    (natural frequency 1/T, damping 1/2), solved exactly by its matrix exponential."""
    T, V, mass = 0.5, 1.5, 7.0
    goal, start = np.array([1.0, 2.0]), np.array([1.3, 1.6])  # |e| = 0.5 < V T = 0.75
    path = write(scenario_text([agent(start, goal, mass=mass)], duration=6.0))
    s = run(path)
    t = s.time
    u0 = start - goal
    states = np.array([expm(target_dynamics(T) * tk) @ np.array([[1.0], [0.0]]) for tk in t])[:, :, 0]
    exact_p = goal + states[:, :1] * u0
    exact_v = states[:, 1:] * u0
    assert np.max(np.linalg.norm(exact_p - goal, axis=1)) / T < V  # never saturated: the premise holds
    np.testing.assert_allclose(positions(s)[:, 0], exact_p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(velocities(s)[:, 0], exact_v, rtol=0, atol=1e-9)
    exact_force = mass * ((goal - exact_p) / T - exact_v) / T
    np.testing.assert_allclose(s.applied_force.reshape(len(s), 2), exact_force, rtol=0, atol=1e-7)
    assert s.active_count.max() == 0 and np.all(s.control_force == 0)


@pytest.mark.parametrize("formulation", ["norm-decentralized", "component-centralized"])
def test_far_agent_cruises_at_max_speed(write, formulation):
    """Far from the goal v_pref = max_speed towards it: v = V (1 - exp(-t/T)) along the line."""
    T, V = 0.4, 2.0
    start, goal = np.array([-30.0, -40.0]), np.array([30.0, 40.0])  # 100 m apart, along (0.6, 0.8)
    path = write(scenario_text([agent(start, goal)], formulation, duration=20.0, max_speed=V, relax_time=T))
    s = run(path)
    t, direction = s.time[:, None], np.array([0.6, 0.8])
    # RK4's own error on exp(-t/T) with h/T = 1/40 is about V (h/T)^4 / 120 per time constant: 3e-9
    np.testing.assert_allclose(velocities(s)[:, 0], V * (1 - np.exp(-t / T)) * direction, rtol=0, atol=1e-8)
    np.testing.assert_allclose(positions(s)[:, 0], start + V * (t - T * (1 - np.exp(-t / T))) * direction,
                               rtol=0, atol=1e-8)
    speed = np.linalg.norm(velocities(s)[-1, 0])
    assert speed == pytest.approx(V, abs=1e-12)  # tends to max_speed with time constant relax_time


# ---------------------------------------------------------------- virtual leaders

KNOTS = [[1.0, 0.0, 0.0], [3.0, 2.0, 0.0], [5.0, 2.0, 3.0]]


def leader_state(t: float, knots=KNOTS) -> tuple[np.ndarray, np.ndarray]:
    """p_T, v_T of SPEC 7, written out segment by segment."""
    (t0, x0, y0), (t1, x1, y1), (t2, x2, y2) = knots
    if t < t0:
        return np.array([x0, y0]), np.zeros(2)
    if t < t1:
        v = np.array([x1 - x0, y1 - y0]) / (t1 - t0)
        return np.array([x0, y0]) + (t - t0) * v, v
    if t < t2:
        v = np.array([x2 - x1, y2 - y1]) / (t2 - t1)
        return np.array([x1, y1]) + (t - t1) * v, v
    return np.array([x2, y2]), np.zeros(2)


def test_leader_path_segments_waiting_and_knots():
    knots, t = ca.SX.sym("k", 3, 3), ca.SX.sym("t")
    p, v = path_state(knots, t)
    f = ca.Function("path", [knots, t], [p, v])
    for time in (-1.0, 0.0, 0.999, 1.0, 1.5, 2.999, 3.0, 3.5, 4.999, 5.0, 5.001, 100.0):
        p_T, v_T = (np.array(x).ravel() for x in f(np.array(KNOTS), time))
        expected_p, expected_v = leader_state(time)
        np.testing.assert_allclose(p_T, expected_p, rtol=0, atol=1e-15, err_msg=f"p_T({time})")
        np.testing.assert_array_equal(v_T, expected_v, err_msg=f"v_T({time})")
    # at a knot the velocity is the next segment's; after the last knot the leader waits
    assert list(np.array(f(np.array(KNOTS), 3.0)[1]).ravel()) == [0.0, 1.5]


def leader_closed_form(times: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """The agent that starts on the leader at rest: e = p_T - p obeys e'' = -e'/T - e/T^2
    between knots, and e' jumps by the jump of v_T at each knot (p' is continuous)."""
    A = target_dynamics(T)
    knot_times = [k[0] for k in KNOTS]
    e, de, now = np.zeros(2), np.zeros(2), -np.inf
    out_p, out_v = [], []
    events = sorted(set(knot_times))
    for tk in times:
        while events and events[0] <= tk:
            te = events.pop(0)
            if now > -np.inf:
                state = expm(A * (te - now)) @ np.stack([e, de])
                e, de = state[0], state[1]
            de = de + (leader_state(te)[1] - leader_state(te - 1e-9)[1])
            now = te
        if now == -np.inf:  # before t0: at rest on the first point
            out_p.append(np.array(KNOTS[0][1:])), out_v.append(np.zeros(2))
            continue
        state = expm(A * (tk - now)) @ np.stack([e, de])
        p_T, v_T = leader_state(tk)
        out_p.append(p_T - state[0]), out_v.append(v_T - state[1])
    return np.array(out_p), np.array(out_v)


LEADER_STEP = 0.01
LEADER_JUMP = math.hypot(1.0, 1.5)
"""Largest jump of the leader's velocity at a knot [m/s] (at t = 3 s: (1, 0) -> (0, 1.5))."""
LEADER_RK4_KINK = LEADER_STEP * LEADER_JUMP / 6
"""Bound [m] on fixed-step RK4 against the closed form for the leader. The step that ends on a
knot evaluates its last stage on the next segment (SPEC 7: at a knot, the next segment's), so
the agent reacts early by h/6 of a step: a velocity error of h/6 |jump| / T, which the error
dynamics (time constant T) turn into about h |jump| / 6 = 3.0e-3 m of position. An O(h) effect of
the kink, not of the law; measured 1.6e-3 m."""


@pytest.fixture(scope="module")
def leader_scenario(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("leader") / "leader.toml"
    path.write_text(scenario_text([agent((0.0, 0.0), leader=KNOTS)], duration=12.0, step=LEADER_STEP,
                                  output_interval=0.05, max_speed=5.0))
    return path


def test_agent_tracks_a_virtual_leader(leader_scenario):
    s = run(leader_scenario)
    p, v = positions(s)[:, 0], velocities(s)[:, 0]
    before = s.time < KNOTS[0][0]
    assert np.all(p[before] == 0.0) and np.all(v[before] == 0.0)  # waits at the first point
    exact_p, exact_v = leader_closed_form(s.time, 0.5)
    np.testing.assert_allclose(p, exact_p, rtol=0, atol=LEADER_RK4_KINK)
    np.testing.assert_allclose(v, exact_v, rtol=0, atol=LEADER_RK4_KINK / 0.5)
    error = np.linalg.norm(np.array([leader_state(t)[0] for t in s.time]) - p, axis=1)
    assert error.max() / 0.5 < 5.0  # |e| / T below max_speed: unsaturated, the closed form applies
    assert np.linalg.norm(p[-1] - KNOTS[-1][1:]) < 1e-3  # waits at the last knot: the agent settles there


def test_fmu_me_tracks_the_leader_closer_than_rk4(leader_scenario):
    """ME stops at each knot (a time event), so it is nearer the closed form than fixed-step RK4."""
    me, python = run(leader_scenario, "fmu-me"), run(leader_scenario)
    exact_p, _ = leader_closed_form(me.time, 0.5)
    me_error = np.abs(positions(me)[:, 0] - exact_p).max()
    rk4_error = np.abs(positions(python)[:, 0] - exact_p).max()
    assert me_error < ME_CLOSED_FORM < rk4_error
    assert np.abs(me.q - python.q).max() < ME_LEADER_BOUND


# ---------------------------------------------------------------- the right-hand rule

def right_hand_numpy(v_pref, p, others, velocities, angle, reach, target, clearance):
    """The rule as the README writes it, in numpy."""
    speed, remaining, weight = np.linalg.norm(v_pref), np.linalg.norm(target - p), 0.0
    for q, v in zip(others, velocities):
        d = q - p
        distance = np.linalg.norm(d)
        closing = np.clip(d @ (v_pref - v) / (distance * speed), 0, 1)
        before = np.clip((remaining + clearance - distance) / clearance, 0, 1)
        weight += max(0.0, 1 - distance / reach) * closing * before
    turn = -angle * min(1.0, weight)
    rotation = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    return rotation @ v_pref


def test_right_hand_turn_is_its_formula():
    from gplc_sym.navigation import right_hand_turn
    rng = np.random.default_rng(7)
    n = 5
    v, p, target = ca.SX.sym("v", 2), ca.SX.sym("p", 2), ca.SX.sym("target", 2)
    q, w = ca.SX.sym("q", 2, n), ca.SX.sym("w", 2, n)
    angle, reach, clearance = ca.SX.sym("angle"), ca.SX.sym("reach"), ca.SX.sym("clearance")
    out = right_hand_turn(v, p, [q[:, k] for k in range(n)], angle, reach, target, clearance,
                          [w[:, k] for k in range(n)])
    f = ca.Function("turn", [v, p, q, w, angle, reach, target, clearance], [out])
    for _ in range(200):
        args = (rng.normal(size=2), rng.normal(size=2) * 3, rng.normal(size=(2, n)) * 4, rng.normal(size=(2, n)),
                rng.uniform(0.1, 1.5), rng.uniform(1, 12), rng.normal(size=2) * 8, rng.uniform(0.5, 2))
        expected = right_hand_numpy(args[0], args[1], args[2].T, args[3].T, *args[4:])
        np.testing.assert_allclose(np.array(f(*args)).ravel(), expected, rtol=1e-12, atol=1e-12)
    # the turn only rotates: the preferred speed is kept, and it is clockwise (to the right)
    turned = np.array(f([1.0, 0.0], [0.0, 0.0], np.array([[2.0], [0.0]]) @ np.ones((1, n)), np.zeros((2, n)),
                        1.0, 10.0, [20.0, 0.0], 1.8)).ravel()
    assert np.linalg.norm(turned) == pytest.approx(1.0) and turned[1] == pytest.approx(-math.sin(1.0))


def kept_clear_numpy(v_pref, p, others, velocities, extents, own, margin, gain, max_speed):
    """"right-hand-clear"'s push as the README writes it, in numpy (v_pref already turned)."""
    u = v_pref.copy()
    for q, v, extent in zip(others, velocities, extents):
        d = q - p
        distance = np.linalg.norm(d)
        n = d / distance
        depth = own + extent + margin - distance
        u -= np.clip(depth / margin, 0, 1) * max(0.0, n @ (v_pref - v) + gain * depth) * n
    limit = max(max_speed, np.linalg.norm(v_pref))
    return u * min(1.0, limit / np.linalg.norm(u))


def test_clearance_push_is_its_formula():
    from gplc_sym.navigation import clearance_push, kept_clear
    rng = np.random.default_rng(11)
    n = 5
    v, p, q, w = ca.SX.sym("v", 2), ca.SX.sym("p", 2), ca.SX.sym("q", 2, n), ca.SX.sym("w", 2, n)
    extents, own, margin, gain, vmax = (ca.SX.sym(k, s) for k, s in
                                        (("extents", n), ("own", 1), ("margin", 1), ("gain", 1), ("vmax", 1)))
    push = sum((clearance_push(v, p, q[:, k], w[:, k], own + extents[k], margin, gain) for k in range(n)),
               ca.SX.zeros(2))
    f = ca.Function("clear", [v, p, q, w, extents, own, margin, gain, vmax], [kept_clear(v, push, vmax)])
    pushed = 0
    for _ in range(300):
        args = (rng.normal(size=2), rng.normal(size=2), rng.normal(size=(2, n)) * 2.5, rng.normal(size=(2, n)),
                rng.uniform(0.3, 1.0, n), rng.uniform(0.3, 1.0), rng.uniform(0.3, 1.5), rng.uniform(0, 3),
                rng.uniform(0.5, 2))
        expected = kept_clear_numpy(args[0], args[1], args[2].T, args[3].T, *args[4:])
        np.testing.assert_allclose(np.array(f(*args)).ravel(), expected, rtol=1e-12, atol=1e-12)
        pushed += not np.allclose(expected, args[0])
    assert pushed > 100, "the random neighbours must push"
    # the cap is no comparison: an agent cruising at max_speed sits on it, and a comparison there
    # would be a model-exchange event indicator at zero
    from gplc_sym.relations import find_relations
    assert find_relations([kept_clear(v, ca.SX.sym("push", 2), vmax)]) == []
    # one neighbour straight ahead, buffers touching, standing still: the agent backs off along
    # the line at gain * margin, and neither turns nor exceeds its speed
    out = np.array(f([1.0, 0.0], [0.0, 0.0], np.array([[1.8], [0.0]]) @ np.ones((1, 1)) * [1, 0, 0, 0, 0]
                     + np.array([[50.0], [0.0]]) @ np.ones((1, n)) * [0, 1, 1, 1, 1], np.zeros((2, n)),
                     [0.9] * n, 0.9, 1.2, 0.5, 1.5)).ravel()
    np.testing.assert_allclose(out, [-0.6, 0.0], atol=1e-12)


@pytest.mark.parametrize("engine", ["symbolic", "crowd"])
def test_neighbours_at_close_goals_settle_where_pull_and_push_balance(write, engine):
    """Two robots at rest on goals s = 2.4 m apart, inside each other's clearance zone (inner
    1.8 + margin 1.2 = 3 m): each backs out by delta until the pull (delta / relax_time, toward
    the other) equals the push, clip(depth / margin) (delta / relax_time + gain depth), with
    depth = 3 - (s + 2 delta). That is a quadratic in delta; its root in (0, 0.3) is where
    both robots stop (the other stands beyond the target, so the rule does not turn them, and
    the buffers never touch: no row, the navigation force alone)."""
    s, tau, gain, margin, inner = 2.4, 0.5, 2.0, 1.2, 1.8
    # delta / tau (1 - depth / margin) = gain depth^2 / margin, depth = inner + margin - s - 2 delta
    c0 = inner + margin - s
    roots = np.roots([-4 * gain / margin + 2 / (tau * margin),
                      1 / tau - c0 / (tau * margin) + 4 * gain * c0 / margin, -gain * c0 ** 2 / margin])
    delta = float(next(r.real for r in roots if abs(r.imag) < 1e-12 and 0 < r.real < c0 / 2))
    agents = [agent((-s / 2, 0.0), (-s / 2, 0.0)), agent((s / 2, 0.0), (s / 2, 0.0))]
    path = write(scenario_text(agents, duration=30.0, step=0.01, output_interval=0.5, relax_time=tau,
                               deadlock_resolution="right-hand-clear", engine=engine))
    samples = run(path)
    end = positions(samples)[-1]
    np.testing.assert_allclose(end, [[-s / 2 - delta, 0.0], [s / 2 + delta, 0.0]], atol=1e-9)
    assert samples.active_count.max() == 0
    assert 0.05 < delta < 0.2  # an offset far above the tolerance


# ---------------------------------------------------------------- a circle obstacle (Section 3 analysis)

OBSTACLE_R, BODY = 2.0, 0.9


@pytest.mark.parametrize("formulation", ["norm-centralized", "norm-decentralized", "component-decentralized"])
def test_agent_stops_at_a_circle_obstacle_as_the_analysis_predicts(write, formulation):
    """Goal behind a circle on the line through its centre; the agent cruises at V into it.

    Onset at |p - c| = D0 = r + R with g'(t_o) = 2 D0 V (norm rows g = D0^2 - |p - c|^2) or V
    (component rows g = dp_x, c = -D0); eq. 25-26: g_max - c = g'(t_o) F(zeta) / omega. The
    active row obeys its oscillator exactly whatever the navigation force, so only the onset
    between two RK4 steps separates the first peak from the analytic one. The component agent is
    pushed sideways too (the tie dp_y = 0 takes the upper branch) and, zeta being 1, ends locked
    at the box's corner.
    """
    V, omega, zeta = 1.5, 4.0, 1.0
    D0 = BODY + OBSTACLE_R
    text = scenario_text([agent((-20.0, 0.0), (10.0, 0.0))], formulation, duration=20.0, step=0.005,
                         obstacles=[{"kind": "circle", "center": [0.0, 0.0], "radius": OBSTACLE_R}],
                         buffer=BODY, omega=omega, zeta=zeta, max_speed=V)
    s = run(write(text))
    p = positions(s)[:, 0]
    distance = np.linalg.norm(p, axis=1)
    F = overshoot_factor(zeta)
    if formulation in NORM:
        g = D0 ** 2 - distance ** 2
        g_max = 2 * D0 * V * F / omega
        closest = math.sqrt(D0 ** 2 - g_max)
        assert np.abs(p[:, 1]).max() < 1e-12  # the row is radial: the agent keeps to the line
        assert distance.min() == pytest.approx(closest, abs=2e-3)
        assert distance[-1] == pytest.approx(D0, abs=1e-3)  # stops on the buffer's edge, pushing on
    else:
        g = p[:, 0] + D0  # the x row (upper branch, dp_x < 0): dp_x <= -D0
        g_max = V * F / omega
        closest = D0 - g_max
        assert -p[:, 0].max() == pytest.approx(closest, abs=2e-3)
    onset = np.argmax(g > 0)
    first_peak = g[onset:onset + np.argmax(np.diff(g[onset:]) < 0) + 1].max()
    # measured: 0.62 % (norm) and 0.67 % (component) below g_max at h = 0.005 s, first order in h
    assert first_peak == pytest.approx(g_max, rel=1e-2) and first_peak < g_max
    assert distance.min() > OBSTACLE_R + 0.5 * BODY  # the body never touches the obstacle


def test_first_peak_converges_to_the_analysis_at_first_order_in_the_step(write):
    """The peak's shortfall is the onset falling between RK4 stages: first order in h, so the
    Richardson extrapolation 2 g(h/2) - g(h) lands on the analytic g_max."""
    V, omega, D0 = 1.5, 4.0, BODY + OBSTACLE_R
    peaks = []
    for step in (0.005, 0.0025):
        text = scenario_text([agent((-20.0, 0.0), (10.0, 0.0))], "norm-decentralized", duration=15.0, step=step,
                             output_interval=0.005, buffer=BODY, omega=omega, max_speed=V,
                             obstacles=[{"kind": "circle", "center": [0.0, 0.0], "radius": OBSTACLE_R}])
        p = positions(run(write(text)))[:, 0]
        peaks.append((D0 ** 2 - np.sum(p ** 2, axis=1)).max())
    g_max = 2 * D0 * V * overshoot_factor(1.0) / omega
    assert peaks[0] / g_max - 1 == pytest.approx(-6.2e-3, abs=2e-4)  # measured -6.24e-3 at h = 0.005
    assert 2 * peaks[1] - peaks[0] == pytest.approx(g_max, rel=1e-5)


# ---------------------------------------------------------------- the paper's deadlock claim

@pytest.mark.parametrize("formulation", NORM + COMPONENT)
def test_head_on_pair_deadlocks_in_norm_and_passes_in_component_formulations(write, formulation):
    """Two robots head-on, each with its goal behind the other (zeta 0.5, the paper's underdamped
    case). Norm rows push only along the line of centres, which is the navigation's line: they
    stop face to face at the buffer distance. Component rows also push sideways (the
    tie dp_y = 0 takes the upper branch), so the robots slide past each other, each to its right.
    With zeta >= 1 the component pair instead stays stuck at the buffers' corner
    (experiments/navigation/deadlock_study.md)."""
    text = scenario_text([agent((-5.0, 0.0), (5.0, 0.0)), agent((5.0, 0.0), (-5.0, 0.0))], formulation,
                         duration=20.0, output_interval=0.05, zeta=0.5)
    path = write(text)
    out = path.with_suffix(".h5")
    run_scenario(load_scenario(path), out)
    result = read_run(out)
    m = metrics_of(result)
    p = result.position
    if formulation in NORM:
        assert (m["arrived"], m["with_goal"], m["makespan"]) == (0, 2, None)
        # Face to face is an equilibrium but, in norm-centralized, an unstable one: rounding errors
        # of 1e-18 m grow by e^(0.96 t) across the line (measured), so it leaves the axis after
        # about 44 s and then both arrive. Within 20 s it is still a deadlock to 1e-10 m.
        assert np.abs(p[:, :, 1]).max() < 1e-10
        # face to face at d = 2r: with zeta < 1 the row overshoots back out of contact and the
        # navigation pushes it in again, a small limit cycle (measured: 2.2 mm, 17 mm/s)
        late = result.time >= 10.0
        np.testing.assert_allclose(np.abs(p[late, :, 0]), 0.9, rtol=0, atol=3e-3)
        assert np.abs(result.velocity[late]).max() < 3e-2
    else:
        assert (m["arrived"], m["with_goal"]) == (2, 2) and m["makespan"] < 15.0
        assert p[:, 0, 1].min() < -0.5 and p[:, 1, 1].max() > 0.5  # both turned to their right
    assert m["collisions"] == 0


@pytest.mark.parametrize("formulation", COMPONENT)
def test_critically_damped_component_pair_locks_at_the_corner(write, formulation):
    """With zeta = 1 the head-on component pair never lets go (deadlock_study.md): the axis that
    closes last starts at g = c with g' > 0, so g - c = g'(t_o) t e^(-omega t) > 0 for ever, and the
    lateral axis overlapped by delta = 1.8 m at rest (u = 0 < omega delta) approaches its bound
    from inside too. Both rows stay active and hold the buffers' corner against the navigation."""
    text = scenario_text([agent((-5.0, 0.0), (5.0, 0.0)), agent((5.0, 0.0), (-5.0, 0.0))], formulation,
                         duration=20.0, output_interval=0.05, zeta=1.0)
    s = run(write(text))
    dp = positions(s)[:, 0] - positions(s)[:, 1]
    np.testing.assert_allclose(dp[-1], [-1.8, -1.8], atol=1e-6)  # the corner of the two squares
    locked = s.time > 6.0
    assert np.all(np.abs(dp[locked]) < 1.8)  # still overlapping on both axes: the rows stay active
    assert np.all(s.active_count[locked] > 0)
    assert np.linalg.norm(s.applied_force[-1]) > 10  # while the navigation keeps pulling
    assert np.abs(velocities(s)[-1]).max() < 1e-6


# ---------------------------------------------------------------- the neighbour limit

CROWD = [(1.4 * x, 1.4 * y) for x, y in
         [(-1.0, -0.4), (0.2, -0.9), (1.1, 0.1), (0.0, 0.6), (-1.2, 0.9), (1.4, 1.3), (-0.3, -2.0)]]
"""Seven robots packed closer than their buffers allow, each heading for its point reflection."""
SENSING = 2.5


def brute_force_dropped(p: np.ndarray, buffers: np.ndarray, k: int, sensing: float, norm: bool) -> int:
    """SPEC 7: agent a's candidates within the sensing radius, by (distance, index); the first k
    give rows; count the overlapping candidates that were left out (directed)."""
    dropped = 0
    for a in range(len(p)):
        others = [b for b in range(len(p)) if b != a]
        distance = {b: math.dist(p[a], p[b]) for b in others}
        candidates = sorted((b for b in others if distance[b] <= sensing), key=lambda b: (distance[b], b))
        for b in candidates[k:]:
            reach = buffers[a] + buffers[b]
            delta = np.abs(p[a] - p[b])
            overlap = distance[b] < reach[0] if norm else bool(np.all(delta < reach))
            dropped += overlap
    return dropped


@pytest.mark.parametrize("formulation", ["norm-decentralized", "component-decentralized"])
def test_dropped_count_is_the_brute_force_count_of_spec_7(write, formulation):
    goals = [(-x, -y) for x, y in CROWD]
    text = scenario_text([agent(p, g) for p, g in zip(CROWD, goals)], formulation, duration=3.0,
                         output_interval=0.01, max_neighbours=2, sensing_radius=SENSING)
    s = run(write(text))
    buffers = np.full((len(CROWD), 2), 0.9)
    expected = [brute_force_dropped(p, buffers, 2, SENSING, formulation in NORM) for p in positions(s)]
    np.testing.assert_array_equal(s.dropped_count, expected)
    assert max(expected) >= 3 and min(expected) < max(expected)  # the limit acts, and changes


@pytest.mark.parametrize("formulation", ["norm-decentralized", "component-decentralized"])
def test_a_limit_that_leaves_nobody_out_is_the_unlimited_law_bit_for_bit(write, formulation):
    agents = [agent(p, (-p[0], -p[1])) for p in CROWD]
    n = len(CROWD)
    runs = [run(write(scenario_text(agents, formulation, duration=2.0, max_neighbours=k), f"k{k}.toml"))
            for k in (n - 1, 50)]
    # the unlimited law, built from a Structure without any neighbour limit
    scenario = load_scenario(write(scenario_text(agents, formulation, duration=2.0), "free.toml"))
    limited = law_of(scenario)
    free = build_controller(Structure(formulation, n, 0, 1, None, False, "none"))
    law = Law(free, limited.p, limited.q0, limited.qd0, limited.layout, limited.formulation, {}, limited.row_units)
    unlimited = Samples.concatenate(list(rk4(law, scenario.n_steps, scenario.step)))
    for s in runs:
        for name in ("q", "qd", "control_force", "applied_force", "energy", "active_count", "dropped_count"):
            np.testing.assert_array_equal(getattr(s, name), getattr(unlimited, name), err_msg=name)
    assert unlimited.active_count.max() > 0 and unlimited.dropped_count.max() == 0


# ---------------------------------------------------------------- every backend

def _lone(write):
    return write(scenario_text([agent((1.3, 1.6), (1.0, 2.0), mass=7.0)], duration=3.0), "lone.toml")


def _obstacle(formulation):
    def make(write):
        return write(scenario_text([agent((-6.0, 0.3), (6.0, 0.0))], formulation, duration=8.0,
                                   obstacles=[{"kind": "circle", "center": [0.0, 0.0], "radius": 2.0}]),
                     f"obstacle_{formulation}.toml")
    return make


def _walls(write):
    return write(scenario_text([agent((-6.0, 0.4), (6.0, 0.4)), agent((6.0, -0.2), (-6.0, -0.2))],
                               "component-decentralized", duration=8.0, zeta=0.7, deadlock_resolution="right-hand",
                               obstacles=[{"kind": "rectangle", "center": [0.0, 3.0], "half_size": [8.0, 0.5]},
                                          {"kind": "rectangle", "center": [0.0, -3.0], "half_size": [8.0, 0.5]}]),
                 "walls.toml")


def _crowd(formulation):
    def make(write):
        agents = [agent(p, (-p[0], -p[1])) for p in CROWD]
        return write(scenario_text(agents, formulation, duration=4.0, max_neighbours=2, sensing_radius=SENSING,
                                   deadlock_resolution="right-hand"), f"crowd_{formulation}.toml")
    return make


def _swap(formulation):
    def make(write):
        path = SCENARIOS / "circle8.toml"
        text = path.read_text().replace("duration = 60.0", "duration = 8.0")
        return write(text.replace('formulation = "norm-decentralized"', f'formulation = "{formulation}"'),
                     f"swap_{formulation}.toml")
    return make


def _leader(write):
    return write(scenario_text([agent((0.0, 0.0), leader=KNOTS)], duration=8.0, max_speed=5.0), "leader.toml")


CASES = {"lone goal": _lone, "leader": _leader, "formation": lambda write: SCENARIOS / "formation.toml",
         "norm obstacle": _obstacle("norm-centralized"), "component obstacle": _obstacle("component-centralized"),
         "walls": _walls, "crowd norm": _crowd("norm-decentralized"),
         "crowd component": _crowd("component-decentralized"),
         "swap norm-decentralized": _swap("norm-decentralized"),
         "swap component-decentralized": _swap("component-decentralized")}


@pytest.mark.parametrize("case", CASES)
def test_fmu_cs_equals_python(write, case):
    path = CASES[case](write)
    fmu, python = run(path, "fmu-cs"), run(path)
    for name in ("q", "qd", "control_force", "applied_force", "energy"):
        np.testing.assert_allclose(getattr(fmu, name), getattr(python, name), rtol=0, atol=SAME, err_msg=name)
    for name in ("active_count", "dropped_count"):
        np.testing.assert_array_equal(getattr(fmu, name), getattr(python, name), err_msg=name)
    assert np.abs(python.applied_force).max() > 0


ME_OBSTACLE_BOUND = 5e-3
"""fmu-me against python on a lone agent meeting a circle obstacle off-centre [m]; measured
1.7e-3 m. Nothing branches (one agent, one row), so the difference is RK4's onset between two
stages, which ME locates as an event."""


def test_fmu_me_on_an_obstacle_within_its_bound(write):
    path = _obstacle("norm-decentralized")(write)
    me, python = run(path, "fmu-me"), run(path)
    deviation = np.abs(me.q - python.q).max()
    assert python.active_count.max() == 1 and deviation < ME_OBSTACLE_BOUND


def test_fmu_cosim_carries_the_navigation_force_within_its_bound():
    """The controller FMU computes f_nav and f_c, the plant FMU integrates them held over each
    communication step (the scenario's output_interval, 0.05 s)."""
    path = SCENARIOS / "formation.toml"
    co, python = run(path, "fmu-cosim"), run(path)
    deviation = np.linalg.norm(positions(co) - positions(python), axis=-1).max()
    assert deviation < COSIM_LEADER_BOUND
    np.testing.assert_allclose(positions(co)[-1], positions(python)[-1], atol=1e-3)  # both settle on the leader


# ---------------------------------------------------------------- bad input (SPEC 7)

GOOD_AGENT = {"position": [0.0, 0.0], "velocity": [0.0, 0.0]}
BAD = {
    "rectangle with a norm formulation": (
        scenario_text([agent((0, 0), (5, 0))], "norm-centralized",
                      obstacles=[{"kind": "rectangle", "center": [2.0, 0.0], "half_size": [1.0, 1.0]}]),
        "obstacles[0].kind"),
    "goal and leader": (
        scenario_text([agent((0, 0), (5, 0), leader=[[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]])]), "agents[0].leader"),
    "leader times not increasing": (
        scenario_text([agent((0, 0), leader=[[0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [2.0, 2.0, 0.0]])]),
        "agents[0].leader[2][0]"),
    "radius larger than the buffer": (
        scenario_text([agent((0, 0), (5, 0), radius=1.0)]), "agents[0].radius"),
    "default radius larger than the buffer": (
        scenario_text([agent((0, 0), (5, 0))], radius=1.0), "parameters.radius"),
    "unknown deadlock resolution": (
        scenario_text([agent((0, 0), (5, 0))], deadlock_resolution="left-hand"), "parameters.deadlock_resolution"),
    "negative clearance gain": (
        scenario_text([agent((0, 0), (5, 0))], deadlock_resolution="right-hand-clear", clearance_gain=-1.0),
        "parameters.clearance_gain"),
    "zero clearance margin": (
        scenario_text([agent((0, 0), (5, 0), clearance_margin=0.0)], deadlock_resolution="right-hand-clear"),
        "agents[0].clearance_margin"),
}


@pytest.mark.parametrize("what", BAD)
def test_bad_navigation_input_exits_2_names_the_key_writes_nothing(write, capsys, what):
    text, key = BAD[what]
    path = write(text)
    out = path.with_name("run.h5")
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert key in err and str(path) in err
    assert list(path.parent.glob("*.h5")) == [] and not out.exists()
