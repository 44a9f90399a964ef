"""The symbolic core against independent truth: hand derivations, finite differences, numpy."""

import casadi as ca
import numpy as np
import pytest

from gplc_sym import Constraint, Controller, System, kkt_step_numpy
from gplc_sym.formulations import build_controller

rng = np.random.default_rng(7)


def rows_at(controller, q, qd, t=0.0, p=None):
    p = controller.system.parameter_vector() if p is None else p
    M, f, A, b, g, c, active = (np.array(x, float) for x in controller.rows_function(q, qd, t, p))
    return M, f.ravel(), A.reshape(len(g), -1), b.ravel(), g.ravel(), c.ravel(), active.ravel()


def paper_params(controller, omega, zeta, buffer=6.0):
    return controller.system.parameter_vector({"omega": omega, "zeta": zeta, "buffer": [buffer] * 4})


@pytest.mark.parametrize("trial", range(5))
def test_norm_rows_equal_eq_16_17(trial):
    c = build_controller("norm-centralized", 2)
    omega, zeta, r = rng.uniform(0.5, 3), rng.uniform(0.2, 1.5), rng.uniform(1, 8)
    q, qd = rng.normal(size=4) * 5, rng.normal(size=4) * 5
    _, _, A, b, g, _, _ = rows_at(c, q, qd, p=paper_params(c, omega, zeta, r))
    dp, dv, d = q[:2] - q[2:], qd[:2] - qd[2:], 2 * r
    g_hand = d ** 2 - dp @ dp                                  # eq. 16
    g_dot = -2 * dp @ dv                                      # eq. 17, first line
    # eq. 17: g'' = -2 dp . dpdd - 2 dv . dv  ->  A = [-2 dp, 2 dp], rest moves to b_hat
    A_hand = np.concatenate([-2 * dp, 2 * dp])
    b_hand = 2 * dv @ dv - 2 * zeta * omega * g_dot - omega ** 2 * g_hand
    assert g[0] == pytest.approx(g_hand, rel=1e-13)
    np.testing.assert_allclose(A[0], A_hand, rtol=1e-13)
    assert b[0] == pytest.approx(b_hand, rel=1e-12)


@pytest.mark.parametrize("trial", range(6))
def test_component_rows_equal_eq_19_21(trial):
    c = build_controller("component-centralized", 2)
    omega, zeta, r = rng.uniform(0.5, 3), rng.uniform(0.2, 1.5), rng.uniform(3, 8)
    q, qd = rng.normal(size=4) * 3, rng.normal(size=4) * 5
    _, _, A, b, g, cc, active = rows_at(c, q, qd, p=paper_params(c, omega, zeta, r))
    dp, dv, rij = q[:2] - q[2:], qd[:2] - qd[2:], 2 * r
    overlap = abs(dp[0]) < rij and abs(dp[1]) < rij
    for k in range(2):
        upper = dp[k] <= 0                                    # eq. 20, tie to the upper branch
        sign = 1.0 if upper else -1.0                         # eq. 19: g^u = dp, g^l = -dp
        e = np.zeros(4)
        e[k], e[2 + k] = sign, -sign                          # eq. 21: g'' = +-(pdd_i - pdd_j)
        assert g[k] == pytest.approx(sign * dp[k])
        assert cc[k] == pytest.approx(-rij)
        np.testing.assert_array_equal(A[k], e)
        assert b[k] == pytest.approx(-2 * zeta * omega * sign * dv[k] - omega ** 2 * (sign * dp[k] + rij), rel=1e-12)
        assert active[k] == float(overlap and sign * dp[k] > -rij)


def test_tie_goes_to_the_upper_branch():
    c = build_controller("component-centralized", 2)
    _, _, A, _, g, _, active = rows_at(c, np.array([-5.0, 0, 5, 0]), np.zeros(4))
    assert g[1] == 0 and active[1] == 1 and A[1, 1] == 1.0   # y row upper: pushes y_0 down


def moving_circle_system() -> System:
    """A point mass kept inside a circle whose centre moves: a time-dependent constraint."""
    s = System("circle", 2)
    R, m = s.parameter("R", 3.0), s.parameter("m", 2.0)
    centre = ca.vertcat(ca.sin(2 * s.t), 0.5 * s.t ** 2)
    s.mass_matrix = m * ca.SX.eye(2)
    s.forces = ca.vertcat(1.0, -9.81 * m)
    s.add(Constraint(ca.sumsqr(s.q - centre), "<=", R ** 2, omega=3.0, zeta=0.7, name="inside"))
    return s


def test_time_dependent_row_matches_finite_differences():
    s = moving_circle_system()
    c = Controller(s)
    q, qd, qdd, t, h = np.array([2.5, 1.9]), np.array([0.4, -1.1]), np.array([0.3, 0.8]), 0.7, 1e-4
    _, _, A, b, g, cc, _ = rows_at(c, q, qd, t)
    g_of = lambda tau: float(c.rows_function(q + qd * tau + 0.5 * qdd * tau ** 2, qd, t + tau,
                                             s.parameter_vector())[4])
    g_dot = (g_of(h) - g_of(-h)) / (2 * h)
    g_ddot = (g_of(h) - 2 * g_of(0) + g_of(-h)) / h ** 2
    kappa = g_ddot - A[0] @ qdd                              # the part of g'' not linear in qdd
    b_fd = -kappa - 2 * 0.7 * 3.0 * g_dot - 9.0 * (g[0] - cc[0])
    assert b[0] == pytest.approx(b_fd, rel=1e-6)


