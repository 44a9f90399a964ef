"""Parameter map of the head-on case: simulated minimum distance vs the analytic prediction.

The map is built around one injectable per-run function, ``MinDistance``: (formulation,
omega, zeta) -> the first minimum of the approach distance after the onset (centroid distance
for norm-based formulations, x-distance for component-based ones), which is exactly the
quantity eq. 25-26 predict. Any backend can supply it; :func:`min_distance_function` picks one.

The Python backend builds each controller once per process and only changes the parameter
vector per run. Every run stops as soon as the distance rises again after the onset, so a
run costs the time to its minimum rather than the whole duration.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm import tqdm

from .analysis import omega_for_distance, predicted_min_distance
from .formulations import NORM_BASED
from .laws import Law, law_of
from .record import Samples
from .run import samples_for
from .scenario import Scenario, load_scenario
from .simulate import rk4

MinDistance = Callable[[str, float, float], float]
"""(formulation, omega, zeta) -> first minimum of the approach distance [m] after the onset."""

FORMULATIONS = ("norm-centralized", "component-centralized")
"""Formulation 3 equals 2 in the symmetric head-on case (SPEC 2), 4 equals 1: two suffice."""

FULL_GRID = (np.linspace(0.5, 5.0, 31), np.linspace(0.3, 1.2, 10))
"""(omega, zeta): steps of 0.15 rad/s and 0.1, so omega = 2 and zeta = 0.5, 1.0, 1.1 are nodes."""
QUICK_GRID = (np.linspace(0.5, 3.0, 6), np.array([0.5, 0.8, 1.1]))

EDGE_MARGIN = 2.0
"""m. Points whose predicted minimum is below this are at or near the pass-through edge
(omega <= omega_crit gives 0 by definition). Past it the norm-based row's Jacobian -2 dp
vanishes as the centroids meet, so the simulation cannot follow the oscillator; just above it
D = sqrt(d^2 - overshoot) amplifies an error in g by 1 / (2 D) (0.036 m at D = 1.6 m)."""

AGREEMENT_BOUND = 0.02
"""m. Bound on |simulated - predicted| away from the edge. The simulation differs from the
analytic oscillator by an O(step) error: the control switches on inside an RK4 step at the
onset (about 0.013 m at step 0.005 s, 0.06 m at 0.02 s)."""

CHUNK_STEPS = 10
"""Samples per block of the Python runs (one per step): how late after its minimum a run can stop."""


class Trajectory(Protocol):
    """What the minimum needs of a block of samples: a `record.Samples` or a `results.Run`.

    Both carry the flat coordinates q = [x_0, y_0, x_1, y_1, ...] of an agent run.
    """

    q: np.ndarray
    active_count: np.ndarray


class MinimumNotReached(RuntimeError):
    """The run ended before the approach distance rose again: the duration is too short."""


def approach_distance(position: np.ndarray, formulation: str) -> np.ndarray:
    """Per sample: the distance the formulation's analysis is about, for agents 0 and 1.

    Norm-based rows constrain the centroid distance |dp|; component-based rows the distance
    along the approach axis |dp_x|.
    """
    dp = position[:, 0] - position[:, 1]
    return np.linalg.norm(dp, axis=1) if formulation in NORM_BASED else np.abs(dp[:, 0])


def first_minimum(blocks: Iterable[Trajectory], formulation: str) -> float:
    """The minimum of the approach distance up to its first rise after the onset.

    Consumes blocks only until that rise, so a lazy simulator stops early. Defined by the first
    rise (not the global minimum) so the value does not depend on how the blocks are cut.
    """
    best, previous, onset = math.inf, math.inf, False
    for block in blocks:
        distance = approach_distance(block.q.reshape(len(block.q), -1, 2), formulation)
        for value, active in zip(distance, block.active_count > 0):
            onset = onset or bool(active)
            if onset and value > previous:
                return best
            best, previous = min(best, value), value
    raise MinimumNotReached("the approach distance did not rise again before the end of the run; "
                            "increase the scenario duration")


@dataclass(frozen=True)
class _PythonCase:
    """What every Python run of one formulation shares: scenario, controller and free flight."""

    scenario: Scenario
    prefix_time: float
    q: np.ndarray
    qd: np.ndarray


@functools.cache
def _python_case(path: str, formulation: str) -> _PythonCase:
    """Built once per process: the controller, and the state just before the buffers meet.

    Before the onset no row is active at any RK4 stage, so the control is zero whatever omega
    and zeta are, and every run of the sweep shares that stretch bitwise. It ends two samples
    before the first active sample, so that no stage of its last step touches the buffers.
    """
    scenario = load_scenario(path, formulation)
    samples: list[Samples] = []
    for block in rk4(law_of(scenario), scenario.n_steps, scenario.step, block=CHUNK_STEPS):
        samples.append(block)
        if block.active_count.any():
            break
    run = Samples.concatenate(samples)
    k = max(int(np.argmax(run.active_count > 0)) - 2, 0)
    return _PythonCase(scenario, float(run.time[k]), run.q[k], run.qd[k])


@dataclass(frozen=True)
class PythonMinDistance:
    """The Python backend's MinDistance for a scenario file: one controller, p varied per run."""

    scenario_path: str

    def __call__(self, formulation: str, omega: float, zeta: float) -> float:
        case = _python_case(self.scenario_path, formulation)
        scenario = dataclasses.replace(case.scenario, omega=omega, zeta=zeta)
        law: Law = dataclasses.replace(law_of(scenario), q0=case.q, qd0=case.qd)  # law_of caches the controller
        remaining = scenario.n_steps - round(case.prefix_time / scenario.step)
        return first_minimum(rk4(law, remaining, scenario.step, t0=case.prefix_time, block=CHUNK_STEPS), formulation)


