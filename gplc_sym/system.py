"""A mechanical system under constraints: coordinates, parameters, mass matrix, forces.

The system is the general object of the paper's Section 2: it need not be a set of agents (a
pendulum held to its length, a point mass kept inside a moving circle). Parameters are symbols
with defaults, so one derived controller (and one generated C function) serves every value.
"""

from __future__ import annotations

from typing import Iterable, Mapping

import casadi as ca
import numpy as np

from .constraint import Constraint, Row, stabilized_row


RESERVED = frozenset({"step", "energy", "active_count", "regularized", "dropped_count",
                      "q", "qd", "q0", "qd0", "f", "f_c", "constraint"})
"""Names of the FMU variables every System model has (fmu/variables.py): no parameter may take one."""


class System:
    """Coordinates q (n), velocities qd, time t, named parameters, M(q, t), f(q, qd, t), constraints."""

    def __init__(self, name: str, n: int) -> None:
        if not name.isidentifier():
            raise ValueError(f"system name must be an identifier (it prefixes generated C symbols), got {name!r}")
        self.name = name
        self.q = ca.SX.sym("q", n)
        self.qd = ca.SX.sym("qd", n)
        self.t = ca.SX.sym("t")
        self.mass_matrix: ca.SX = ca.SX.eye(n)
        self.forces: ca.SX = ca.SX.zeros(n)
        self.constraints: list[Constraint] = []
        self._parameters: dict[str, tuple[ca.SX, np.ndarray]] = {}

    @property
    def n(self) -> int:
        return self.q.numel()

    def parameter(self, name: str, default: float | Iterable[float]) -> ca.SX:
        """Declare a named parameter (scalar or vector) and return its symbol."""
        if name in self._parameters:
            raise ValueError(f"system {self.name!r}: parameter {name!r} declared twice")
        if name in RESERVED:
            raise ValueError(f"system {self.name!r}: parameter name {name!r} is taken by the FMU's own variables "
                             f"({', '.join(sorted(RESERVED))}); choose another")
        value = np.atleast_1d(np.asarray(default, dtype=float)).ravel()
        sym = ca.SX.sym(name, value.size)
        self._parameters[name] = (sym, value)
        return sym if value.size > 1 else sym[0]

    def add(self, *constraints: Constraint) -> None:
        self.constraints.extend(constraints)

    @property
    def parameter_names(self) -> list[str]:
        return list(self._parameters)

    @property
    def p(self) -> ca.SX:
        """All parameters stacked in declaration order: the `p` input of every function."""
        syms = [sym for sym, _ in self._parameters.values()]
        return ca.vertcat(*syms) if syms else ca.SX(0, 1)

    def parameter_slices(self) -> dict[str, slice]:
        """Where each named parameter sits in the stacked vector `p`."""
        out, k = {}, 0
        for name, (sym, _) in self._parameters.items():
            out[name] = slice(k, k + sym.numel())
            k += sym.numel()
        return out

    def parameter_vector(self, values: Mapping[str, float | Iterable[float]] | None = None) -> np.ndarray:
        """The stacked parameter vector: defaults, with `values` replacing named entries."""
        values = dict(values or {})
        unknown = set(values) - set(self._parameters)
        if unknown:
            raise KeyError(f"system {self.name!r} has no parameter {sorted(unknown)}; it has {self.parameter_names}")
        parts = []
        for name, (sym, default) in self._parameters.items():
            v = np.atleast_1d(np.asarray(values.get(name, default), dtype=float)).ravel()
            if v.size != sym.numel():
                raise ValueError(f"parameter {name!r} takes {sym.numel()} values, got {v.size}")
            parts.append(v)
        return np.concatenate(parts) if parts else np.zeros(0)

    def rows(self) -> list[Row]:
        """Every candidate row, active or not: the fixed structure of the KKT step."""
        return [stabilized_row(con, self.q, self.qd, self.t) for con in self.constraints]
