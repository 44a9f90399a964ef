"""A constraint g(q, t) (<= | ==) c and its stabilized row (A, b_hat), by automatic differentiation.

Every active constraint is made to obey the oscillator of eq. 12,
    g'' + 2 zeta omega g' + omega^2 (g - c) = 0,
which, with g' = J qd + dg/dt, is the linear row A qdd = b_hat with A = J and
    b_hat = -(d g'/dq) qd - d g'/dt - 2 zeta omega g' - omega^2 (g - c).
Nothing here is derived by hand: CasADi differentiates the user's g, so a time-dependent or
piecewise (if_else) constraint gets the same treatment as the paper's collision constraints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import casadi as ca

Scalar = Union[float, ca.SX]
SENSES = ("<=", "==")


@dataclass(frozen=True)
class Constraint:
    """One scalar behaviour the system must obey.

    `g` is a scalar CasADi SX expression of the system's coordinates, time and parameters
    (never of velocities: the row is second order in q). `when` is an optional symbolic boolean
    that must also hold for an inequality to be active (the paper's overlap and branch
    conditions). `omega`, `zeta` and `c` may be numbers or symbolic parameters.
    """

    g: ca.SX
    sense: str = "<="
    c: Scalar = 0.0
    omega: Scalar = 1.0
    zeta: Scalar = 1.0
    when: ca.SX | None = None
    name: str = "g"

    def __post_init__(self) -> None:
        if self.sense not in SENSES:
            raise ValueError(f"constraint {self.name!r}: sense must be one of {SENSES}, got {self.sense!r}")
        if not isinstance(self.g, ca.SX) or not self.g.is_scalar():
            raise ValueError(f"constraint {self.name!r}: g must be a scalar CasADi SX expression")


@dataclass(frozen=True)
class Row:
    """A constraint's stabilized row and activity, all symbolic in (q, qd, t, parameters)."""

    name: str
    g: ca.SX        # constraint value
    c: ca.SX        # threshold
    A: ca.SX        # 1 x n Jacobian dg/dq
    b_hat: ca.SX    # stabilized right-hand side
    active: ca.SX   # 1 when the row takes part in the KKT step, else 0


def stabilized_row(con: Constraint, q: ca.SX, qd: ca.SX, t: ca.SX) -> Row:
    """Differentiate `con` into its row A qdd = b_hat (eq. 12-13) and its activity."""
    g = con.g
    if ca.depends_on(g, qd):
        raise ValueError(f"constraint {con.name!r}: g must depend on q and t only, not on velocities")
    if ca.depends_on(ca.SX(con.c), ca.vertcat(q, qd, t)):
        raise ValueError(f"constraint {con.name!r}: the threshold c must be a constant (numbers or parameters); "
                         "move what depends on q or t into g, e.g. g = x - v t == 0, not g = x == v t")
    A = ca.jacobian(g, q)
    g_dot = ca.mtimes(A, qd) + ca.jacobian(g, t)
    b_hat = (-ca.mtimes(ca.jacobian(g_dot, q), qd) - ca.jacobian(g_dot, t)
             - 2 * con.zeta * con.omega * g_dot - con.omega ** 2 * (g - con.c))
    if con.sense == "==":
        active = ca.SX(1)
    else:
        active = g > con.c
        if con.when is not None:
            active = ca.logic_and(active, con.when)
    return Row(con.name, g, ca.SX(con.c), A, b_hat, active)
