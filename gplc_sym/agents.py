"""Planar double-integrator agents and pair constraints written once (Section 3).

A pair constraint is a function of the pair's relative position dp = p_i - p_j (i < j) and the
two buffers; it returns the pair's candidate rows. Written in dp only, it is translation
invariant, which is what lets the decentralized partition evaluate it from relative states.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Callable

import casadi as ca

from .constraint import Constraint, Row, stabilized_row


@dataclass(frozen=True)
class PairRow:
    """One candidate row of a pair: g(dp) <= c while `when` holds (None: always a candidate)."""

    axis: str
    g: ca.SX
    c: ca.SX
    when: ca.SX | None = None


PairConstraint = Callable[[ca.SX, ca.SX, ca.SX], list[PairRow]]


def norm_pair(dp: ca.SX, r_i: ca.SX, r_j: ca.SX) -> list[PairRow]:
    """Eq. 16: circles of radius r_i, r_j; g = d^2 - |dp|^2 <= 0 with d = r_i + r_j."""
    d = r_i[0] + r_j[0]
    return [PairRow("norm", d ** 2 - ca.dot(dp, dp), ca.SX(0))]


def component_pair(dp: ca.SX, r_i: ca.SX, r_j: ca.SX) -> list[PairRow]:
    """Eq. 18-20: rectangles; while they overlap each axis gives one row on its branch.

    Upper branch g = dp_k <= -r_k when dp_k <= 0 (the tie breaks the head-on symmetry),
    lower branch g = -dp_k <= -r_k when dp_k > 0.
    """
    r = r_i + r_j
    overlap = ca.logic_and(ca.fabs(dp[0]) < r[0], ca.fabs(dp[1]) < r[1])
    return [PairRow(axis, ca.if_else(dp[k] <= 0, dp[k], -dp[k]), -r[k], overlap)
            for k, axis in enumerate("xy")]


def pairs(n_agents: int) -> list[tuple[int, int]]:
    """Every pair once, i < j: the order the branch convention depends on."""
    return list(combinations(range(n_agents), 2))


def pair_constraints(pair: PairConstraint, i: int, j: int, p_i: ca.SX, p_j: ca.SX,
                     r_i: ca.SX, r_j: ca.SX, omega, zeta) -> list[Constraint]:
    """Instantiate a pair constraint for agents i < j of a centralized system."""
    return [Constraint(row.g, "<=", row.c, omega, zeta, row.when, f"{row.axis}[{i},{j}]")
            for row in pair(p_i - p_j, r_i, r_j)]


def obstacle_constraints(pair: PairConstraint, i: int, m: int, p_i: ca.SX, center: ca.SX,
                         r_i: ca.SX, half_size: ca.SX, omega, zeta) -> list[Constraint]:
    """Agent i against static obstacle m (SPEC 7): the pair constraint with the obstacle as the
    other body (a box of `half_size`, a circle's radius in half_size[0]); dp = p_i - c, so the
    row acts on the agent's block only and the obstacle neither moves nor takes force."""
    return [Constraint(row.g, "<=", row.c, omega, zeta, row.when, f"{row.axis}[{i},o{m}]")
            for row in pair(p_i - center, r_i, half_size)]


def partitioned_row(row: Row, side: int) -> Row:
    """Section 3.3: agent `side` (0 = i, 1 = j) of a pair takes the row assuming the other
    mirrors its acceleration: A_own = dg/dp_own - dg/dp_other, same b_hat.

    `row` is the pair's centralized row over the coordinates [p_i, p_j].
    """
    own, other = (row.A[:, 0:2], row.A[:, 2:4]) if side == 0 else (row.A[:, 2:4], row.A[:, 0:2])
    return Row(row.name, row.g, row.c, own - other, row.b_hat, row.active)


def pair_rows(pair: PairConstraint, omega, zeta) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, list[Row]]:
    """The pair's centralized rows over symbolic (p_i, p_j, v_i, v_j, r_i, r_j).

    Returns the coordinate, velocity and buffer symbols with the rows, so a caller can substitute
    relative states (p_j = 0, v_j = 0) into them.
    """
    q, qd = ca.SX.sym("p_ij", 4), ca.SX.sym("v_ij", 4)
    r_i, r_j = ca.SX.sym("r_i", 2), ca.SX.sym("r_j", 2)
    t = ca.SX.sym("t")
    rows = [stabilized_row(con, q, qd, t)
            for con in pair_constraints(pair, 0, 1, q[0:2], q[2:4], r_i, r_j, omega, zeta)]
    return q, qd, r_i, r_j, t, rows
