"""A scenario's control law, ready to run on any backend: one path for agents and Systems.

`law_of(scenario)` turns a validated scenario (planar agents of a formulation, or a user's
System, SPEC 8) into a `Law`: the derived controller, the parameter values it runs with, the
initial state, the layout of its record and what the result file says about it. Every
backend (the Python reference, the FMUs, the controller + plant co-simulation) starts here,
so an agent run is only the instance of the general path that has agents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from .formulations import NORM_BASED, AgentController, Structure, agent_parameters, build_controller
from .navigation import padded_knots
from .noise import draws
from .kkt import Controller
from .record import Layout


@dataclass(frozen=True, eq=False)
class Law:
    """What a backend needs to run a scenario."""

    controller: AgentController | Controller
    p: np.ndarray             # parameter vector of controller.system, as run
    q0: np.ndarray
    qd0: np.ndarray
    layout: Layout
    formulation: str          # the result file's `formulation`: a formulation name or system:NAME
    parameters: dict          # the result file's `parameters` group
    row_units: tuple[str, str]  # units of the rows' values and multipliers
    obstacles: dict = field(default_factory=dict)  # the result file's `obstacles` group
    seed: int | None = None   # the noise seed of a noisy law (SPEC 9), None without noise

    def noise_inputs(self, k: int) -> tuple[np.ndarray, ...]:
        """The extra step inputs of integration step k: a noisy law's draws, else nothing."""
        if self.seed is None:
            return ()
        return (draws(self.seed, k, self.controller.n_draws),)

    @property
    def n(self) -> int:
        return self.layout.n_coordinates

    @property
    def names(self) -> list[str]:
        return self.controller.names

    @property
    def is_agents(self) -> bool:
        return self.layout.is_agents


def law_of(scenario) -> Law:
    """The law of an agent Scenario or a SystemScenario (scenario.py)."""
    if getattr(scenario, "system", None) is not None:
        return _system_law(scenario)
    return _agent_law(scenario)


def agent_controller(structure: Structure | str, n_agents: int | None = None) -> AgentController:
    """The law of a Structure (or of a formulation for N agents), derived once per process."""
    if not isinstance(structure, Structure):
        structure = Structure(structure, n_agents)
    return _derived(structure.normalized())


@lru_cache(maxsize=32)
def _derived(structure: Structure) -> AgentController:
    """Deriving a law costs more than many runs of it."""
    return build_controller(structure)


def structure_of(scenario) -> Structure:
    """The shape of a scenario's law: what its generated code depends on (values aside)."""
    agents = scenario.agents
    targets = [len(a.leader) if a.leader else 1 for a in agents if a.has_target]
    noisy = any(a.force_noise or a.position_noise or a.velocity_noise or a.model_mass != a.mass for a in agents)
    return Structure(scenario.formulation, len(agents), len(scenario.obstacles), max(targets, default=0),
                     scenario.max_neighbours, scenario.sensing_radius is not None,
                     scenario.deadlock_resolution, noisy, scenario.law_engine).normalized()


def _agent_law(scenario) -> Law:
    structure = structure_of(scenario)
    controller = agent_controller(structure)
    agents, L = scenario.agents, structure.n_knots
    mass = np.array([a.mass for a in agents], float)
    buffer = np.array([a.buffer for a in agents], float).reshape(-1, 2)
    per_agent = {key: np.array([getattr(a, key) for a in agents], float)
                 for key in ("max_speed", "relax_time", "radius", "goal_tolerance", "right_hand_range",
                             "clearance_margin", "model_mass", "force_noise", "position_noise", "velocity_noise")}
    path = np.array([padded_knots(a.goal, a.leader, L) for a in agents], float).reshape(len(agents), L, 3)
    has_target = np.array([a.has_target for a in agents], float)
    obstacles = scenario.obstacles
    values = dict(has_target=has_target, path=path, max_speed=per_agent["max_speed"],
                  relax_time=per_agent["relax_time"], right_hand_angle=scenario.right_hand_angle,
                  right_hand_range=per_agent["right_hand_range"], clearance_margin=per_agent["clearance_margin"],
                  clearance_gain=scenario.clearance_gain,
                  obstacle_center=np.array([o.center for o in obstacles], float),
                  obstacle_half_size=np.array([o.half_size for o in obstacles], float),
                  sensing_radius=scenario.sensing_radius or 0.0, seed=float(scenario.seed),
                  **{key: per_agent[key] for key in ("model_mass", "force_noise", "position_noise", "velocity_noise")})
    p = agent_parameters(controller.system, mass, buffer, scenario.omega, scenario.zeta, **values)
    norm = scenario.formulation in NORM_BASED
    goal = np.array([a.goal if a.goal is not None else (np.nan, np.nan) for a in agents], float)
    parameters = {
        "duration": scenario.duration, "step": scenario.step, "output_interval": scenario.output_interval,
        "omega": scenario.omega, "zeta": scenario.zeta, "mass": mass, "buffer": buffer,
        "buffer_shape": "circle" if norm else "rectangle", "goal": goal, "has_target": has_target,
        **per_agent, "max_neighbours": scenario.max_neighbours,
        "deadlock_resolution": scenario.deadlock_resolution, "right_hand_angle": scenario.right_hand_angle,
        "clearance_gain": scenario.clearance_gain,
        "seed": scenario.seed, "engine": structure.engine,
        **({"sensing_radius": scenario.sensing_radius} if scenario.sensing_radius is not None else {}),
        **({"path": path} if L else {}),
    }
    return Law(controller, p,
               np.array([a.position for a in agents], float).ravel(),
               np.array([a.velocity for a in agents], float).ravel(),
               Layout.agents(len(agents)), scenario.formulation, parameters,
               ("m^2", "N/m") if norm else ("m", "N"), _obstacle_table(obstacles),
               scenario.seed if structure.noise else None)


