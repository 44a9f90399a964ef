"""fmpy runs of the closed-loop FMUs into the result format (backends `fmu-cs`, `fmu-me`).

An FMU is extracted and instantiated once per process and reset between runs (a sweep sets
parameters per run, never rebuilds): instantiating per run costs more than the run itself, and
a fresh logger callback per instance is what crashes fmpy (DESIGN pitfalls).
"""

from __future__ import annotations

import atexit
import shutil
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterator

import fmpy
import numpy as np

from ..formulations import build_controller
from ..scenario import Scenario
from ..simulate import Samples, SimulationError
from .contract import STEP_NAME
from .products import cached_fmu

# ME runs: tight tolerances so the FMU is the accurate reference against the fixed-step RK4.
ME_TOLERANCE = 1e-10
ME_MAX_STEP = 1e-3


@dataclass
class LoadedFMU:
    """An extracted FMU with one live instance."""

    path: Path
    unzipdir: str
    model_description: object
    instance: object
    kind: str
    used: bool = False

    def fresh(self):
        """The instance, reset if a previous run used it."""
        if self.used:
            self.instance.reset()
        self.used = True
        return self.instance


_LOADED: dict[Path, LoadedFMU] = {}


def load(path: Path, kind: str) -> LoadedFMU:
    """Extract and instantiate `path` once per process."""
    path = Path(path)
    if path not in _LOADED:
        unzipdir = fmpy.extract(str(path))
        atexit.register(shutil.rmtree, unzipdir, ignore_errors=True)
        md = fmpy.read_model_description(unzipdir)
        fmi_type = "ModelExchange" if kind == "me" else "CoSimulation"
        instance = fmpy.instantiate_fmu(unzipdir, md, fmi_type=fmi_type)
        _LOADED[path] = LoadedFMU(path, unzipdir, md, instance, kind)
    return _LOADED[path]


def start_values(scenario: Scenario, kind: str) -> dict[str, float]:
    """The scenario as FMU parameters (names as models.py declares them)."""
    values: dict[str, float] = {}
    for i, a in enumerate(scenario.agents):
        values[f"agent[{i}].mass"] = a.mass
        values[f"agent[{i}].buffer_x"], values[f"agent[{i}].buffer_y"] = a.buffer
        values[f"agent[{i}].x0"], values[f"agent[{i}].y0"] = a.position
        values[f"agent[{i}].vx0"], values[f"agent[{i}].vy0"] = a.velocity
    values["omega"], values["zeta"] = scenario.omega, scenario.zeta
    if kind == "cs":
        values[STEP_NAME] = scenario.step
    return values


def output_names(n_agents: int, n_rows: int) -> list[str]:
    agent = [f"agent[{i}].{v}" for v in ("x", "y", "vx", "vy", "fx", "fy") for i in range(n_agents)]
    rows = [f"constraint[{k}].{what}" for what in ("lambda", "value", "active") for k in range(n_rows)]
    return agent + ["energy", "active_count"] + rows


def simulate_loaded(loaded: LoadedFMU, scenario: Scenario, n_rows: int) -> np.ndarray:
    """One fmpy run of the loaded FMU with the scenario's parameters; the structured result."""
    kwargs = dict(stop_time=scenario.duration, output_interval=scenario.output_interval,
                  start_values=start_values(scenario, loaded.kind), output=output_names(scenario.n_agents, n_rows),
                  model_description=loaded.model_description, fmu_instance=loaded.fresh())
    if loaded.kind == "me":
        kwargs.update(solver="CVode", relative_tolerance=ME_TOLERANCE, step_size=ME_MAX_STEP, record_events=False)
    try:
        return fmpy.simulate_fmu(loaded.unzipdir, **kwargs)
    except Exception as exc:  # fmpy raises FMICallException and plain Exception
        raise SimulationError(f"{loaded.path.name}: {exc}") from exc


def to_samples(result: np.ndarray, n_agents: int, n_rows: int) -> Samples:
    """The fmpy result (structured array, OUTPUT_NAMES columns) as one Samples block."""
    col = lambda name: np.asarray(result[name], float)
    stack = lambda a, b: np.stack([np.stack([col(f"agent[{i}].{a}"), col(f"agent[{i}].{b}")], -1)
                                   for i in range(n_agents)], 1)
    rows = lambda what: (np.stack([col(f"constraint[{k}].{what}") for k in range(n_rows)], 1)
                         if n_rows else np.zeros((len(result), 0)))
    return Samples(col("time"), stack("x", "y"), stack("vx", "vy"), stack("fx", "fy"), col("energy"),
                   col("active_count").round().astype(np.int32), rows("value"), rows("lambda"),
                   (rows("active") > 0.5).astype(np.uint8))


def fmu_samples(scenario: Scenario, backend: str) -> tuple[list[str], Iterator[Samples]]:
    """Row names and the (single) sample block of an FMU run of `scenario`."""
    kind = {"fmu-cs": "cs", "fmu-me": "me"}[backend]
    names = row_names(scenario.formulation, scenario.n_agents)
    loaded = load(cached_fmu(scenario.formulation, scenario.n_agents, kind), kind)
    result = simulate_loaded(loaded, scenario, len(names))
    _check_finite(result, loaded)
    return names, iter([to_samples(result, scenario.n_agents, len(names))])


@lru_cache(maxsize=None)
def row_names(formulation: str, n_agents: int) -> list[str]:
    return build_controller(formulation, n_agents).names


def _check_finite(result: np.ndarray, loaded: LoadedFMU) -> None:
    for name in result.dtype.names:
        if not np.all(np.isfinite(result[name])):
            raise SimulationError(f"{loaded.path.name}: non-finite {name} in the result")
