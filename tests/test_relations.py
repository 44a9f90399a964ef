"""Latched relations: found symbolically, and a latched law equals the live one when latched = live."""

import casadi as ca
import numpy as np
import pytest

from gplc_sym import Constraint, Controller, System
from gplc_sym.formulations import build_controller
from gplc_sym.relations import find_relations, replace_relations, switching_function

from conftest import FORMULATIONS

rng = np.random.default_rng(11)


def test_relations_found_in_branches_and_conditions():
    x, y, r = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("r")
    e = ca.if_else(x <= 0, x, -x) + ca.logic_and(ca.fabs(y) < r, x * y > 1)
    rels = find_relations([e, e])                       # shared nodes are found once
    assert len(rels) == 3
    funcs = ca.Function("z", [x, y, r], [ca.vertcat(*(switching_function(q) for q in rels))])
    z = np.array(funcs(0.5, -2.0, 3.0)).ravel()
    assert sorted(z.tolist()) == [-1.0, 0.5, 2.0]     # |y| - r, x, 1 - x y


def test_replaced_relations_take_the_latched_value():
    x = ca.SX.sym("x")
    m = ca.SX.sym("m", 1)
    e = ca.if_else(x <= 0, 2 * x, -3 * x)
    (latched,) = replace_relations([e], find_relations([e]), m)
    f = ca.Function("f", [x, m], [latched])
    assert float(f(1.0, 1)) == 2.0 and float(f(1.0, 0)) == -3.0   # the branch follows m, not x


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_latched_law_equals_live_law(formulation):
    c = build_controller(formulation, 3)
    step, relations = c.latched()
    p = c.system.parameter_vector()
    for _ in range(30):
        q, qd = rng.normal(size=6) * 6, rng.normal(size=6) * 3
        z, r = relations(q, qd, 0.0, p)
        live = c.step(q, qd, 0.0, p)
        held = step(q, qd, 0.0, p, r)
        for a, b in zip(live, held):
            np.testing.assert_array_equal(np.array(a), np.array(b))


def test_latched_user_law_keeps_its_branch_across_the_surface():
    s = System("wall", 1)
    s.add(Constraint(-s.q[0], "<=", -1.0, omega=2.0, zeta=1.0, when=s.q[0] < 2.0, name="wall"))
    step, relations = Controller(s).latched()
    z, r = (np.array(v).ravel() for v in relations([0.5], [0.0], 0.0, s.parameter_vector()))
    assert r.tolist() == [1.0, 1.0]                      # -q > -1 and q < 2 both hold at q = 0.5
    qdd_held = np.array(step([2.5], [0.0], 0.0, s.parameter_vector(), r)[0]).ravel()
    qdd_live = np.array(Controller(s).step([2.5], [0.0], 0.0, s.parameter_vector())[0]).ravel()
    assert qdd_live[0] == 0.0 and qdd_held[0] != 0.0     # held relations keep the row on past q = 2
