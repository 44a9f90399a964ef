"""A GPLC controller FMU and a plant FMU co-simulated by a fixed-step master (FMI 2.0 CS, fmpy).

This is the deployment view of the control law: a controller that only sees measured positions
and velocities, and a plant (planar double integrators with force inputs, states [q, qd, E])
that only sees forces. At every communication point t_k the master reads the plant's outputs,
feeds them to the controller, reads the forces (and the multipliers, values and activity of
every candidate row) and hands the forces to the plant, then steps both by h.

The force is therefore held (zero-order hold) over each communication step, whereas the
closed-loop FMU and the Python reference re-evaluate the control law at every RK4 stage. With
the force constant over a step the plant's RK4 is exact (q is quadratic in t, E = integral of
u . qd is quadratic too), so the whole difference to the closed loop is the hold, an O(h)
effect. Measured on the paper case (experiments/paper/headon.toml, duration 4 s) as the largest
distance between co-simulated and closed-loop (fmu-cs, step 0.005 s) positions over all samples
and both agents:

    communication step        0.005 s               0.0025 s
    zeta                      0.5        1.1        0.5        1.1
    norm-centralized          2.96e-2 m  6.33e-3 m  1.60e-2 m  4.22e-3 m
    component-centralized     8.86e-2 m  1.39e-2 m  4.51e-2 m  4.25e-3 m
    component-decentralized   8.86e-2 m  1.39e-2 m  4.51e-2 m  4.25e-3 m
    norm-decentralized        2.96e-2 m  6.33e-3 m  1.60e-2 m  4.22e-3 m

COSIM_BOUND_M is the largest at 0.005 s with a margin of 1.7; the tests hold the co-simulation to
it. The
energy differs more visibly, by up to 9 J of the 1000 J dissipated and only transiently: at the
onset (exactly on a sample, t = 0.4 s) the closed loop's last RK4 stage already sees the row
active while the hold applies the force one step later.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from .fmu.contract import STEP_NAME
from .fmu.products import cached_fmu
from .fmu.simulate import LoadedFMU, load, row_names
from .scenario import MULTIPLE_TOLERANCE, Scenario
from .simulate import Samples, SimulationError

COSIM_BOUND_M = 0.15
"""Largest allowed position deviation [m] from the closed loop at h = 0.005 s (module docstring)."""
PLANT_STEP = 0.005
"""Default RK4 substep built into the plant; the master sets it to the communication step."""


def _agent_names(n_agents: int, fields: tuple[str, ...]) -> list[str]:
    """FMU variable names agent[i].<field>, agents outer, in models.py's order."""
    return [f"agent[{i}].{f}" for i in range(n_agents) for f in fields]


def measurement_names(n_agents: int) -> list[str]:
    """What the plant measures and the controller reads: all positions, then all velocities."""
    return _agent_names(n_agents, ("x", "y")) + _agent_names(n_agents, ("vx", "vy"))


def force_names(n_agents: int) -> list[str]:
    return _agent_names(n_agents, ("fx", "fy"))


def row_output_names(n_rows: int) -> list[str]:
    """The controller's outputs after the forces: active count, then value, lambda, active per row."""
    return ["active_count"] + [f"constraint[{k}].{what}" for what in ("value", "lambda", "active")
                               for k in range(n_rows)]


def controller_values(scenario: Scenario) -> dict[str, float]:
    """The control law's parameters: per-agent mass and buffer, omega, zeta."""
    values = {"omega": scenario.omega, "zeta": scenario.zeta}
    for i, a in enumerate(scenario.agents):
        values[f"agent[{i}].mass"] = a.mass
        values[f"agent[{i}].buffer_x"], values[f"agent[{i}].buffer_y"] = a.buffer
    return values


def plant_values(scenario: Scenario, step: float) -> dict[str, float]:
    """The plant's parameters: masses, initial state, and its RK4 substep."""
    values = {STEP_NAME: step}
    for i, a in enumerate(scenario.agents):
        values[f"agent[{i}].mass"] = a.mass
        values[f"agent[{i}].x0"], values[f"agent[{i}].y0"] = a.position
        values[f"agent[{i}].vx0"], values[f"agent[{i}].vy0"] = a.velocity
    return values


