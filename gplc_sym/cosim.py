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
it on the paper case. The
energy differs more visibly, by up to 9 J of the 1000 J dissipated and only transiently: at the
onset (exactly on a sample, t = 0.4 s) the closed loop's last RK4 stage already sees the row
active while the hold applies the force one step later.
"""

from __future__ import annotations

import math
from typing import Callable, Iterator

import numpy as np
from fmpy.fmi1 import FMICallException

from .fmu.products import cached_fmu
from .fmu.simulate import FMUError, LoadedFMU, fmu_messages, load, start_values
from .fmu.variables import ENERGY, law_output_names, naming
from .laws import Law, law_of
from .record import Samples, block_samples
from .scenario import MULTIPLE_TOLERANCE

COSIM_BOUND_M = 0.15
"""Largest allowed position deviation [m] from the closed loop at h = 0.005 s on the paper case
(module docstring)."""
PLANT_STEP = 0.005
"""Default RK4 substep built into the plant; the master sets it to the communication step."""


def measurement_names(law: Law) -> list[str]:
    """What the plant measures and the controller reads: all coordinates, then all velocities."""
    names = naming(law.is_agents)
    return [v.name for v in names.coordinates(range(law.n)) + names.velocities(range(law.n))]


def command_names(law: Law) -> list[str]:
    """What the controller computes: control forces, applied forces, then the law's outputs."""
    return [v.name for v in naming(law.is_agents).forces(law.n)] + law_output_names(len(law.names))


def actuation_names(law: Law) -> list[str]:
    """The plant's inputs: the control force on every coordinate and, for agents, the
    navigation force the controller commands (models.plant)."""
    names = naming(law.is_agents)
    return [v.name for v in (names.forces(law.n) if law.is_agents else
                             names.control_forces(range(law.n)))]


def communication_steps(duration: float, step: float) -> int:
    """How many steps of `step` make `duration`; a ValueError unless a whole, positive number."""
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"communication step must be finite and > 0, got {step!r}")
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > MULTIPLE_TOLERANCE * duration:
        raise ValueError(f"duration {duration} s is not a whole multiple of the communication step {step} s")
    return n


def cosim_samples(law: Law, scenario, communication_step: float,
                  stop: Callable[[], bool] = lambda: False) -> Iterator[Samples]:
    """Co-simulate the law's controller FMU with its plant FMU; one sample per communication point.

    The FMUs come from the cache (built on first use); each is extracted and instantiated once
    per process and reset per run (gplc_sym.fmu.simulate.load). A value either FMU refuses or a
    non-finite result inside one is an FMUError naming both FMUs and the time.
    """
    n_steps = communication_steps(scenario.duration, communication_step)
    controller = load(cached_fmu(law, "controller"), "controller")
    plant = load(cached_fmu(law, "plant", PLANT_STEP), "plant")
    rows: list[tuple[float, list[float], list[float]]] = []
    block = block_samples(law.n)
    reached = 0.0
    try:
        for sample in _master(controller, plant, law, communication_step, n_steps):
            rows.append(sample)
            reached = sample[0]
            if stop():
                break
            if len(rows) == block:
                yield _to_samples(rows, law)
                rows = []
    except FMICallException as exc:
        detail = fmu_messages()
        raise FMUError(f"co-simulation of {controller.path.name} with {plant.path.name} "
                       f"failed at t = {reached:.6g} s: {exc}" + (f" ({detail})" if detail else "")) from exc
    if rows:
        yield _to_samples(rows, law)


def cosimulate(scenario, communication_step: float = 0.005) -> Samples:
    """The whole co-simulation of a scenario as one block (for scripts and tests)."""
    law = law_of(scenario)
    return Samples.concatenate(cosim_samples(law, scenario, communication_step))


def _master(controller: LoadedFMU, plant: LoadedFMU, law: Law, h: float,
            n_steps: int) -> Iterator[tuple[float, list[float], list[float]]]:
    """The fixed-step master loop: measure, control, actuate, step both; yields (t, plant y, controller y)."""
    n = law.n
    ctl = controller.started(start_values(law, "controller"))
    pl = plant.started({k: v for k, v in start_values(law, "cs", h).items() if k in plant.value_reference})
    measured = plant.refs(measurement_names(law) + [ENERGY])
    measured_in = controller.refs(measurement_names(law))
    commands = controller.refs(command_names(law))
    actuated = plant.refs(actuation_names(law))
    for k in range(n_steps + 1):
        t = k * h
        x = pl.getReal(measured)
        ctl.setReal(measured_in, x[:2 * n])
        y = ctl.getReal(commands)
        yield t, x, y
        if k == n_steps:
            break
        pl.setReal(actuated, y[:len(actuated)])
        pl.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        ctl.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    pl.terminate()
    ctl.terminate()


def _to_samples(rows: list[tuple[float, list[float], list[float]]], law: Law) -> Samples:
    """Master samples (t, plant outputs, controller outputs) as one Samples block."""
    n, m = law.n, len(law.names)
    t = np.array([r[0] for r in rows])
    x = np.array([r[1] for r in rows]).reshape(len(rows), 2 * n + 1)
    y = np.array([r[2] for r in rows]).reshape(len(rows), 2 * n + 3 + 3 * m)
    lam, g, active = (y[:, 2 * n + 3 + k * m:2 * n + 3 + (k + 1) * m] for k in range(3))
    return Samples(time=t, q=x[:, :n], qd=x[:, n:2 * n], control_force=y[:, :n], applied_force=y[:, n:2 * n],
                   energy=x[:, 2 * n], active_count=y[:, 2 * n].round().astype(np.int32),
                   regularized=(y[:, 2 * n + 1] > 0.5).astype(np.uint8),
                   dropped_count=y[:, 2 * n + 2].round().astype(np.int32),
                   value=g, multiplier=lam, active=(active > 0.5).astype(np.uint8))
