"""The example Systems of experiments/systems/ (SPEC 8), end to end, against independent truth.

pendulum       an equality (x^2 + y^2 == length^2) under gravity
moving_circle  a time-dependent inequality |q - c(t)|^2 <= R^2 under gravity
conflict       a leader-follower pair whose gap equality and safety inequality cannot both hold

The truth is written here, not taken from the library: rows derived by hand, a numpy
pseudo-inverse Udwadia-Kalaba step (eq. 9), a plain RK4, the closed-form solutions of the
stabilizing oscillator (eq. 12) and the work-energy theorem. Every bound states what it
measured on this machine and why it holds. Each scenario runs once per backend (module-scoped).
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache
from pathlib import Path

import fmpy
import h5py
import numpy as np
import pytest

from gplc_sym import System
from gplc_sym.cli import main
from gplc_sym.kkt import Controller, kkt_step_numpy
from gplc_sym.record import Samples
from gplc_sym.results import read_run
from gplc_sym.run import run_scenario, samples_for
from gplc_sym.scenario import load_scenario

SYSTEMS = Path(__file__).resolve().parents[1] / "experiments" / "systems"
EXAMPLES = {"pendulum": "pendulum", "moving_circle": "moving_circle", "conflict": "convoy"}
"""Scenario file stem -> the System's name (formulation system:NAME, FMU gplc_NAME_KIND)."""
CONSTRAINTS = {"pendulum": ["length"], "moving_circle": ["inside"], "conflict": ["leader", "gap", "safety"]}
PLANT_PARAMETERS = {"pendulum": {"m", "g"}, "moving_circle": {"m", "g"}, "conflict": {"m_leader", "m_follower", "drag"}}
"""The parameters the mass matrix and the applied forces depend on: all a plant FMU takes."""


@lru_cache(maxsize=None)
def scenario(example: str, overrides: tuple[str, ...] = ()):
    return load_scenario(SYSTEMS / f"{example}.toml", overrides=overrides)