def pendulum(duplicate: bool = False) -> System:
    s = System("pendulum", 2)
    L, m = s.parameter("L", 2.0), s.parameter("m", 3.0)
    s.mass_matrix = m * ca.SX.eye(2)
    s.forces = ca.vertcat(0, -9.81 * m)
    length = Constraint(ca.sumsqr(s.q), "==", L ** 2, omega=5.0, zeta=1.0, name="length")
    s.add(length, *([Constraint(ca.sumsqr(s.q), "==", L ** 2, omega=5.0, zeta=1.0, name="again")] if duplicate else []))
    return s


def assert_matches_twin(controller, q, qd, t=0.0, p=None, rtol=1e-8):
    r = controller(q, qd, t, p)
    M, f, A, b, _, _, active = rows_at(controller, q, qd, t, p)
    on = active > 0.5
    qdd, lam, f_c = kkt_step_numpy(M, f, A[on], b[on])
    scale = np.linalg.norm(qdd)
    assert np.linalg.norm(r.qdd - qdd) <= rtol * scale
    assert np.all(np.isfinite(r.lam)) and np.all(r.lam[~on] == 0)
    assert np.linalg.norm(r.lam[on] - lam) <= 1e-6 * max(np.linalg.norm(lam), 1e-300)
    assert np.linalg.norm(r.f_c - f_c) <= 1e-6 * max(np.linalg.norm(f_c), 1.0)
    return r


def test_pendulum_equality_matches_udwadia_kalaba():
    c = Controller(pendulum())
    r = assert_matches_twin(c, np.array([1.0, -1.5]), np.array([0.3, 0.2]), rtol=1e-12)
    assert not r.regularized


def test_duplicated_constraint_is_exact_and_not_flagged():
    c = Controller(pendulum(duplicate=True))
    r = assert_matches_twin(c, np.array([1.0, -1.5]), np.array([0.3, 0.2]))
    assert r.lam[0] == pytest.approx(r.lam[1], rel=1e-8)    # minimum norm splits the load evenly
    assert not r.regularized


def test_inconsistent_pair_gives_least_squares_compromise():
    s = System("conflict", 1)
    s.forces = ca.vertcat(2.0)
    s.add(Constraint(s.q[0], "<=", 0.0, omega=2.0, zeta=1.0, name="below_0"),
          Constraint(-s.q[0], "<=", -1.0, omega=3.0, zeta=0.5, name="above_1"))
    c = Controller(s)
    r = assert_matches_twin(c, np.array([0.5]), np.array([0.2]))
    assert r.active.tolist() == [1, 1] and r.regularized


def test_three_collinear_agents_norm_based():
    c = build_controller("norm-centralized", 3)
    q = np.array([-4.0, 0, 1, 0, 7, 0])
    qd = np.array([5.0, 0, 1, 0, -4, 0])
    r = assert_matches_twin(c, q, qd)
    assert r.active.tolist() == [1, 1, 1] and r.regularized
    assert np.abs(r.qdd[1::2]).max() <= 1e-8 * np.abs(r.qdd).max()   # collinear: no sideways push


def test_nearly_dependent_rows_stay_finite_and_say_so():
    s = System("near", 2)
    s.add(Constraint(s.q[0] + s.q[1], "==", 1.0, 2.0, 1.0, name="a"),
          Constraint(s.q[0] + (1 + 1e-11) * s.q[1], "==", 3.0, 2.0, 1.0, name="b"))
    r = Controller(s)(np.zeros(2), np.zeros(2), 0.0)
    assert np.all(np.isfinite(r.qdd)) and np.all(np.isfinite(r.lam)) and r.regularized


def test_no_active_row_is_free_motion():
    c = Controller(moving_circle_system())
    r = c(np.array([0.0, 0.0]), np.zeros(2), 0.0)
    assert r.active.tolist() == [0]
    np.testing.assert_allclose(r.qdd, [0.5, -9.81], rtol=1e-14)
    assert np.all(r.f_c == 0) and np.all(r.lam == 0)


def test_nan_in_a_dormant_row_does_not_leak():
    s = System("dormant", 1)
    s.add(Constraint(ca.sqrt(s.q[0]) - 10, "<=", 0.0, name="sqrt"))   # NaN for q < 0, inactive
    r = Controller(s)(np.array([-1.0]), np.array([0.0]), 0.0)
    assert np.all(np.isfinite(r.qdd)) and r.active.tolist() == [0]


def test_bad_constraints_are_refused():
    s = System("bad", 2)
    with pytest.raises(ValueError, match="sense"):
        Constraint(s.q[0], ">=", 0.0)
    with pytest.raises(ValueError, match="velocities"):
        s.add(Constraint(s.qd[0], "<=", 0.0, name="speed"))
        Controller(s)