@dataclass
class _Slave:
    """A loaded CS FMU with its value references by name."""

    loaded: LoadedFMU
    vr: dict[str, int] = field(init=False)

    def __post_init__(self) -> None:
        self.vr = {v.name: v.valueReference for v in self.loaded.model_description.modelVariables}

    def refs(self, names: list[str]) -> list[int]:
        missing = [n for n in names if n not in self.vr]
        if missing:
            raise KeyError(f"{self.loaded.path.name} has no variables {missing}")
        return [self.vr[n] for n in names]

    def start(self, values: dict[str, float]) -> FMU2Slave:
        """The instance, reset, with `values` set and initialized at t = 0."""
        fmu = self.loaded.fresh()
        fmu.setupExperiment(startTime=0.0)
        fmu.setReal(self.refs(list(values)), list(values.values()))
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        return fmu


def communication_steps(duration: float, step: float) -> int:
    """How many steps of `step` make `duration`; a ValueError unless a whole, positive number."""
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"communication step must be finite and > 0, got {step!r}")
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > MULTIPLE_TOLERANCE * duration:
        raise ValueError(f"duration {duration} s is not a whole multiple of the communication step {step} s")
    return n


def cosimulate(scenario: Scenario, communication_step: float = 0.005) -> Samples:
    """Co-simulate the scenario's controller FMU with a plant FMU; one sample per communication point.

    The FMUs come from the cache (built on first use); each is extracted and instantiated once
    per process and reset per run (gplc_sym.fmu.simulate.load). A value either FMU refuses or a
    non-finite result inside one is a SimulationError naming both FMUs and the time.
    """
    n_steps = communication_steps(scenario.duration, communication_step)
    n, n_rows = scenario.n_agents, len(row_names(scenario.formulation, scenario.n_agents))
    controller = _Slave(load(cached_fmu(scenario.formulation, n, "controller"), "controller"))
    plant = _Slave(load(cached_fmu(scenario.formulation, n, "plant", PLANT_STEP), "plant"))
    samples: list[tuple[float, list[float], list[float]]] = []
    try:
        samples.extend(_master(controller, plant, scenario, communication_step, n_steps, n_rows))
    except FMICallException as exc:
        reached = f"after t = {samples[-1][0]:.6g} s" if samples else "at t = 0"
        raise SimulationError(f"co-simulation of {controller.loaded.path.name} with {plant.loaded.path.name} "
                              f"failed {reached}: {exc}") from exc
    return _to_samples(samples, n, n_rows)


def _master(controller: _Slave, plant: _Slave, scenario: Scenario, h: float, n_steps: int,
            n_rows: int) -> Iterator[tuple[float, list[float], list[float]]]:
    """The fixed-step master loop: measure, control, actuate, step both; yields (t, plant y, controller y)."""
    n = scenario.n_agents
    ctl, pl = controller.start(controller_values(scenario)), plant.start(plant_values(scenario, h))
    measured = plant.refs(measurement_names(n) + ["energy"])
    measured_in = controller.refs(measurement_names(n))
    commands = controller.refs(force_names(n) + row_output_names(n_rows))
    actuated = plant.refs(force_names(n))
    for k in range(n_steps + 1):
        t = k * h
        x = pl.getReal(measured)
        ctl.setReal(measured_in, x[:4 * n])
        y = ctl.getReal(commands)
        yield t, x, y
        if k == n_steps:
            break
        pl.setReal(actuated, y[:2 * n])
        pl.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        ctl.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    pl.terminate()
    ctl.terminate()


def _to_samples(samples: list[tuple[float, list[float], list[float]]], n: int, n_rows: int) -> Samples:
    """Master samples (t, plant outputs, controller outputs) as one Samples block."""
    t = np.array([s[0] for s in samples])
    x = np.array([s[1] for s in samples])
    y = np.array([s[2] for s in samples])
    k, f = len(samples), 2 * n
    rows = y[:, f + 1:].reshape(k, 3, n_rows)
    return Samples(t, x[:, :2 * n].reshape(k, n, 2), x[:, 2 * n:4 * n].reshape(k, n, 2),
                   y[:, :f].reshape(k, n, 2), x[:, 4 * n], y[:, f].round().astype(np.int32),
                   rows[:, 0], rows[:, 1], (rows[:, 2] > 0.5).astype(np.uint8))
