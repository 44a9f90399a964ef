"""Any number of agents in every formulation; the decentralized partition against numpy."""

import numpy as np
import pytest

from gplc_sym import kkt_step_numpy
from gplc_sym.formulations import agent_parameters, build_controller
from gplc_sym.laws import Law
from gplc_sym.record import Layout, Samples
from gplc_sym.simulate import rk4

from conftest import FORMULATIONS

rng = np.random.default_rng(3)


def crossing(n_agents: int, radius: float = 20.0, speed: float = 8.0):
    """Agents on a circle, each heading for the antipode: every pair meets near the centre."""
    angle = 2 * np.pi * np.arange(n_agents) / n_agents + 0.1
    p = radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return p.ravel(), (-speed * p / radius).ravel()


def centralized_rows(formulation, q, qd, p, n_agents):
    """The centralized pair rows of the same pair constraint, evaluated by its rows Function."""
    central = build_controller(formulation.replace("decentralized", "centralized"), n_agents)
    M, f, A, b, g, c, active = (np.array(x, float) for x in central.rows_function(q, qd, 0.0, p))
    return central.names, A.reshape(len(g), -1), b.ravel(), active.ravel()


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_four_agent_crossing(formulation):
    n = 5
    c = build_controller(formulation, n)
    masses = np.array([10.0, 12.0, 8.0, 15.0, 10.0])
    buffers = np.full((n, 2), 3.0)
    p = agent_parameters(c.system, masses, buffers, omega=2.0, zeta=0.9)
    q0, qd0 = crossing(n)
    law = Law(c, p, q0, qd0, Layout.agents(n), formulation, {}, ("", ""))
    run = Samples.concatenate(rk4(law, 1000, 0.005, every=10))
    position, velocity = run.q.reshape(len(run), n, 2), run.qd.reshape(len(run), n, 2)
    assert np.all(np.isfinite(position)) and run.active_count.max() >= 2
    kinetic = 0.5 * (masses[None, :, None] * velocity ** 2).sum(axis=(1, 2))
    assert run.energy[-1] == pytest.approx(kinetic[-1] - kinetic[0], rel=1e-3)
    dist = np.linalg.norm(position[:, :, None] - position[:, None, :], axis=-1)
    dist[:, np.arange(n), np.arange(n)] = np.inf
    assert dist.min() > 1.0                                  # nobody passes through anybody
    if "centralized" in formulation and not formulation.endswith("decentralized"):
        # a centralized law exchanges only internal forces: total momentum is conserved
        momentum = (masses[None, :, None] * velocity).sum(axis=1)
        np.testing.assert_allclose(momentum, momentum[:1].repeat(len(momentum), 0), atol=1e-8)


@pytest.mark.parametrize("formulation", ["component-decentralized", "norm-decentralized"])
def test_partitioned_kernel_matches_numpy(formulation):
    n = 4
    c = build_controller(formulation, n)
    masses = rng.uniform(5, 20, n)
    buffers = rng.uniform(2, 5, (n, 2)) if formulation.startswith("component") else np.repeat(rng.uniform(2, 5, (n, 1)), 2, 1)
    p = agent_parameters(c.system, masses, buffers, omega=1.7, zeta=0.6)
    q = rng.uniform(-4, 4, 2 * n)
    qd = rng.normal(size=2 * n) * 3
    r = c(q, qd, 0.0, p)
    names, A, b, active = centralized_rows(formulation, q, qd, p, n)
    for a in range(n):
        own_rows, own_b = [], []
        for k, name in enumerate(names):
            i, j = (int(x) for x in name[name.index("[") + 1:name.index("]")].split(","))
            if a in (i, j) and active[k] > 0.5:
                other = j if a == i else i
                own_rows.append(A[k, 2 * a:2 * a + 2] - A[k, 2 * other:2 * other + 2])   # Section 3.3
                own_b.append(b[k])
        M = masses[a] * np.eye(2)
        qdd, _, f_c = kkt_step_numpy(M, np.zeros(2), np.array(own_rows).reshape(-1, 2), np.array(own_b))
        np.testing.assert_allclose(r.qdd[2 * a:2 * a + 2], qdd, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(r.f_c[2 * a:2 * a + 2], f_c, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("formulation", ["norm-centralized", "component-centralized"])
def test_centralized_step_matches_numpy_with_many_agents(formulation):
    n = 6
    c = build_controller(formulation, n)
    p = agent_parameters(c.system, rng.uniform(5, 20, n), np.full((n, 2), 4.0), omega=2.0, zeta=0.5)
    q, qd = rng.uniform(-6, 6, 2 * n), rng.normal(size=2 * n) * 3
    r = c(q, qd, 0.0, p)
    M, f, A, b, g, cc, active = (np.array(x, float) for x in c.rows_function(q, qd, 0.0, p))
    on = active.ravel() > 0.5
    qdd, lam, _ = kkt_step_numpy(M, f.ravel(), A.reshape(len(on), -1)[on], b.ravel()[on])
    assert on.sum() >= 3
    np.testing.assert_allclose(r.qdd, qdd, rtol=1e-8, atol=1e-10)


def test_single_agent_moves_freely():
    for formulation in FORMULATIONS:
        c = build_controller(formulation, 1)
        r = c(np.zeros(2), np.array([1.0, 2.0]), 0.0)
        assert np.all(r.qdd == 0) and r.active.sum() == 0
