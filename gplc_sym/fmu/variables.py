"""The FMU variable names of every model, defined once and read everywhere else.

models.py declares variables with these names, and the fmpy backends, the co-simulation
master and the tests address them by the same functions, so a name cannot drift between the
FMU that declares it and the code that reads it.

Two namings share one structure: agents (`agent[i].x`, `agent[i].vx`, `agent[i].fx`,
parameters `agent[i].mass`, `agent[i].buffer_x`, `omega`, `zeta`) and a user's System
(`q[i]`, `qd[i]`, `f_c[i]`, parameters by their own names, `w[k]` for a vector `w`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contract import Variable

ENERGY = "energy"
ACTIVE_COUNT = "active_count"
REGULARIZED = "regularized"
DROPPED_COUNT = "dropped_count"
ROW_FIELDS = ("lambda", "value", "active")


def row_name(k: int, what: str) -> str:
    """constraint[k].lambda | .value | .active"""
    return f"constraint[{k}].{what}"


def row_outputs(names: list[str]) -> list[Variable]:
    """The law's outputs after its forces: counts, then per candidate row multiplier, value, activity."""
    described = {"lambda": "multiplier", "value": "constraint value g", "active": "1 when active"}
    rows = [Variable(row_name(k, what), f"{described[what]} of row {name}", None)
            for what in ROW_FIELDS for k, name in enumerate(names)]
    return [Variable(ACTIVE_COUNT, "number of active constraint rows", None),
            Variable(REGULARIZED, "1 when an evaluation of the KKT step depended on its regularization", None),
            Variable(DROPPED_COUNT, "overlapping neighbours left out by the neighbour limit", None)] + rows


def law_output_names(n_rows: int) -> list[str]:
    return [ACTIVE_COUNT, REGULARIZED, DROPPED_COUNT] + [row_name(k, what) for what in ROW_FIELDS for k in range(n_rows)]


@dataclass(frozen=True)
class Naming:
    """Names, descriptions and units of one model's coordinates, forces and parameters."""

    agents: bool

    def _agent(self, i: int, fields: str) -> tuple[int, str]:
        return i // 2, fields.split()[i % 2]

    def _coordinate_variable(self, i: int, agent_fields: str, system: str, what: str, unit: str) -> Variable:
        if self.agents:
            a, name = self._agent(i, agent_fields)
            return Variable(f"agent[{a}].{name}", f"{what} of agent {a} ({'xy'[i % 2]})", unit)
        return Variable(f"{system}[{i}]", f"{what} of coordinate {i}")

    def coordinate(self, i: int) -> Variable:
        return self._coordinate_variable(i, "x y", "q", "position", "m")

    def velocity(self, i: int) -> Variable:
        return self._coordinate_variable(i, "vx vy", "qd", "velocity", "m/s")

    def control_force(self, i: int) -> Variable:
        return self._coordinate_variable(i, "fx fy", "f_c", "control force", "N")

    def applied_force(self, i: int) -> Variable:
        return self._coordinate_variable(i, "fx_applied fy_applied", "f", "applied force", "N")

    def initial_coordinate(self, i: int, start: float) -> Variable:
        v = self._coordinate_variable(i, "x0 y0", "q0", "initial position", "m")
        return Variable(v.name, v.description, v.unit, float(start))

    def initial_velocity(self, i: int, start: float) -> Variable:
        v = self._coordinate_variable(i, "vx0 vy0", "qd0", "initial velocity", "m/s")
        return Variable(v.name, v.description, v.unit, float(start))

    def states(self, n: int) -> list[Variable]:
        """[q, qd, E]: the states of a closed loop or a plant."""
        return ([self.coordinate(i) for i in range(n)] + [self.velocity(i) for i in range(n)]
                + [Variable(ENERGY, "work done by the control forces since t = 0", "J")])

    def forces(self, n: int) -> list[Variable]:
        return [self.control_force(i) for i in range(n)] + [self.applied_force(i) for i in range(n)]

    def initial_state(self, q0, qd0) -> list[Variable]:
        return ([self.initial_coordinate(i, v) for i, v in enumerate(q0)]
                + [self.initial_velocity(i, v) for i, v in enumerate(qd0)])

    def parameters(self, slices: dict[str, slice], p: np.ndarray) -> list[Variable]:
        """The law's parameters as FMU variables, in the order of the stacked vector p."""
        out = []
        for name, sl in slices.items():
            values = p[sl]
            out += [self._parameter(name, k, len(values), float(v)) for k, v in enumerate(values)]
        return out

    def _parameter(self, name: str, k: int, size: int, start: float) -> Variable:
        if self.agents and name == "mass":
            return Variable(f"agent[{k}].mass", f"mass of agent {k}", "kg", start)
        if self.agents and name == "buffer":
            a, axis = k // 2, "xy"[k % 2]
            return Variable(f"agent[{a}].buffer_{axis}",
                            f"buffer half-size along {axis} (radius for norm-based) of agent {a}", "m", start)
        if self.agents and name in AGENT_SCALARS:
            return Variable(name, AGENT_SCALARS[name][0], AGENT_SCALARS[name][1], start)
        return Variable(name if size == 1 else f"{name}[{k}]", f"parameter {name}", None, start)


AGENT_SCALARS = {"omega": ("natural frequency of the constraint oscillator", "rad/s"),
                 "zeta": ("damping ratio of the constraint oscillator", None)}
AGENTS, SYSTEM = Naming(True), Naming(False)


def naming(agents: bool) -> Naming:
    return AGENTS if agents else SYSTEM
