"""The FMU variable names of every model, defined once and read everywhere else.

models.py declares variables with these names, and the fmpy backends, the co-simulation
master and the tests address them by the same functions, so a name cannot drift between the
FMU that declares it and the code that reads it.

Two namings share one structure: agents (`agent[i].x`, `agent[i].vx`, `agent[i].fx`,
parameters `agent[i].mass`, `agent[i].buffer_x`, `omega`, `zeta`) and a user's System
(`q[i]`, `qd[i]`, `f_c[i]`, parameters by their own names, `w[k]` for a vector `w`).
"""

from __future__ import annotations

import itertools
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
    """Names, descriptions and units of one model's coordinates, forces and parameters.

    The lists (states, forces, initial_state, parameters) are made in one comprehension each,
    not variable by variable: a 10 000-agent model has 260 000 variables."""

    agents: bool

    def _coordinate_variables(self, indices: range, kind: str, starts=None) -> list[Variable]:
        """The variables of one COORDINATES kind for coordinates `indices` (agent[i // 2]'s x or y
        field, or vector[i] of a System), starting at `starts` (one per index) or 0.0."""
        agent_fields, vector, what, unit = COORDINATES[kind]
        starts = itertools.repeat(0.0) if starts is None else map(float, starts)
        if self.agents:
            fields = agent_fields.split()
            return [Variable(f"agent[{i // 2}].{fields[i % 2]}", f"{what} of agent {i // 2} ({'xy'[i % 2]})", unit,
                             start) for i, start in zip(indices, starts)]
        return [Variable(f"{vector}[{i}]", f"{what} of coordinate {i}", None, start)
                for i, start in zip(indices, starts)]

    def coordinates(self, indices: range) -> list[Variable]:
        return self._coordinate_variables(indices, "coordinate")

    def velocities(self, indices: range) -> list[Variable]:
        return self._coordinate_variables(indices, "velocity")

    def control_forces(self, indices: range) -> list[Variable]:
        return self._coordinate_variables(indices, "control_force")

    def applied_forces(self, indices: range) -> list[Variable]:
        return self._coordinate_variables(indices, "applied_force")

    def states(self, n: int) -> list[Variable]:
        """[q, qd, E]: the states of a closed loop or a plant."""
        return (self.coordinates(range(n)) + self.velocities(range(n))
                + [Variable(ENERGY, "work done by the control forces since t = 0", "J")])

    def forces(self, n: int) -> list[Variable]:
        return self.control_forces(range(n)) + self.applied_forces(range(n))

    def initial_state(self, q0, qd0) -> list[Variable]:
        return (self._coordinate_variables(range(len(q0)), "initial_coordinate", q0)
                + self._coordinate_variables(range(len(qd0)), "initial_velocity", qd0))

    def parameters(self, slices: dict[str, slice], p: np.ndarray) -> list[Variable]:
        """The law's parameters as FMU variables, in the order of the stacked vector p."""
        n_agents = slices["mass"].stop - slices["mass"].start if self.agents and "mass" in slices else 0
        out = []
        for name, sl in slices.items():
            out += self._parameters(name, np.asarray(p[sl], dtype=float).tolist(), n_agents)
        return out

    def positive(self, slices: dict[str, slice]) -> tuple[int, ...]:
        """Indices (in the stacked p) of the parameters that must be > 0: an agent's physical
        sizes and rates; a user's System declares none (its parameters are its own business)."""
        if not self.agents:
            return ()
        return tuple(i for name, sl in slices.items() if name in POSITIVE for i in range(sl.start, sl.stop))

    def _parameters(self, name: str, starts: list[float], n_agents: int) -> list[Variable]:
        size = len(starts)
        if not self.agents or name not in AGENT_PARAMETERS:
            return [Variable(name if size == 1 else f"{name}[{k}]", f"parameter {name}", None, start)
                    for k, start in enumerate(starts)]
        description, unit = AGENT_PARAMETERS[name]
        return [Variable(_agent_parameter_name(name, k, size, n_agents), description, unit, start)
                for k, start in enumerate(starts)]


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


COORDINATES = {  # kind: (an agent's x and y fields, a System's vector, description, unit of an agent's)
    "coordinate": ("x y", "q", "position", "m"),
    "velocity": ("vx vy", "qd", "velocity", "m/s"),
    "control_force": ("fx fy", "f_c", "control force", "N"),
    "applied_force": ("fx_applied fy_applied", "f", "applied force", "N"),
    "initial_coordinate": ("x0 y0", "q0", "initial position", "m"),
    "initial_velocity": ("vx0 vy0", "qd0", "initial velocity", "m/s"),
}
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
    "clearance_gain": ("speed of backing out of the clearance zone per metre inside it", "1/s"),
    "clearance_margin": ("width of the clearance zone beyond touching buffers", "m"),
    "obstacle_center": ("centre of the obstacle", "m"),
    "obstacle_half_size": ("half-size of the obstacle (a circle's radius in half_x)", "m"),
    "sensing_radius": ("distance within which a decentralized agent sees others", "m"),
    "model_mass": ("mass the law assumes for the agent", "kg"),
    "force_noise": ("standard deviation of the disturbance force per axis", "N"),
    "position_noise": ("standard deviation of the position the law measures, per axis", "m"),
    "velocity_noise": ("standard deviation of the velocity the law measures, per axis", "m/s"),
    "seed": ("seed of the noise draws (an integer below 2^53)", None),
}
SCALAR_PARAMETERS = ("omega", "zeta", "right_hand_angle", "clearance_gain", "sensing_radius", "seed")
POSITIVE = ("mass", "buffer", "omega", "zeta", "max_speed", "relax_time", "right_hand_angle", "right_hand_range",
            "clearance_margin", "obstacle_half_size", "sensing_radius", "model_mass")
AGENTS, SYSTEM = Naming(True), Naming(False)


def naming(agents: bool) -> Naming:
    return AGENTS if agents else SYSTEM
