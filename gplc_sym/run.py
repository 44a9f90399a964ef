"""One straight path from a scenario to its HDF5 result, for every backend."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Iterator

import numpy as np
from tqdm import tqdm

from . import __version__
from .formulations import AgentController, agent_parameters, build_controller
from .results import BACKENDS, RunWriter, parameters_of
from .scenario import Scenario
from .simulate import Samples, rk4



def controller_for(scenario: Scenario) -> AgentController:
    return build_controller(scenario.formulation, scenario.n_agents)


def initial_state(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    q0 = np.array([a.position for a in scenario.agents], float).ravel()
    qd0 = np.array([a.velocity for a in scenario.agents], float).ravel()
    return q0, qd0


def scenario_parameters(controller: AgentController, scenario: Scenario) -> np.ndarray:
    return agent_parameters(controller.system, [a.mass for a in scenario.agents],
                            [a.buffer for a in scenario.agents], scenario.omega, scenario.zeta)


def python_samples(scenario: Scenario) -> tuple[list[str], Iterator[Samples]]:
    """Row names and the sample blocks of the Python reference run."""
    controller = controller_for(scenario)
    q0, qd0 = initial_state(scenario)
    p = scenario_parameters(controller, scenario)
    return controller.names, rk4(controller, p, q0, qd0, scenario.n_steps, scenario.step, scenario.output_every)


def samples_for(scenario: Scenario, backend: str) -> tuple[list[str], Iterator[Samples]]:
    if backend == "python":
        return python_samples(scenario)
    if backend in ("fmu-cs", "fmu-me"):
        from .fmu.simulate import fmu_samples
        return fmu_samples(scenario, backend)
    raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")


def run_scenario(scenario: Scenario, out: Path, backend: str = "python", force: bool = False,
                 progress: bool = False) -> Path:
    """Simulate `scenario` with `backend` and write the result file `out` (SPEC 5).

    `progress` shows a bar of simulated time on stderr (the command line turns it on).
    """
    names, blocks = samples_for(scenario, backend)
    bar = tqdm(total=round(scenario.duration, 9), unit="s", desc=f"{scenario.name} ({backend})",
               disable=not progress, file=sys.stderr, leave=False, bar_format=BAR)
    with bar, RunWriter(out, formulation=scenario.formulation, backend=backend, scenario=scenario.source,
                        parameters=parameters_of(scenario), n_agents=scenario.n_agents,
                        constraint_names=names, force=force, version=__version__) as writer:
        for b in blocks:
            writer.append(b.time, b.position, b.velocity, b.control_force, b.energy, b.active_count,
                          value=b.value, multiplier=b.multiplier, active=b.active)
            bar.update(float(b.time[-1]) - bar.n)
    return Path(out)


BAR = "{desc}: {percentage:3.0f}%|{bar}| t = {n:.3g} of {total:.3g} s [{elapsed}<{remaining}]"
