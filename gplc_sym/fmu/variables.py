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
NOISE_STEP = "noise_step"
"""The parameter of a noisy law's me and controller FMUs: the step its noise is held over."""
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
        n_agents = slices["mass"].stop - slices["mass"].start if self.agents and "mass" in slices else 0
        out = []
        for name, sl in slices.items():
            values = p[sl]
            out += [self._parameter(name, k, len(values), n_agents, float(v)) for k, v in enumerate(values)]
        return out

    def positive(self, slices: dict[str, slice]) -> tuple[int, ...]:
        """Indices (in the stacked p) of the parameters that must be > 0: an agent's physical
        sizes and rates; a user's System declares none (its parameters are its own business)."""
        if not self.agents:
            return ()
        return tuple(i for name, sl in slices.items() if name in POSITIVE for i in range(sl.start, sl.stop))

    def _parameter(self, name: str, k: int, size: int, n_agents: int, start: float) -> Variable:
        if not self.agents or name not in AGENT_PARAMETERS:
            return Variable(name if size == 1 else f"{name}[{k}]", f"parameter {name}", None, start)
        description, unit = AGENT_PARAMETERS[name]
        return Variable(_agent_parameter_name(name, k, size, n_agents), description, unit, start)


def _agent_parameter_name(name: str, k: int, size: int, n_agents: int) -> str:
    """agent[a].mass, agent[a].buffer_x, agent[a].path[j].t, obstacle[m].x, omega, ..."""
    if name == "buffer":
        return f"agent[{k // 2}].buffer_{'xy'[k % 2]}"
    if name == "path":  # per agent L knots (t, x, y), knot-major
        knots = size // (3 * n_agents)
        return f"agent[{k // (3 * knots)}].path[{(k // 3) % knots}].{'txy'[k % 3]}"
    if name in ("obstacle_center", "obstacle_half_size"):
        fields = ("x", "y") if name == "obstacle_center" else ("half_x", "half_y")
        return f"obstacle[{k // 2}].{fields[k % 2]}"
    if name in SCALAR_PARAMETERS:
        return name
    return f"agent[{k}].{name}"


AGENT_PARAMETERS = {  # name in the agent System: (description, unit)
    "mass": ("mass of the agent", "kg"),
    "buffer": ("buffer half-size along an axis (radius for norm-based formulations)", "m"),
    "omega": ("natural frequency of the constraint oscillator", "rad/s"),
    "zeta": ("damping ratio of the constraint oscillator", None),
    "has_target": ("1 when the agent has a goal or a leader", None),
    "path": ("knot of the agent's target path: time, x or y", None),
    "max_speed": ("largest preferred speed", "m/s"),
    "relax_time": ("relaxation time of the navigation force", "s"),
    "right_hand_angle": ("largest right-hand turn of the preferred velocity", "deg"),
    "right_hand_range": ("reach of the right-hand rule", "m"),
    "obstacle_center": ("centre of the obstacle", "m"),
    "obstacle_half_size": ("half-size of the obstacle (a circle's radius in half_x)", "m"),
    "sensing_radius": ("distance within which a decentralized agent sees others", "m"),
    "model_mass": ("mass the law assumes for the agent", "kg"),
    "force_noise": ("standard deviation of the disturbance force per axis", "N"),
    "position_noise": ("standard deviation of the position the law measures, per axis", "m"),
    "velocity_noise": ("standard deviation of the velocity the law measures, per axis", "m/s"),
    "seed": ("seed of the noise draws (an integer below 2^53)", None),
}
SCALAR_PARAMETERS = ("omega", "zeta", "right_hand_angle", "sensing_radius", "seed")
POSITIVE = ("mass", "buffer", "omega", "zeta", "max_speed", "relax_time", "right_hand_angle", "right_hand_range",
            "obstacle_half_size", "sensing_radius", "model_mass")
AGENTS, SYSTEM = Naming(True), Naming(False)


def naming(agents: bool) -> Naming:
    return AGENTS if agents else SYSTEM