@dataclass(frozen=True)
class BackendMinDistance:
    """Any backend's MinDistance through `run.samples_for`: a whole scenario per run.

    The generic path, for backends without a faster per-run entry point.
    """

    scenario_path: str
    backend: str

    def __call__(self, formulation: str, omega: float, zeta: float) -> float:
        scenario = load_scenario(self.scenario_path, formulation, [f"omega={omega!r}", f"zeta={zeta!r}"])
        _, blocks = samples_for(scenario, self.backend)
        return first_minimum(blocks, formulation)


def min_distance_function(scenario_path: str | Path, backend: str) -> MinDistance:
    """The per-run function of `backend` for the sweep of `scenario_path`."""
    if backend == "python":
        return PythonMinDistance(str(scenario_path))
    return BackendMinDistance(str(scenario_path), backend)


@dataclass
class SweepResult:
    """The map: axes (formulation, zeta, omega) for ``simulated`` and ``predicted`` [m]."""

    formulations: tuple[str, ...]
    omega: np.ndarray
    zeta: np.ndarray
    simulated: np.ndarray
    predicted: np.ndarray
    backend: str
    speed: float
    buffer: float

    @property
    def error(self) -> np.ndarray:
        return self.simulated - self.predicted

    @property
    def regular(self) -> np.ndarray:
        """Where the prediction is meant to hold: away from the pass-through edge."""
        return self.predicted >= EDGE_MARGIN

    def omega_crit(self, formulation: str) -> np.ndarray:
        """The pass-through edge omega_crit(zeta) along the zeta axis."""
        return np.array([omega_for_distance(formulation, z, self.speed, self.buffer, 0.0) for z in self.zeta])

    def max_regular_error(self) -> float:
        return float(np.abs(self.error[self.regular]).max())

    def save(self, path: Path) -> None:
        np.savez(path, formulations=np.array(self.formulations), omega=self.omega, zeta=self.zeta,
                 simulated=self.simulated, predicted=self.predicted, backend=self.backend,
                 speed=self.speed, buffer=self.buffer, regular=self.regular,
                 edge_margin=EDGE_MARGIN, agreement_bound=AGREEMENT_BOUND)

    @staticmethod
    def load(path: Path) -> "SweepResult":
        with np.load(path) as data:
            return SweepResult(tuple(str(f) for f in data["formulations"]), data["omega"], data["zeta"],
                               data["simulated"], data["predicted"], str(data["backend"]),
                               float(data["speed"]), float(data["buffer"]))


def head_on_geometry(scenario_path: str | Path) -> tuple[float, float]:
    """(per-robot speed V, buffer r) of a symmetric head-on scenario, for the prediction."""
    scenario = load_scenario(scenario_path, FORMULATIONS[0])
    agent = scenario.agents[0]
    return float(np.hypot(*agent.velocity)), float(agent.buffer[0])


def available_workers() -> int:
    """Cores this process may use: the pool is only worth it with more than one."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _call(task: tuple[MinDistance, str, float, float]) -> float:
    simulate, formulation, omega, zeta = task
    return simulate(formulation, omega, zeta)


def parallel_map(function: Callable, items: Sequence, workers: int, description: str,
                 unit: str = "run") -> Iterator:
    """function(item) for every item in order, on a process pool when workers > 1.

    The progress bar goes to stderr, so stdout carries only results.
    """
    bar = dict(total=len(items), desc=description, unit=unit, leave=False, file=sys.stderr)
    if workers <= 1 or len(items) <= 1:
        yield from tqdm(map(function, items), **bar)
        return
    chunk = max(1, len(items) // (32 * workers))  # small chunks: run times vary, keep the tail short
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield from tqdm(pool.map(function, items, chunksize=chunk), **bar)


def run_sweep(simulate: MinDistance, backend: str, speed: float, buffer: float,
              omega: np.ndarray, zeta: np.ndarray, formulations: Sequence[str] = FORMULATIONS,
              workers: int | None = None) -> SweepResult:
    """Simulate every (formulation, zeta, omega) point with `simulate` and predict it."""
    grid = [(f, float(z), float(w)) for f in formulations for z in zeta for w in omega]
    tasks = [(simulate, f, w, z) for f, z, w in grid]
    values = list(parallel_map(_call, tasks, available_workers() if workers is None else workers, "sweep"))
    shape = (len(formulations), len(zeta), len(omega))
    predicted = [predicted_min_distance(f, w, z, speed, buffer) for f, z, w in grid]
    return SweepResult(tuple(formulations), np.asarray(omega, float), np.asarray(zeta, float),
                       np.reshape(values, shape), np.reshape(predicted, shape), backend, speed, buffer)