def _obstacle_table(obstacles) -> dict:
    """The result file's `obstacles` group (SPEC 5): kind, center, half_size per obstacle."""
    if not obstacles:
        return {}
    return {"kind": [o.kind for o in obstacles], "center": np.array([o.center for o in obstacles], float),
            "half_size": np.array([o.half_size for o in obstacles], float)}


def _system_law(scenario) -> Law:
    system = scenario.system
    controller = Controller(system)
    p = system.parameter_vector(scenario.parameters)
    slices = system.parameter_slices()
    parameters = {"duration": scenario.duration, "step": scenario.step, "output_interval": scenario.output_interval,
                  **{name: p[sl] for name, sl in slices.items()}}
    return Law(controller, p, np.asarray(scenario.q0, float), np.asarray(scenario.qd0, float),
               Layout(system.n), f"system:{system.name}", parameters, ("", ""))


def neutral(law: Law) -> Law:
    """The same law with its System's default parameters and a zero initial state.

    An FMU takes parameters and initial state as FMU parameters, so the FMU a run uses does not
    depend on them: building it from the neutral law gives one cached FMU per law structure.
    """
    system = law.controller.system
    zero = np.zeros(law.n)
    return Law(law.controller, system.parameter_vector(), zero, zero, law.layout, law.formulation, {}, law.row_units,
               seed=None if law.seed is None else 0)


def controller_law(controller: AgentController | Controller) -> Law:
    """The law of a Controller built by hand (Python API), with its System's defaults."""
    system = controller.system
    formulation = getattr(controller, "formulation", None)
    layout = Layout.agents(system.n // 2) if formulation else Layout(system.n)
    zero = np.zeros(system.n)
    noisy = getattr(getattr(controller, "structure", None), "noise", False)
    return Law(controller, system.parameter_vector(), zero, zero, layout,
               formulation or f"system:{system.name}", {}, ("", ""), seed=0 if noisy else None)


RK4_STABLE = 2.5
"""Largest h |lambda| the fixed-step RK4 is trusted with: its stability interval ends at 2.79 on
the real axis and about 2.83 on the imaginary one; beyond, the run grows without bound."""


def stiffness_warnings(scenario) -> list[str]:
    """Warnings for a step too large for RK4 on the law's fastest oscillators (SPEC 3).

    An active row behaves as g'' + 2 zeta omega g' + omega^2 g = 0, whose fastest rate is omega
    (zeta < 1) or omega (zeta + sqrt(zeta^2 - 1)); a navigation force relaxes at 1 / relax_time.
    """
    h, found = scenario.step, []
    for label, omega, zeta in _oscillators(scenario):
        rate = omega * (zeta + math.sqrt(zeta * zeta - 1) if zeta > 1 else 1.0)
        if h * rate > RK4_STABLE:
            found.append(f"{label}: step * rate = {scenario.step:g} s * {rate:.4g} 1/s = {h * rate:.3g} is beyond "
                         f"RK4's stable range (about {RK4_STABLE}); the run will not follow the law. "
                         f"Use step <= {RK4_STABLE / rate:.3g} s or a smaller omega")
    relax = [a.relax_time for a in getattr(scenario, "agents", ()) if a.has_target]
    if relax and h / min(relax) > RK4_STABLE:
        found.append(f"relax_time {min(relax):g} s is below step / {RK4_STABLE} = {h / RK4_STABLE:.3g} s: "
                     f"the navigation force is unstable under RK4")
    return found


def _oscillators(scenario) -> list[tuple[str, float, float]]:
    """(label, omega, zeta) of every constraint of the scenario, evaluated at its parameters."""
    if getattr(scenario, "system", None) is None:
        return [("omega, zeta", scenario.omega, scenario.zeta)]
    system = scenario.system
    p = system.parameter_vector(scenario.parameters)
    out = []
    for con in system.constraints:
        values = ca.Function("oscillator", [system.p], [ca.SX(con.omega), ca.SX(con.zeta)])(p)
        out.append((f"constraint {con.name!r}", float(values[0]), float(values[1])))
    return out