def values(sc) -> dict[str, float]:
    """The scenario's parameters as plain numbers (every parameter of these Systems is scalar)."""
    return {name: v[0] for name, v in sc.parameters.items()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """run(example, backend): the scenario run once per backend, written by run_scenario, read back."""
    folder, done = tmp_path_factory.mktemp("system-runs"), {}

    def run(example: str, backend: str):
        if (example, backend) not in done:
            out = folder / f"{example}_{backend}.h5"
            run_scenario(scenario(example), out, backend)
            done[example, backend] = read_run(out)
        return done[example, backend]
    return run


def samples(sc, backend: str = "python") -> Samples:
    return Samples.concatenate(samples_for(sc, backend)[1])


# -- independent truth ------------------------------------------------------------------------

def udwadia_kalaba(M, f, A, b):
    """eq. 9 with a pseudo-inverse: qdd = a + M^-1/2 (A M^-1/2)^+ (b - A a); f_c = M (qdd - a)."""
    a = np.linalg.solve(M, f)
    if len(b) == 0:
        return a, np.zeros_like(a)
    w, V = np.linalg.eigh(M)
    m_inv_half = V @ np.diag(w ** -0.5) @ V.T
    qdd = a + m_inv_half @ np.linalg.pinv(A @ m_inv_half) @ (b - A @ a)
    return qdd, M @ (qdd - a)


def pendulum_law(p):
    """g = x^2 + y^2 - L^2, A = [2x, 2y], g' = 2 q.qd, b_hat = -2|qd|^2 - 2 zeta omega g' - omega^2 g."""
    m, gravity, L, omega, zeta = p["m"], p["g"], p["length"], p["omega"], p["zeta"]
    M, f = m * np.eye(2), np.array([0.0, -m * gravity])

    def law(t, q, qd):
        g, g_dot = q @ q - L ** 2, 2 * q @ qd
        b = -2 * qd @ qd - 2 * zeta * omega * g_dot - omega ** 2 * g
        return udwadia_kalaba(M, f, 2 * q[None, :], np.array([b]))
    return law


def circle_centre(p, t):
    """c(t), c'(t), c''(t) of the moving circle."""
    a, nu, lift = p["amplitude"], p["frequency"], p["lift"]
    t = np.asarray(t, float)
    return (np.stack([a * np.sin(nu * t), 0.5 * lift * t ** 2], -1),
            np.stack([a * nu * np.cos(nu * t), lift * t], -1),
            np.stack([-a * nu ** 2 * np.sin(nu * t), lift + 0 * t], -1))


def circle_row(p, t, q, qd):
    """g = |q - c|^2, A = 2 (q - c), g' = 2 (q - c).(qd - c'),
    b_hat = -2 |qd - c'|^2 + 2 (q - c).c'' - 2 zeta omega g' - omega^2 (g - R^2)."""
    c, c_dot, c_ddot = circle_centre(p, t)
    r, v = q - c, qd - c_dot
    g, g_dot = r @ r, 2 * r @ v
    b = -2 * v @ v + 2 * r @ c_ddot - 2 * p["zeta"] * p["omega"] * g_dot - p["omega"] ** 2 * (g - p["R"] ** 2)
    return g, 2 * r, b


def circle_law(p):
    M, f = p["m"] * np.eye(2), np.array([0.0, -p["m"] * p["g"]])

    def law(t, q, qd):
        g, A, b = circle_row(p, t, q, qd)
        if not g > p["R"] ** 2:  # inactive inside the circle
            return udwadia_kalaba(M, f, np.zeros((0, 2)), np.zeros(0))
        return udwadia_kalaba(M, f, A[None, :], np.array([b]))
    return law


def rk4_reference(law, sc) -> dict[str, np.ndarray]:
    """Classical RK4 of [q, qd, E] with the law at every stage; E' = f_c . qd. Samples every
    output_every steps, the control force evaluated at the sample."""
    n, h = sc.n, sc.step
    x = np.concatenate([sc.q0, sc.qd0, [0.0]])

    def deriv(t, x):
        qdd, f_c = law(t, x[:n], x[n:2 * n])
        return np.concatenate([x[n:2 * n], qdd, [f_c @ x[n:2 * n]]])

    out = []
    for k in range(sc.n_steps + 1):
        t = k * h
        if k % sc.output_every == 0:
            out.append((t, x[:n].copy(), x[n:2 * n].copy(), x[2 * n], law(t, x[:n], x[n:2 * n])[1]))
        if k == sc.n_steps:
            break
        k1 = deriv(t, x)
        k2 = deriv(t + h / 2, x + h / 2 * k1)
        k3 = deriv(t + h / 2, x + h / 2 * k2)
        k4 = deriv(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return dict(zip(("time", "q", "qd", "energy", "control_force"), (np.array(c) for c in zip(*out))))


def oscillator(e0, e_dot0, omega, zeta, t):
    """Solution of e'' + 2 zeta omega e' + omega^2 e = 0 and its envelope (zeta <= 1)."""
    t = np.asarray(t, float)
    decay = np.exp(-zeta * omega * t)
    if zeta == 1.0:
        return (e0 + (e_dot0 + omega * e0) * t) * decay, None
    wd = omega * math.sqrt(1 - zeta ** 2)
    B = (e_dot0 + zeta * omega * e0) / wd
    return decay * (e0 * np.cos(wd * t) + B * np.sin(wd * t)), math.hypot(e0, B) * decay


def overshoot_factor(zeta):
    """F(zeta): the peak of e for e(0) = 0, e'(0) = v is (v / omega) F(zeta) (0 < zeta < 1)."""
    s = math.sqrt(1 - zeta ** 2)
    return math.exp(-zeta / s * math.atan(s / zeta))


def max_abs(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


# -- pendulum: the equality, against the hand-derived reference --------------------------------

def test_pendulum_rows_are_the_hand_derivation():
    sc = scenario("pendulum")
    p, law = values(sc), Controller(sc.system)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd = rng.normal(size=2), rng.normal(size=2)
        M, f, A, b, g, c, active = (np.array(x) for x in law.rows_function(q, qd, 0.3, sc.parameter_vector()))
        g_dot = 2 * q @ qd
        np.testing.assert_allclose(A, [2 * q], rtol=1e-14)
        np.testing.assert_allclose(b, [[-2 * qd @ qd - 2 * p["zeta"] * p["omega"] * g_dot
                                        - p["omega"] ** 2 * (q @ q - p["length"] ** 2)]], rtol=1e-13)
        np.testing.assert_allclose(f.ravel(), [0, -p["m"] * p["g"]], rtol=1e-15)
        assert active.ravel().tolist() == [1.0]  # an equality is always active


@pytest.fixture(scope="module")
def pendulum_reference():
    sc = scenario("pendulum")
    return rk4_reference(pendulum_law(values(sc)), sc)


def test_pendulum_python_equals_the_independent_reference(runs, pendulum_reference):
    """Own rows, own pseudo-inverse KKT, own RK4 with the same step: measured 6e-16 (q), 2.4e-15
    (qd), 1.0e-13 N (control force), 4e-15 J (energy)."""
    run, ref = runs("pendulum", "python"), pendulum_reference
    np.testing.assert_array_equal(run.time, ref["time"])
    for name in ("q", "qd", "control_force", "energy"):
        assert max_abs(getattr(run, name), ref[name]) <= 1e-9, name
    assert run.active_count.tolist() == [1] * len(run.time)
    assert not run.regularized.any()
    # the rod pulls along the rod: f_c parallel to q
    cross = run.q[:, 0] * run.control_force[:, 1] - run.q[:, 1] * run.control_force[:, 0]
    assert np.max(np.abs(cross)) <= 1e-12 * np.max(np.abs(run.control_force))


def test_pendulum_constraint_error_follows_the_critically_damped_oscillator(runs):
    """The run starts 0.0244 m^2 off the circle at rest (g'(0) = 0), zeta = 1: the stabilization
    makes e = g - L^2 obey e'' + 2 omega e' + omega^2 e = 0, so e(t) = (e0 + omega e0 t) exp(-omega t)
    up to RK4 error (measured 9.8e-10 m^2 with omega h = 0.025)."""
    sc, run = scenario("pendulum"), runs("pendulum", "python")
    p = values(sc)
    e = run.constraint_value[:, 0] - p["length"] ** 2
    e0, e_dot0 = float(np.dot(sc.q0, sc.q0)) - p["length"] ** 2, 2 * float(np.dot(sc.q0, sc.qd0))
    assert e0 == pytest.approx(0.0244) and e_dot0 == 0.0
    predicted, _ = oscillator(e0, e_dot0, p["omega"], p["zeta"], run.time)
    assert max_abs(e, predicted) <= 1e-8
    assert np.all(np.abs(e) <= np.abs(e0) * (1 + p["omega"] * run.time) * np.exp(-p["omega"] * run.time) + 1e-8)
    assert np.max(np.abs(e[run.time >= 1.1])) < 1e-5   # what pendulum.toml says


@pytest.fixture(scope="module")
def underdamped_pendulum():
    """The pendulum with zeta = 0.2 and an initial velocity that violates g' = 0 (g'(0) = 1.6 m^2/s)."""
    sc = dataclasses.replace(scenario("pendulum", ("zeta=0.2",)), qd0=(1.0, 0.0))
    return sc, samples(sc)


def test_underdamped_constraint_drift_stays_in_the_oscillator_envelope(underdamped_pendulum):
    """e(t) = exp(-zeta omega t) (e0 cos wd t + (e0' + zeta omega e0) / wd sin wd t), envelope
    A exp(-zeta omega t): measured 1.7e-9 m^2 from the closed form, inside the envelope everywhere."""
    sc, run = underdamped_pendulum
    p = values(sc)
    assert p["zeta"] == 0.2
    e = run.value[:, 0] - p["length"] ** 2
    e0, e_dot0 = float(np.dot(sc.q0, sc.q0)) - p["length"] ** 2, 2 * float(np.dot(sc.q0, sc.qd0))
    predicted, envelope = oscillator(e0, e_dot0, p["omega"], p["zeta"], run.time)
    assert max_abs(e, predicted) <= 1e-8
    assert np.all(np.abs(e) <= envelope + 1e-8)
    assert np.max(np.abs(e)) > 0.1                         # it does drift, and it oscillates
    assert np.count_nonzero(np.diff(np.sign(e[run.time < 2.0]))) >= 5  # period 2 pi / wd = 0.64 s


def kinetic_energy_balance(run, p) -> np.ndarray:
    """KE(t) - KE(0) - work of gravity - work of the control force (the `energy` record)."""
    ke = 0.5 * p["m"] * np.sum(run.qd ** 2, axis=1)
    gravity_work = -p["m"] * p["g"] * (run.q[:, 1] - run.q[0, 1])
    return ke - ke[0] - gravity_work - run.energy


def test_pendulum_work_energy_balance(runs, underdamped_pendulum):
    """The ODE conserves KE + m g y - E exactly; RK4 conserves it to its global error O(h^4):
    measured 2.8e-8 J here (1.7e-9 J at h / 2: the factor 16 of h^4) and 9.2e-9 J for the
    underdamped run, whose rod force does 0.6 J of work. Bound 3e-7 J, 10x the larger."""
    sc = scenario("pendulum")
    for run in (runs("pendulum", "python"), underdamped_pendulum[1]):
        assert np.max(np.abs(kinetic_energy_balance(run, values(sc)))) <= 3e-7
    assert np.max(np.abs(underdamped_pendulum[1].energy)) > 0.3  # the balance is not 0 = 0


# -- pendulum on every backend -----------------------------------------------------------------

def test_pendulum_fmu_cs_equals_python(runs):
    """Same RK4 stages in generated C: measured bit for bit on q, qd and f_c, 1.2e-16 J on energy."""
    py, cs = runs("pendulum", "python"), runs("pendulum", "fmu-cs")
    np.testing.assert_array_equal(cs.time, py.time)
    for name in ("q", "qd", "energy", "control_force", "applied_force"):
        assert max_abs(getattr(cs, name), getattr(py, name)) <= 1e-9, name
    assert cs.active_count.tolist() == py.active_count.tolist()


def test_pendulum_fmu_me_agrees_with_python(runs):
    """fmpy's CVode at rtol 1e-10 against RK4 at h = 0.0025 s: the difference is RK4's error.
    Measured: q 2.3e-8 m, qd 8.4e-8 m/s, f_c 4.2e-7 N, energy 4.1e-8 J; bounds about 10x."""
    py, me = runs("pendulum", "python"), runs("pendulum", "fmu-me")
    np.testing.assert_allclose(me.time, py.time, rtol=0, atol=1e-12)
    for name, bound in (("q", 3e-7), ("qd", 1e-6), ("control_force", 5e-6), ("energy", 5e-7)):
        assert max_abs(getattr(me, name), getattr(py, name)) <= bound, name


def test_pendulum_fmu_cosim_within_the_hold_error(runs):
    """Controller FMU + plant FMU, the control force held over each communication step h (zero-order
    hold) while the closed loop re-evaluates it at every RK4 stage: an O(h) error. Measured over
    the 4 s run at h = 0.005 s: 0.0623 m in q (0.25 m/s in qd, 1.4 N in f_c, 0.66 J in energy);
    at h = 0.0025 s 0.0298 m, half of it. Bound 0.1 m at h = 0.005 s, and the halving."""
    py, co = runs("pendulum", "python"), runs("pendulum", "fmu-cosim")
    assert co.attrs["backend"] == "fmu-cosim"
    np.testing.assert_allclose(co.time, py.time, rtol=0, atol=1e-12)
    coarse = max_abs(co.q, py.q)
    assert coarse <= 0.1
    assert max_abs(co.applied_force, py.applied_force) == 0.0   # gravity, evaluated by the controller FMU
    fine = samples(scenario("pendulum", ("output_interval=0.0025",)), "fmu-cosim")
    assert 1.6 <= coarse / max_abs(fine.q[::2], py.q) <= 2.6      # O(h): measured 2.09


# -- moving circle: the time-dependent inequality -----------------------------------------------

def test_moving_circle_row_has_the_time_derivatives():
    """A and b_hat with the dg/dt and d^2g/dt^2 terms of the moving centre, against the hand
    derivation, at states inside (inactive) and outside (active)."""
    sc = scenario("moving_circle")
    p, law, pv = values(sc), Controller(sc.system), sc.parameter_vector()
    rng = np.random.default_rng(2)
    for k in range(6):
        t, qd = rng.uniform(0, 4), rng.normal(size=2)
        c, _, _ = circle_centre(p, t)
        q = c + rng.normal(size=2) * (1 if k % 2 else 3)
        _, _, A, b, g, _, active = (np.array(x) for x in law.rows_function(q, qd, t, pv))
        g_hand, A_hand, b_hand = circle_row(p, t, q, qd)
        np.testing.assert_allclose(g.ravel(), [g_hand], rtol=1e-13)
        np.testing.assert_allclose(A.ravel(), A_hand, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(b.ravel(), [b_hand], rtol=1e-12)
        assert active.ravel().tolist() == [1.0 if g_hand > p["R"] ** 2 else 0.0]


def test_moving_circle_python_equals_the_independent_reference(runs):
    """Measured 9e-16 m (q), 1.8e-15 m/s (qd), 5.4e-13 N (f_c), 4.8e-13 J (energy)."""
    sc, run = scenario("moving_circle"), runs("moving_circle", "python")
    ref = rk4_reference(circle_law(values(sc)), sc)
    for name in ("q", "qd", "control_force", "energy"):
        assert max_abs(getattr(run, name), ref[name]) <= 1e-9, name


def contact_episodes(run):
    """(first active sample, first inactive sample after it or None) of each contact."""
    active = run.constraint_active[:, 0].astype(bool)
    starts = np.flatnonzero(active[1:] & ~active[:-1]) + 1
    ends = np.flatnonzero(~active[1:] & active[:-1]) + 1
    return [(int(k), next((int(j) for j in ends if j > k), None)) for k in starts]


def free_flight_onset(sc, run, k0):
    """Onset time and rate g'(t_o) of the contact after sample k0, from free flight alone.

    Inside the circle the mass only falls: q(tau) = q + qd tau - g tau^2 / 2 exactly. Bisect
    |q(tau) - c(t + tau)|^2 = R^2 within the step that follows k0."""
    p = values(sc)
    fall = np.array([0.0, -p["g"]])

    def state(tau):
        t = run.time[k0] + tau
        c, c_dot, _ = circle_centre(p, t)
        return t, run.q[k0] + run.qd[k0] * tau + 0.5 * fall * tau ** 2 - c, run.qd[k0] + fall * tau - c_dot

    lo, hi = 0.0, run.time[k0 + 1] - run.time[k0]
    assert state(lo)[1] @ state(lo)[1] <= p["R"] ** 2 < state(hi)[1] @ state(hi)[1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if state(mid)[1] @ state(mid)[1] <= p["R"] ** 2 else (lo, mid)
    t_o, r, v = state(hi)
    return t_o, 2 * r @ v


def test_moving_circle_overshoot_is_the_stabilizations_prediction(runs):
    """Each contact starts at the free-flight crossing with rate v = g'(t_o); while active,
    e = |q - c|^2 - R^2 follows e = exp(-zeta omega tau) v / wd sin(wd tau), so it peaks at
    (v / omega) F(zeta) and the row switches off after half a damped period pi / wd.

    Measured (3 contacts, v = 47.6, 2.30, 0.102 m^2/s): peaks 7.2813 / 0.3545 / 0.0150 m^2 against
    predicted 7.2824 / 0.3521 / 0.0155; the whole episode within 2.4e-3 m^2 of the oscillator; the
    difference is the onset, taken by the fixed step at the first RK4 stage past the crossing (an
    O(h) shift). Bounds 5e-3 m^2; durations within 2 steps of pi / wd = 1.4664 s."""
    sc, run = scenario("moving_circle"), runs("moving_circle", "python")
    p = values(sc)
    omega, zeta, R = p["omega"], p["zeta"], p["R"]
    wd = omega * math.sqrt(1 - zeta ** 2)
    c, _, _ = circle_centre(p, run.time)
    e = np.sum((run.q - c) ** 2, axis=1) - R ** 2
    np.testing.assert_allclose(e, run.constraint_value[:, 0] - R ** 2, rtol=0, atol=1e-12)
    episodes = contact_episodes(run)
    assert len(episodes) == 3
    peaks = []
    for start, end in episodes:
        t_o, v = free_flight_onset(sc, run, start - 1)
        predicted_peak = v / omega * overshoot_factor(zeta)
        window = slice(start, end)
        tau = run.time[window] - t_o
        follows = np.exp(-zeta * omega * tau) * v / wd * np.sin(wd * tau)
        assert max_abs(e[window], follows) <= 5e-3
        assert abs(e[window].max() - predicted_peak) <= 5e-3
        if end is not None:
            assert abs(run.time[end] - t_o - math.pi / wd) <= 2 * sc.step
        peaks.append(predicted_peak)
    assert peaks[0] == pytest.approx(7.2824, abs=1e-3)
    # the mass never leaves the circle by more than the largest predicted overshoot
    assert np.max(np.sqrt(e + R ** 2)) <= math.sqrt(R ** 2 + max(peaks) + 5e-3)
    # and inside it the wall does nothing
    inside = run.constraint_active[:, 0] == 0
    assert np.all(run.control_force[inside] == 0) and np.all(e[inside] <= 0)


def test_moving_circle_work_energy_balance(runs):
    """The moving wall does 125 J of work on the mass. The balance holds to 5.1e-4 J (1.3e-4 J at
    h / 2): O(h^2), not h^4, because the control force jumps inside the few RK4 steps where the
    row switches on or off. Bound 2e-3 J."""
    run = runs("moving_circle", "python")
    assert run.energy[-1] > 100
    assert np.max(np.abs(kinetic_energy_balance(run, values(scenario("moving_circle"))))) <= 2e-3


def test_moving_circle_fmu_backends(runs):
    """fmu-cs: the same RK4 in C, measured bit for bit on q, 1.8e-15 J on energy. fmu-me locates
    each onset as an event where the fixed step cannot: measured 9.2e-4 m (q), 5.4e-3 m/s (qd),
    0.026 J (energy) from the RK4 reference; bounds 3e-3, 2e-2, 0.1."""
    py, cs, me = (runs("moving_circle", b) for b in ("python", "fmu-cs", "fmu-me"))
    for name in ("q", "qd", "energy", "control_force"):
        assert max_abs(getattr(cs, name), getattr(py, name)) <= 1e-9, name
    for name, bound in (("q", 3e-3), ("qd", 2e-2), ("energy", 0.1)):
        assert max_abs(getattr(me, name), getattr(py, name)) <= bound, name
    assert len(contact_episodes(me)) == 3


# -- conflict: the Udwadia-Kalaba compromise and the regularized flag ---------------------------

def hand_compromise(p, t, q, qd, safety_active):
    """The leader row alone fixes x_L'' = b_leader. The gap rows are D'' = b_gap and -D'' = b_safety
    (D = x_L - x_F); their least-squares compromise is D'' = (b_gap - b_safety) / 2."""
    omega, zeta = p["omega"], p["zeta"]
    D, D_dot = q[0] - q[1], qd[0] - qd[1]
    b_leader = -2 * zeta * omega * (qd[0] - p["speed"]) - omega ** 2 * (q[0] - p["speed"] * t)
    b_gap = -2 * zeta * omega * D_dot - omega ** 2 * (D - p["gap"])
    b_safety = 2 * zeta * omega * D_dot - omega ** 2 * (p["safe"] - D)
    D_ddot = (b_gap - b_safety) / 2 if safety_active else b_gap
    return np.array([b_leader, b_leader - D_ddot])


def test_conflict_step_is_the_udwadia_kalaba_compromise(runs):
    """At every sample the law's step against kkt_step_numpy (pseudo-inverse, eq. 9) and against the
    compromise by hand. Relative errors measured: qdd 1.2e-10 (of |a| + |qdd - a|, the terms qdd
    is the sum of: qdd itself tends to 0 as the convoy settles), recorded f_c 8.7e-10, recorded
    multipliers 9.6e-10 (minimum-norm). Bound 1e-8 (SPEC 1)."""
    sc, run = scenario("conflict"), runs("conflict", "python")
    p, law, pv = values(sc), Controller(sc.system), sc.parameter_vector()
    assert run.constraint_names == CONSTRAINTS["conflict"]
    for k, t in enumerate(run.time):
        q, qd = run.q[k], run.qd[k]
        M, f, A, b, _, _, active = (np.array(x) for x in law.rows_function(q, qd, t, pv))
        on, f, b = active.ravel() > 0.5, f.ravel(), b.ravel()
        assert on.tolist() == [True, True, bool(run.constraint_active[k, 2])]
        qdd, lam, f_c = kkt_step_numpy(M, f, A[on], b[on])
        a = np.linalg.solve(M, f)
        scale = np.linalg.norm(a) + np.linalg.norm(qdd - a)
        step = law(q, qd, t, pv)
        assert np.linalg.norm(step.qdd - qdd) <= 1e-8 * scale
        assert np.linalg.norm(hand_compromise(p, t, q, qd, on[2]) - qdd) <= 1e-12 * scale
        assert np.linalg.norm(run.control_force[k] - f_c) <= 1e-8 * np.linalg.norm(f_c)
        full = np.zeros(3)
        full[on] = lam
        assert np.linalg.norm(run.constraint_multiplier[k] - full) <= 1e-8 * np.linalg.norm(full)


def test_conflict_regularized_exactly_while_the_rows_conflict(runs):
    """regularized is 1 at every sample where "safety" is active (from t = 0.58 s, the first sample
    after the gap crosses 2 m at 0.572 s: 243 of 301 samples) and 0 before, on python, fmu-cs and
    fmu-me alike. The compromise settles the gap at (gap + safe) / 2 = 1.5 m; the two multipliers
    are equal and opposite; the leader keeps its speed."""
    sc = scenario("conflict")
    p = values(sc)
    for backend in ("python", "fmu-cs", "fmu-me"):
        run = runs("conflict", backend)
        safety = run.constraint_active[:, 2]
        assert 0 < safety.sum() < len(safety) and safety[0] == 0 and safety[-1] == 1, backend
        np.testing.assert_array_equal(run.regularized, safety, err_msg=backend)
        assert run.active_count.tolist() == (2 + safety).tolist()
    run = runs("conflict", "python")
    gap = run.q[:, 0] - run.q[:, 1]
    assert gap[0] == 4.0 and gap[-1] == pytest.approx((p["gap"] + p["safe"]) / 2, abs=2e-4)
    onset = int(np.argmax(run.constraint_active[:, 2]))
    assert gap[onset - 1] >= p["safe"] > gap[onset]
    lam = run.constraint_multiplier[-1]
    assert lam[1] == pytest.approx(-lam[2], rel=1e-9) and lam[1] > 0.4
    assert max_abs(run.q[:, 0], p["speed"] * run.time) <= 1e-9


def test_conflict_fmu_backends(runs):
    """fmu-cs: measured q 8.7e-14 m, qd 5.5e-13 m/s, energy 7.8e-12 J, f_c 1.4e-9 N of 49 N: the
    regularized solve amplifies the last bits of the C (eps = 1e-5 of the row scale), so the force
    is compared relative to its size (2.9e-11). fmu-me: q 9.6e-6 m, qd 9.4e-5 m/s, f_c 7.3e-4 N,
    energy 4.4e-4 J; bounds about 10x."""
    py, cs, me = (runs("conflict", b) for b in ("python", "fmu-cs", "fmu-me"))
    for name in ("q", "qd", "energy"):
        assert max_abs(getattr(cs, name), getattr(py, name)) <= 1e-9, name
    assert max_abs(cs.control_force, py.control_force) <= 1e-9 * np.max(np.abs(py.control_force))
    for name, bound in (("q", 1e-4), ("qd", 1e-3), ("control_force", 1e-2), ("energy", 5e-3)):
        assert max_abs(getattr(me, name), getattr(py, name)) <= bound, name


# -- the result file -------------------------------------------------------------------------------

@pytest.mark.parametrize("example", list(EXAMPLES))
def test_result_file_layout(runs, example):
    run = runs(example, "python")
    sc, names = scenario(example), CONSTRAINTS[example]
    n, m = len(run.time), len(names)
    with h5py.File(run.path, "r") as h5:
        assert h5.attrs["formulation"] == f"system:{EXAMPLES[example]}"
        assert h5.attrs["backend"] == "python" and bool(h5.attrs["complete"])
        assert h5.attrs["format"] == "gplc-run" and h5.attrs["format_version"] == 2
        shapes = {"time": (n,), "q": (n, 2), "qd": (n, 2), "control_force": (n, 2), "applied_force": (n, 2),
                  "energy": (n,), "active_count": (n,), "regularized": (n,),
                  "constraints/value": (n, m), "constraints/multiplier": (n, m), "constraints/active": (n, m)}
        for dataset, shape in shapes.items():
            assert h5[dataset].shape == shape, dataset
            assert "unit" in h5[dataset].attrs, dataset
        assert "position" not in h5 and "velocity" not in h5
        assert h5["active_count"].dtype == np.int32
        assert h5["regularized"].dtype == np.uint8 and h5["constraints/active"].dtype == np.uint8
        assert [x.decode() if isinstance(x, bytes) else x for x in h5["constraints/name"][()]] == names
    assert run.constraint_names == names
    assert n == round(sc.duration / sc.output_interval) + 1
    assert run.time[-1] == pytest.approx(sc.duration)
    for name, value in sc.parameters.items():
        assert np.ravel(run.parameters[name]).tolist() == list(value), name
    np.testing.assert_array_equal(run.active_count, run.constraint_active.sum(axis=1))


def test_result_file_applied_force_is_gravity(runs):
    for example in ("pendulum", "moving_circle"):
        p, run = values(scenario(example)), runs(example, "python")
        np.testing.assert_array_equal(run.applied_force, np.tile([0.0, -p["m"] * p["g"]], (len(run.time), 1)))
    p, run = values(scenario("conflict")), runs("conflict", "python")
    np.testing.assert_allclose(run.applied_force, -p["drag"] * run.qd, rtol=1e-15)


@pytest.mark.parametrize("backend", ["fmu-cs", "fmu-me", "fmu-cosim"])
def test_every_backend_writes_a_system_file(runs, backend):
    run = runs("pendulum", backend)
    assert run.attrs["formulation"] == "system:pendulum" and run.attrs["backend"] == backend
    assert run.constraint_names == ["length"] and run.complete


# -- the command line ------------------------------------------------------------------------------

@pytest.mark.parametrize("example", list(EXAMPLES))
def test_gplc_simulate_each_example(tmp_path, capsys, example):
    out = tmp_path / "run.h5"
    assert main(["simulate", str(SYSTEMS / f"{example}.toml"), "--set", "duration=0.5", "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"{out}: {example}, system:{EXAMPLES[example]}")
    run = read_run(out)
    assert run.attrs["formulation"] == f"system:{EXAMPLES[example]}" and run.time[-1] == pytest.approx(0.5)
    assert "duration = 0.5" in run.attrs["scenario"]


def test_gplc_simulate_default_output_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(SYSTEMS / "pendulum.toml"), "--set", "duration=0.1"]) == 0
    assert (tmp_path / "pendulum_system-pendulum_python.h5").is_file()


@pytest.mark.parametrize("kind", ["cs", "me", "controller", "plant"])
@pytest.mark.parametrize("example", list(EXAMPLES))
def test_gplc_build_each_example(tmp_path, capsys, example, kind):
    """Every kind builds, is the FMI 2.0 interface it says, and takes the parameters by their names
    with the scenario's values as defaults."""
    assert main(["build", str(SYSTEMS / f"{example}.toml"), "--kind", kind, "--out", str(tmp_path)]) == 0
    path = tmp_path / f"gplc_{EXAMPLES[example]}_{kind}.fmu"
    assert capsys.readouterr().out.startswith(f"{path}: {kind} FMU of {example}")
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
    md = fmpy.read_model_description(str(path))
    assert md.fmiVersion == "2.0"
    assert (md.modelExchange is not None) == (kind == "me")
    variables = {v.name: v for v in md.modelVariables}
    if kind == "controller":
        assert {"q[0]", "q[1]", "qd[0]", "qd[1]"} <= {n for n, v in variables.items() if v.causality == "input"}
    else:
        assert "energy" in variables
    if kind == "plant":  # the dynamics alone: control forces in, only the parameters of M and f
        assert {"f_c[0]", "f_c[1]"} <= {n for n, v in variables.items() if v.causality == "input"}
        declared = {n for n, v in variables.items() if v.causality == "parameter"}
        assert declared & set(scenario(example).parameters) == PLANT_PARAMETERS[example]
    if kind in ("cs", "me", "controller"):
        for name, value in scenario(example).parameters.items():
            assert variables[name].causality == "parameter" and float(variables[name].start) == value[0], name


MODEL_NOT_A_SYSTEM = "def build():\n    return 42\n"


def bad_input_cases(tmp_path: Path):
    """(what, scenario text, extra args, words the message must contain)."""
    (tmp_path / "pendulum.py").write_text((SYSTEMS / "pendulum.py").read_text())
    (tmp_path / "not_a_system.py").write_text(MODEL_NOT_A_SYSTEM)
    good = (SYSTEMS / "pendulum.toml").read_text()
    return {
        "missing model file": (good.replace('"pendulum.py:build"', '"gone.py:build"'), [], ["model", "gone.py"]),
        "missing function": (good.replace('"pendulum.py:build"', '"pendulum.py:make"'), [], ["model", "make"]),
        "not a System": (good.replace('"pendulum.py:build"', '"not_a_system.py:build"'), [],
                         ["model", "System", "int"]),
        "q too short": (good.replace("q = [0.8, -0.62]", "q = [0.8]"), [], ["initial.q", "2 numbers"]),
        "qd too long": (good.replace("qd = [0.0, 0.0]", "qd = [0.0, 0.0, 0.0]"), [], ["initial.qd", "2 numbers"]),
        "unknown parameter": (good.replace("zeta = 1.0", "zeta = 1.0\nradius = 2.0"), [], ["parameters.radius"]),
        "unknown parameter by --set": (good, ["--set", "radius=2"], ["radius"]),
    }


BAD_INPUT = ["missing model file", "missing function", "not a System", "q too short", "qd too long",
             "unknown parameter", "unknown parameter by --set"]


@pytest.mark.parametrize("command", ["simulate", "build"])
@pytest.mark.parametrize("what", BAD_INPUT)
def test_bad_system_input_exits_2_names_it_writes_nothing(tmp_path, capsys, what, command):
    text, extra, words = bad_input_cases(tmp_path)[what]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / ("run.h5" if command == "simulate" else "fmus")
    before = set(tmp_path.iterdir())
    assert main([command, str(path), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"gplc {command}: error: {path}") and err.count("\n") == 1, err
    for word in words:
        assert word in err, (word, err)
    assert set(tmp_path.iterdir()) == before   # no result file, no FMU folder


def test_not_a_system_is_refused_by_the_loader(tmp_path):
    """The loader itself (not only the command line) refuses it, naming the type."""
    from gplc_sym.scenario import ScenarioError
    (tmp_path / "m.py").write_text(MODEL_NOT_A_SYSTEM)
    text = (SYSTEMS / "pendulum.toml").read_text().replace('"pendulum.py:build"', '"m.py:build"')
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ScenarioError, match="must return a gplc_sym.System, got int"):
        load_scenario(tmp_path / "s.toml")


def test_models_return_systems_with_parameters_by_name():
    for example, name in EXAMPLES.items():
        system = scenario(example).system
        assert isinstance(system, System) and system.name == name
        assert [c.name for c in system.constraints] == CONSTRAINTS[example]
        assert set(scenario(example).parameters) == set(system.parameter_names)
