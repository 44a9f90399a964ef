"""A scenario's control law, ready to run on any backend: one path for agents and Systems.

`law_of(scenario)` turns a validated scenario (planar agents of a formulation, or a user's
System, SPEC 8) into a `Law`: the derived controller, the parameter values it runs with, the
initial state, the layout of its record and what the result file says about it. Every
backend (the Python reference, the FMUs, the controller + plant co-simulation) starts here,
so an agent run is only the instance of the general path that has agents.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .formulations import NORM_BASED, AgentController, agent_parameters, build_controller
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


@lru_cache(maxsize=32)
def agent_controller(formulation: str, n_agents: int) -> AgentController:
    """Deriving a law costs more than many runs of it: one per (formulation, N) and process."""
    return build_controller(formulation, n_agents)


def _agent_law(scenario) -> Law:
    controller = agent_controller(scenario.formulation, scenario.n_agents)
    agents = scenario.agents
    mass = np.array([a.mass for a in agents], float)
    buffer = np.array([a.buffer for a in agents], float).reshape(-1, 2)
    p = agent_parameters(controller.system, mass, buffer, scenario.omega, scenario.zeta)
    norm = scenario.formulation in NORM_BASED
    parameters = {
        "duration": scenario.duration, "step": scenario.step, "output_interval": scenario.output_interval,
        "omega": scenario.omega, "zeta": scenario.zeta, "mass": mass, "buffer": buffer,
        "buffer_shape": "circle" if norm else "rectangle",
        "radius": buffer.min(axis=1) / 2, "goal": np.full((len(agents), 2), np.nan),
    }
    return Law(controller, p,
               np.array([a.position for a in agents], float).ravel(),
               np.array([a.velocity for a in agents], float).ravel(),
               Layout.agents(len(agents)), scenario.formulation, parameters,
               ("m^2", "N/m") if norm else ("m", "N"))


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
    return Law(law.controller, system.parameter_vector(), zero, zero, law.layout, law.formulation, {}, law.row_units)


def controller_law(controller: AgentController | Controller) -> Law:
    """The law of a Controller built by hand (Python API), with its System's defaults."""
    system = controller.system
    formulation = getattr(controller, "formulation", None)
    layout = Layout.agents(system.n // 2) if formulation else Layout(system.n)
    zero = np.zeros(system.n)
    return Law(controller, system.parameter_vector(), zero, zero, layout,
               formulation or f"system:{system.name}", {}, ("", ""))
