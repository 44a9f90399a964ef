"""Many runs on Dask: the sweep engine of `gplc sweep` (SPEC 9) and the paper's omega x zeta map.

One engine for every parallel run of the product. A task is one run; the tasks go to a Dask
cluster, a local one (``LocalCluster(processes=True)``, one thread per worker process) or an
existing one (``Client(address)``), and their results come back as they complete. Worker
processes live for the whole sweep, so everything a run builds once per process stays built:
the derived controller (`laws`), the shared free flight of the paper map, and the one
extracted, instantiated FMU per model that `fmu.simulate.load` resets between runs. Runs in
one worker process never overlap (`_RUN_LOCK`), so that single FMU instance is never shared
between two runs, even on a worker started with more than one thread.

Sweep file (TOML)::

    scenario = "headon.toml"    # relative to this file; an agent scenario (SPEC 4, 7, 9)
    backend = "fmu-cs"          # python (default), fmu-cs, fmu-me, fmu-cosim
    keep_runs = false           # true: every run's result file as DIR/runs/<run id>.h5
    [grid]                      # cartesian product; keys as for `--set`, each a non-empty array
    omega = [1.0, 1.5, 2.0]
    zeta = [0.5, 1.1]
    [random]                    # optional Monte Carlo: runs with seed 0 .. seeds-1 per grid point
    seeds = 100

Every combination is checked with the scenario's own rules before any run starts, so a key
that is not settable or a value the scenario refuses is bad input (exit 2), naming the sweep
file, the key and the value. A run is identified by its combination: its run id is the text
``key=value`` of each grid key in file order, then ``seed=S`` with [random], joined by ``_``
(``omega=1.5_zeta=0.5_seed=3``; a value that is not a plain file-name piece gets a hash suffix).
Workers receive the scenario as parsed TOML, so runs in memory need no shared files; with
keep_runs a worker writes its run's file itself (through `run.run_scenario`, so the result-file
rules of SPEC 5 hold), and on an existing cluster DIR must then be a path every worker sees.

DIR/summary.h5, written by the client alone as results arrive, one row per run, flushed per
row. Root attribute ``rows`` counts the committed rows: a row is committed once all its columns
are written. The datasets grow a chunk ahead and are cut to ``rows`` when the sweep ends; after
a kill they may hold more, so a reader takes the first ``rows`` entries (`read_summary` does):

- root attributes: ``format`` = "gplc-sweep", ``format_version`` = 1, ``gplc_sym_version``,
  ``created``, ``backend``, ``scenario`` (the path as the sweep file gives it),
  ``scenario_source`` (the scenario as TOML, before overrides), ``grid_keys`` (JSON list, file
  order), ``seeds`` (0 without [random]), ``sweep`` (the latest sweep file's text), ``rows``.
- ``run`` (str), ``seed`` (int64: the seed the run used), ``status`` (str: "ok" or "error"),
  ``message`` (str: "" when ok, else the error), ``elapsed`` (float64 s: the run in its worker,
  NaN when unknown).
- ``grid/<key>``: the run's value of each grid key; int64 when the file gives integers,
  float64 for numbers, str for strings, and otherwise the value's TOML text (attribute
  ``toml`` = 1).
- ``measures/<name>``: every `gplc metrics` measure (SPEC 6, 7): int64 counts (``n_agents``,
  ``n_samples``, ``collisions``, ``obstacle_hits``, ``with_goal``, ``arrived``,
  ``max_dropped``), int8 ``complete``, float64 ``duration``, ``min_distance``, ``makespan``,
  ``regularized_fraction``, and ``arrival_time`` float64 (rows, N). Null (JSON null in
  `gplc metrics --json`, and every measure of a failed run) is NaN in float columns and -1 in
  integer ones; each dataset's ``null`` attribute holds that value and ``unit`` its unit.

A re-run over the same DIR skips every run already in the summary (failed ones too: remove
the summary, or use another DIR, to retry them) and refuses a summary of another scenario,
backend or set of grid keys. A failed run is a row with its message; it never stops the
others. SIGINT or SIGTERM stop the sweep between two rows: the summary keeps every finished run.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import hashlib
import json
import logging
import math
import os
import re
import signal
import threading
import time
import tomllib
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from itertools import product
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import tomli_w

from . import __version__
from .analysis import omega_for_distance, predicted_min_distance
from .formulations import NORM_BASED
from .laws import Law, law_of, structure_of
from .progress import progress as reporter
from .record import Samples
from .run import BACKENDS, Stop, run_scenario, samples_for, stop_requests
from .results import Interrupted, Run
from .scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict
from .simulate import rk4

# ============================================================================ the engine

CLUSTER_CONFIG = {
    "distributed.scheduler.allowed-failures": 0,  # a run that kills its worker is a failed run, not retried
    "distributed.admin.tick.limit": "1h",          # a long run holds the GIL: no "unresponsive loop" noise
    "distributed.worker.profile.enabled": False,
}
"""Dask settings of the local cluster (its scheduler runs in this process, its workers inherit them)."""
CONNECT_TIMEOUT = 10.0
"""s to reach an existing scheduler (--scheduler) before the address counts as bad input."""


class SweepError(ScenarioError):
    """Bad input of a sweep (its file, a combination, the output folder, the scheduler): exit 2."""


def available_workers() -> int:
    """Cores this process may use: a local cluster has one worker process per core."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@contextmanager
def _sigint_ignored():
    """Worker processes spawned meanwhile start with SIGINT ignored (an inherited disposition).

    A Ctrl-C in a terminal goes to the whole process group: the client stops the sweep and
    closes the cluster; workers that took the signal themselves would die mid-run with
    tracebacks first. Only possible from the main thread; elsewhere a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def local_client(workers: int | None = None):
    """A Client of a new LocalCluster: `workers` processes (default: the cores), one thread each.

    Dask's own log stays quiet below CRITICAL: a run's failure comes back as its result, and a
    sweep stopped mid-run closes workers that are still computing, which Dask would report as
    lost heartbeats with tracebacks.
    """
    import dask
    from distributed import Client, LocalCluster
    n = available_workers() if workers is None else int(workers)
    with dask.config.set(CLUSTER_CONFIG), _sigint_ignored():
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # no dashboard; its HTTP
                               silence_logs=logging.CRITICAL)                        # port never collides
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


@contextmanager
def sweep_client(scheduler: str | None = None, workers: int | None = None):
    """The client of a sweep: the cluster at `scheduler`, or a local one of `workers` processes."""
    if scheduler is None:
        with local_client(workers) as client:
            yield client
        return
    from distributed import Client
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise SweepError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler there within "
                         f"{CONNECT_TIMEOUT:g} s: {exc}") from None
    try:
        yield client
    finally:
        client.close()


_SHARED: dict[int, tuple[Any, Any]] = {}
"""Local clusters that `parallel_map` reuses across calls, by worker count, closed at exit."""
_AT_EXIT: list[bool] = []


def shared_client(workers: int):
    """A process-wide local cluster of `workers` processes, started on first use.

    `gplc paper` maps four phases (runs, the map, figures, animations) in a row: one cluster
    serves them all, so its workers keep their controllers and extracted FMUs from phase to phase.
    """
    entry = _SHARED.get(workers)
    if entry is not None and entry[1].status == "running":
        return entry[1]
    if entry is not None:  # its cluster went away: let its context go too
        close_shared_clients(workers)
    if not _AT_EXIT:
        atexit.register(close_shared_clients)
        _AT_EXIT.append(True)
    context = local_client(workers)
    _SHARED[workers] = (context, context.__enter__())
    return _SHARED[workers][1]


def close_shared_clients(workers: int | None = None) -> None:
    """Stop the clusters `shared_client` started, or the one of `workers` (all: at interpreter exit)."""
    for count in [workers] if workers is not None else list(_SHARED):
        context, _client = _SHARED.pop(count)
        try:
            context.__exit__(None, None, None)
        except Exception:  # shutting down: a cluster that is already gone is fine
            pass


def parallel_map(function: Callable, items: Sequence, workers: int, description: str,
                 unit: str = "run", client=None) -> Iterator:
    """function(item) for every item, yielded in order as soon as it and all before it are done.

    On `client`, or else a shared local cluster of `workers` processes when workers > 1 (in
    this process, one item after the other, otherwise). A task's exception is raised here, and
    the tasks not yet done are cancelled. Progress goes to stderr, so stdout carries only results.
    """
    items = list(items)
    bar = reporter(len(items), description, f"{unit}s")
    last = len(items) - 1
    try:
        if client is None and (workers <= 1 or len(items) <= 1):
            for index, item in enumerate(items):
                result = function(item)
                bar.update()
                if index == last:  # done before the consumer takes the last item (it may stop there)
                    bar.close()
                yield result
            return
        client = client or shared_client(workers)
        futures = client.map(function, items, pure=False)
        position = {future.key: index for index, future in enumerate(futures)}
        done: dict[int, Any] = {}
        following = 0
        try:
            for future in _completed(futures):
                done[position[future.key]] = future.result()
                bar.update()
                while following in done:
                    if following == last:
                        bar.close()
                    following += 1
                    yield done.pop(following - 1)
        finally:
            client.cancel([f for f in futures if not f.done()])
    except BaseException as exc:
        bar.close(failed=not isinstance(exc, GeneratorExit))
        raise
    finally:
        bar.close()


def _completed(futures) -> Iterator:
    from distributed import as_completed
    return as_completed(futures)


# ============================================================================ the paper's map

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


def _call(task: tuple[MinDistance, str, float, float]) -> float:
    simulate, formulation, omega, zeta = task
    return simulate(formulation, omega, zeta)


def run_sweep(simulate: MinDistance, backend: str, speed: float, buffer: float,
              omega: np.ndarray, zeta: np.ndarray, formulations: Sequence[str] = FORMULATIONS,
              workers: int | None = None, client=None) -> SweepResult:
    """Simulate every (formulation, zeta, omega) point with `simulate` on the engine and predict it."""
    grid = [(f, float(z), float(w)) for f in formulations for z in zeta for w in omega]
    tasks = [(simulate, f, w, z) for f, z, w in grid]
    values = list(parallel_map(_call, tasks, available_workers() if workers is None else workers, "sweep",
                               client=client))
    shape = (len(formulations), len(zeta), len(omega))
    predicted = [predicted_min_distance(f, w, z, speed, buffer) for f, z, w in grid]
    return SweepResult(tuple(formulations), np.asarray(omega, float), np.asarray(zeta, float),
                       np.reshape(values, shape), np.reshape(predicted, shape), backend, speed, buffer)


# ============================================================================ sweep files

SWEEP_KEYS = ("scenario", "backend", "keep_runs", "grid", "random")
RANDOM_KEYS = ("seeds",)
DEFAULT_BACKEND = "python"
MAX_RUNS = 10 ** 6
"""Most runs one sweep file may ask for: every combination is validated before the first run."""
MAX_RUN_ID = 120
"""Characters of a run id before it is shortened to a hash (it names DIR/runs/<run id>.h5)."""
_PLAIN = re.compile(r"[A-Za-z0-9_.+=-]+")


@dataclass(frozen=True)
class Combination:
    """One run of a sweep: its grid values (in the order of the grid keys), seed and overrides."""

    run_id: str
    values: tuple
    seed: int
    overrides: tuple[str, ...]
    structure: Any = field(compare=False)  # the law's Structure: runs sharing it share one FMU


@dataclass(frozen=True, eq=False)
class RunTask:
    """A run as a worker receives it: the scenario as parsed TOML, so the worker reads no file."""

    run_id: str
    data: dict
    origin: str
    overrides: tuple[str, ...]
    backend: str
    out: str | None  # the run's result file when the sweep keeps runs

    def scenario(self):
        return dataclasses.replace(scenario_from_dict(self.data, self.origin, None, self.overrides), path=self.origin)


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep file; `runs` is every combination, in grid order then seed."""

    path: Path
    text: str
    scenario: str                   # as the sweep file gives it
    scenario_path: Path             # resolved against the sweep file's folder
    scenario_data: dict
    scenario_source: str            # the scenario as TOML (canonical, before overrides)
    backend: str
    keep_runs: bool
    grid: tuple[tuple[str, tuple], ...]
    seeds: int | None
    runs: tuple[Combination, ...]
    n_agents: int

    @property
    def grid_keys(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.grid)

    def task(self, combination: Combination, out: Path) -> RunTask:
        run_file = str((Path(out) / "runs" / f"{combination.run_id}.h5").absolute()) if self.keep_runs else None
        return RunTask(combination.run_id, self.scenario_data, str(self.scenario_path), combination.overrides,
                       self.backend, run_file)


def toml_value(value: Any) -> str:
    """The TOML text of a value, as `--set KEY=VALUE` reads it back."""
    return tomli_w.dumps({"v": value})[len("v = "):].strip()


def run_id(parts: Sequence[tuple[str, Any]]) -> str:
    """``key=value`` per part joined by ``_``; a hash suffix when a value is not file-name safe."""
    if not parts:
        return "run"
    texts = [(key, toml_value(value)) for key, value in parts]
    shown = "_".join(f"{key}={text[1:-1] if isinstance(value, str) else text}"
                     for (key, text), (_, value) in zip(texts, parts))
    if _PLAIN.fullmatch(shown) and len(shown) <= MAX_RUN_ID:
        return shown
    digest = hashlib.sha256("\n".join(f"{k}={t}" for k, t in texts).encode()).hexdigest()[:12]
    return f"{re.sub(r'[^A-Za-z0-9_.+=-]+', '-', shown)[:MAX_RUN_ID - 13]}-{digest}"


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and every combination's scenario (SweepError: exit 2)."""
    origin = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except FileNotFoundError:
        raise SweepError(f"{origin}: file not found") from None
    except IsADirectoryError:
        raise SweepError(f"{origin}: is a folder, not a sweep file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"{origin}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    except ValueError as exc:
        raise SweepError(f"{origin}: invalid TOML: {exc}") from None

    def fail(key: str, problem: str) -> SweepError:
        return SweepError(f"{origin}: {key}: {problem}")

    for key in data:
        if key not in SWEEP_KEYS:
            raise fail(key, f"unknown key; expected one of {', '.join(SWEEP_KEYS)}")
    scenario = data.get("scenario")
    if not isinstance(scenario, str) or not scenario.strip():
        raise fail("scenario", "missing or not a file name: the scenario file (TOML), relative to this file"
                   + ("" if scenario is None else f", got {scenario!r}"))
    backend = data.get("backend", DEFAULT_BACKEND)
    if backend not in BACKENDS:
        raise fail("backend", f"expected one of {', '.join(BACKENDS)}, got {backend!r}")
    keep_runs = data.get("keep_runs", False)
    if not isinstance(keep_runs, bool):
        raise fail("keep_runs", f"expected true or false, got {keep_runs!r}")
    grid = _grid(data.get("grid", {}), fail)
    seeds = _seeds(data.get("random"), fail)
    if seeds is not None and "seed" in dict(grid):
        raise fail("grid.seed", "both [grid] seed and [random] seeds give the seed; keep one of the two")
    total = math.prod(len(values) for _, values in grid) * (seeds or 1)
    if total > MAX_RUNS:
        raise fail("grid", f"{total} runs; at most {MAX_RUNS} per sweep file")

    scenario_path = Path(origin).parent / scenario
    scenario_origin = str(scenario_path)
    try:
        base = load_scenario(scenario_path)
    except ScenarioError as exc:
        raise fail("scenario", str(exc)) from None
    if not isinstance(base, Scenario):
        raise fail("scenario", f"{scenario_origin} is a System scenario (SPEC 8); a sweep measures agent runs "
                               f"(`gplc metrics`)")
    with open(scenario_path, "rb") as handle:
        scenario_data = tomllib.load(handle)
    keys = [key for key, _ in grid]
    runs, n_agents = [], base.n_agents
    for values in product(*(values for _, values in grid)):
        parts = list(zip(keys, values))
        overrides = tuple(f"{key}={toml_value(value)}" for key, value in parts)
        checked = overrides + ((f"seed={seeds - 1}",) if seeds else ())  # the largest seed of the point
        try:
            point = scenario_from_dict(scenario_data, scenario_origin, None, checked)
        except ScenarioError as exc:
            shown = ", ".join(f"{key} = {toml_value(value)}" for key, value in parts)
            raise fail(f"grid ({shown})", str(exc)) from None
        n_agents = max(n_agents, point.n_agents)
        structure = structure_of(point)
        for seed in range(seeds) if seeds else (point.seed,):
            tail = [("seed", seed)] if seeds else []
            runs.append(Combination(run_id(parts + tail), tuple(values), seed,
                                    overrides + tuple(f"seed={seed}" for _ in tail), structure))
    return Sweep(Path(path), text, scenario, scenario_path, scenario_data, tomli_w.dumps(scenario_data), backend,
                 keep_runs, grid, seeds, tuple(runs), n_agents)


def _grid(table: Any, fail: Callable[[str, str], SweepError]) -> tuple[tuple[str, tuple], ...]:
    if not isinstance(table, dict):
        raise fail("grid", f"must be a table of KEY = [values], got {table!r}")
    grid = []
    for key, values in table.items():
        where = f"grid.{key}"
        if not isinstance(values, list) or not values:
            raise fail(where, f"expected a non-empty array of values, got {values!r}")
        seen: dict[str, Any] = {}
        for value in values:
            if isinstance(value, dict):
                raise fail(where, f"a value must be a number, string, boolean or array, got the table {value!r}")
            text = toml_value(value)
            if text in seen:
                raise fail(where, f"the value {text} is given twice")
            seen[text] = value
        grid.append((key, tuple(values)))
    return tuple(grid)


def _seeds(table: Any, fail: Callable[[str, str], SweepError]) -> int | None:
    if table is None:
        return None
    if not isinstance(table, dict):
        raise fail("random", f"must be a table with seeds = S, got {table!r}")
    for key in table:
        if key not in RANDOM_KEYS:
            raise fail(f"random.{key}", f"unknown key; expected one of {', '.join(RANDOM_KEYS)}")
    seeds = table.get("seeds")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_RUNS:
        raise fail("random.seeds", f"expected a number of seeds from 1 to {MAX_RUNS}, got {seeds!r}")
    return seeds


# ============================================================================ one run, in a worker

_RUN_LOCK = threading.Lock()
"""One run at a time per process: the process's one instance of each FMU is never shared."""


def run_one(task: RunTask) -> dict:
    """A run's status and measures; any failure of the run is a result ("error"), never raised."""
    with _RUN_LOCK:
        start = time.perf_counter()
        try:
            measured, status, message = _measure(task), "ok", ""
        except Exception as exc:
            measured, status, message = None, "error", f"{type(exc).__name__}: {exc}"
        elapsed = time.perf_counter() - start
    return {"status": status, "message": message, "metrics": measured, "elapsed": elapsed}


def _measure(task: RunTask) -> dict:
    from .metrics import metrics_of
    from .results import read_run
    scenario = task.scenario()
    if task.out is None:
        law, blocks = samples_for(scenario, task.backend)
        return metrics_of(memory_run(law, blocks), source=task.run_id)
    path = run_scenario(scenario, Path(task.out), task.backend, force=True)  # not in the summary: ours to redo
    return metrics_of(read_run(path, warn=False), source=str(path))


def memory_run(law: Law, blocks: Iterable[Samples]) -> Run:
    """A whole run held in memory, as `results.read_run` would give it back from its file."""
    samples = Samples.concatenate(blocks).typed()
    return Run(samples, law.layout, {"complete": True}, law.parameters, None, law.obstacles, "")


# ============================================================================ summary.h5

SUMMARY_NAME = "summary.h5"
SUMMARY_FORMAT, SUMMARY_VERSION = "gplc-sweep", 1
INT_NULL, FLOAT_NULL = -1, math.nan
MEASURES: dict[str, tuple[str, str]] = {
    "n_agents": ("int64", "1"), "n_samples": ("int64", "1"), "duration": ("float64", "s"),
    "complete": ("int8", "1"), "min_distance": ("float64", "m"), "collisions": ("int64", "1"),
    "obstacle_hits": ("int64", "1"), "with_goal": ("int64", "1"), "arrived": ("int64", "1"),
    "arrival_time": ("float64", "s"), "makespan": ("float64", "s"), "regularized_fraction": ("float64", "1"),
    "max_dropped": ("int64", "1"),
}
"""The `gplc metrics` measures and their columns; a measure metrics adds later gets a column
on first sight (float64, or int64 for integers), null in the rows before it."""
PER_AGENT = ("arrival_time",)
FIXED_COLUMNS = ("run", "seed", "status", "message", "elapsed")
CHUNK_ROWS = 256


def _string_dtype():
    import h5py
    return h5py.string_dtype()


def _grid_kind(values: Iterable[Any]) -> str:
    values = list(values)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int64"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return "float64"
    if all(isinstance(v, str) for v in values):
        return "str"
    return "toml"


class SummaryWriter:
    """DIR/summary.h5 of one sweep: the one writer of its rows (the client), a row at a time."""

    def __init__(self, handle, path: Path, sweep: Sweep):
        self.handle, self.path, self.sweep = handle, path, sweep
        self.rows = int(handle.attrs["rows"])
        self.done = set(handle["run"].asstr()[: self.rows]) if self.rows else set()
        self.last_status = ""
        # Entries past `rows` (room made ahead, or a row cut short by a kill) are not committed:
        # they are written over. The datasets and their nulls are looked up once, not per row.
        self.fixed = {name: _Column(handle[name]) for name in FIXED_COLUMNS}
        self.grid = [_Column(handle["grid"][key]) for key in sweep.grid_keys]
        self.measures = {name: _Column(dataset) for name, dataset in handle["measures"].items()}
        self.room = min(column.dataset.shape[0] for column in self._columns())

    def _columns(self) -> list["_Column"]:
        return [*self.fixed.values(), *self.grid, *self.measures.values()]

    # -- opening

    @staticmethod
    def check(out: Path, sweep: Sweep) -> set[str]:
        """Refuse, as bad input and before any work, an output folder the sweep cannot use;
        return the run ids its summary already has."""
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise SweepError(f"--out {out}: exists and is not a folder")
        parent = out.parent
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if parent.exists() and not parent.is_dir():
            raise SweepError(f"--out {out}: {parent} is not a folder")
        path = out / SUMMARY_NAME
        if not (path.exists() or path.is_symlink()):
            return set()
        if not path.is_file():
            raise SweepError(f"{path}: exists and is not a regular file")
        with _open_existing(path, "r") as handle:
            _check_compatible(handle, path, sweep)
            rows = int(handle.attrs["rows"])
            return set(handle["run"].asstr()[:rows]) if rows else set()

    @classmethod
    def open(cls, out: Path, sweep: Sweep) -> "SummaryWriter":
        import h5py
        cls.check(out, sweep)
        path = Path(out) / SUMMARY_NAME
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            try:
                with h5py.File(temporary, "w") as handle:
                    _create(handle, sweep)
                os.replace(temporary, path)
            finally:
                temporary.unlink(missing_ok=True)
        handle = _open_existing(path, "r+")
        try:
            _check_compatible(handle, path, sweep)
            _extend(handle, sweep)
            return cls(handle, path, sweep)
        except BaseException:
            handle.close()
            raise

    def __enter__(self) -> "SummaryWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Cut every dataset to the committed rows and close the file."""
        if self.handle.id.valid:
            try:
                for column in self._columns():
                    column.dataset.resize(self.rows, axis=0)
            finally:
                self.handle.close()

    # -- writing

    def append(self, combination: Combination, result: dict) -> None:
        """One run's row, every column written before the row count commits it, then flushed."""
        handle, n = self.handle, self.rows
        measured = result.get("metrics") or {}
        for name in measured:
            if name not in self.measures:
                self.measures[name] = _Column(_measure_column(handle["measures"], name, measured[name], self.room))
        if n >= self.room:  # room for the next CHUNK_ROWS rows, cut back to `rows` on close
            self.room = n + CHUNK_ROWS
            for column in self._columns():
                column.dataset.resize(self.room, axis=0)
        values = {"run": combination.run_id, "seed": combination.seed, "status": result["status"],
                  "message": result.get("message") or "", "elapsed": _float(result.get("elapsed"))}
        for name, value in values.items():
            self.fixed[name].dataset[n] = value
        for column, value in zip(self.grid, combination.values):
            column.dataset[n] = toml_value(value) if column.toml else value
        for name, column in self.measures.items():
            column.dataset[n] = column.stored(measured.get(name))
        handle.attrs["rows"] = n + 1
        handle.flush()
        self.rows, self.last_status = n + 1, values["status"]
        self.done.add(combination.run_id)


def _open_existing(path: Path, mode: str):
    import h5py
    try:
        return h5py.File(path, mode)
    except OSError as exc:
        text = str(exc)
        if "lock" in text.lower():
            raise SweepError(f"{path}: in use by another process (another sweep over the same folder?): {text}") from None
        raise SweepError(f"{path}: not a readable sweep summary (HDF5): {text}") from None


def _check_compatible(handle, path: Path, sweep: Sweep) -> None:
    """The summary must be of this sweep's scenario, backend and grid keys to be continued."""
    attrs = handle.attrs
    if _text(attrs.get("format")) != SUMMARY_FORMAT or int(attrs.get("format_version", -1)) != SUMMARY_VERSION:
        raise SweepError(f"{path}: not a {SUMMARY_FORMAT} summary of version {SUMMARY_VERSION}")
    other = "; give another --out for a different sweep"
    if _text(attrs["backend"]) != sweep.backend:
        raise SweepError(f"{path}: its runs are on backend {_text(attrs['backend'])}, this sweep's on {sweep.backend}{other}")
    if json.loads(_text(attrs["grid_keys"])) != list(sweep.grid_keys):
        raise SweepError(f"{path}: its grid keys are {json.loads(_text(attrs['grid_keys']))}, this sweep's "
                         f"{list(sweep.grid_keys)}{other}")
    if _text(attrs["scenario_source"]) != sweep.scenario_source:
        raise SweepError(f"{path}: its runs are of another scenario than {sweep.scenario_path} (the scenario "
                         f"changed since){other}")
    if bool(int(attrs["seeds"])) != (sweep.seeds is not None):
        raise SweepError(f"{path}: its sweep {'has' if int(attrs['seeds']) else 'has no'} [random] seeds, this one "
                         f"{'has' if sweep.seeds else 'has none'}{other}")
    for key, values in sweep.grid:
        dataset = handle["grid"][key]
        for value in values:
            if not _fits(value, dataset):
                raise SweepError(f"{sweep.path}: grid.{key}: {toml_value(value)} does not fit the column of "
                                 f"{path} ({dataset.dtype}){other}")


def _fits(value: Any, dataset) -> bool:
    if dataset.attrs.get("toml", 0):
        return True
    kind = dataset.dtype.kind
    if kind == "i":
        return isinstance(value, int) and not isinstance(value, bool) and -2 ** 63 <= value < 2 ** 63
    if kind == "f":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, str)


def _create(handle, sweep: Sweep) -> None:
    attrs = handle.attrs
    attrs.update(format=SUMMARY_FORMAT, format_version=SUMMARY_VERSION, gplc_sym_version=__version__,
                 created=datetime.now(timezone.utc).isoformat(timespec="seconds"), backend=sweep.backend,
                 scenario=sweep.scenario, scenario_source=sweep.scenario_source,
                 grid_keys=json.dumps(list(sweep.grid_keys)), seeds=int(sweep.seeds or 0), rows=0)
    strings = _string_dtype()
    _column(handle, "run", strings, "", None, "run id (DIR/runs/<run id>.h5 when the sweep keeps runs)")
    _column(handle, "seed", "int64", "1", None, "the scenario seed of the run")
    _column(handle, "status", strings, "", None, "ok, or error")
    _column(handle, "message", strings, "", None, "the error of a failed run; empty when ok")
    _column(handle, "elapsed", "float64", "s", FLOAT_NULL, "wall time of the run in its worker")
    grid = handle.create_group("grid")
    for key, values in sweep.grid:
        kind = _grid_kind(values)
        dataset = _column(grid, key, strings if kind in ("str", "toml") else kind, "", None, f"grid value of {key}")
        dataset.attrs["toml"] = int(kind == "toml")
    measures = handle.create_group("measures")
    for name, (dtype, unit) in MEASURES.items():
        width = sweep.n_agents if name in PER_AGENT else None
        _column(measures, name, dtype, unit, FLOAT_NULL if dtype == "float64" else INT_NULL,
                f"gplc metrics: {name}", width)


def _extend(handle, sweep: Sweep) -> None:
    """A re-run over the summary: the latest sweep text, the largest seed count, wide enough rows."""
    handle.attrs["sweep"] = sweep.text
    handle.attrs["seeds"] = max(int(handle.attrs["seeds"]), int(sweep.seeds or 0))
    for name in PER_AGENT:
        dataset = handle["measures"].get(name)
        if dataset is not None and dataset.shape[1] < sweep.n_agents:
            raise SweepError(f"{handle.filename}: {name} holds {dataset.shape[1]} agents, this sweep has "
                             f"{sweep.n_agents}; give another --out")


def _column(group, name: str, dtype, unit: str, null, meaning: str, width: int | None = None, rows: int = 0):
    shape, chunks = ((rows,), (CHUNK_ROWS,)) if width is None else ((rows, width), (CHUNK_ROWS, max(width, 1)))
    dataset = group.create_dataset(name, shape=shape, maxshape=(None,) + shape[1:], dtype=dtype, chunks=chunks,
                                   **({} if null is None else {"fillvalue": null}))
    dataset.attrs.update(unit=unit, meaning=meaning)
    if null is not None:
        dataset.attrs["null"] = null
    return dataset


def _measure_column(group, name: str, value: Any, rows: int):
    """A column for a measure the summary does not have yet (null in the rows before)."""
    if isinstance(value, (list, tuple)):
        return _column(group, name, "float64", "", FLOAT_NULL, f"gplc metrics: {name}", len(value), rows)
    if isinstance(value, int):
        return _column(group, name, "int64", "", INT_NULL, f"gplc metrics: {name}", None, rows)
    return _column(group, name, "float64", "", FLOAT_NULL, f"gplc metrics: {name}", None, rows)


@dataclass
class _Column:
    """A summary dataset with what writing a row to it needs, read once."""

    dataset: Any
    null: Any = None
    toml: bool = False
    width: int | None = None

    def __post_init__(self) -> None:
        attrs = self.dataset.attrs
        self.null = attrs["null"] if "null" in attrs else None
        self.toml = bool(attrs.get("toml", 0))
        self.width = self.dataset.shape[1] if self.dataset.ndim == 2 else None
        self.integer = self.dataset.dtype.kind == "i"

    def stored(self, value: Any) -> Any:
        """A measure as the column stores it: null (None) as the column's null, lists padded with NaN."""
        if self.width is not None:
            row = np.full(self.width, np.nan)
            for i, item in enumerate(list(value or ())[: self.width]):
                row[i] = np.nan if item is None else float(item)
            return row
        if value is None or isinstance(value, (list, tuple, dict, str)):  # null, or a shape it cannot hold
            return self.null
        return int(value) if self.integer else float(value)


def _float(value: Any) -> float:
    return math.nan if value is None else float(value)


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def read_summary(path: str | Path) -> list[dict]:
    """The committed rows of a summary.h5, null measures as None (what `gplc metrics --json` gives).

    Each row: run, seed, status, message, elapsed, grid {key: value} and metrics {measure: value}
    (None for a failed run). Readable while a sweep writes it (HDF5 file locking is not used).
    """
    import h5py
    with h5py.File(path, "r", locking=False) as handle:
        if _text(handle.attrs.get("format")) != SUMMARY_FORMAT:
            raise ValueError(f"{path}: not a {SUMMARY_FORMAT} summary")
        n = int(handle.attrs["rows"])
        keys = json.loads(_text(handle.attrs["grid_keys"]))
        fixed = {name: (handle[name].asstr()[:n] if handle[name].dtype.kind == "O" else handle[name][:n])
                 for name in ("run", "seed", "status", "message", "elapsed")}
        grid = {key: (handle["grid"][key].asstr()[:n] if handle["grid"][key].dtype.kind == "O"
                      else handle["grid"][key][:n], bool(handle["grid"][key].attrs.get("toml", 0))) for key in keys}
        measures = {name: (dataset[:n], dataset.attrs["null"]) for name, dataset in handle["measures"].items()}
    rows = []
    for i in range(n):
        metrics = None
        if fixed["status"][i] == "ok":
            metrics = {name: _loaded(values[i], null) for name, (values, null) in measures.items()}
            if "arrival_time" in metrics and metrics.get("n_agents") is not None:
                metrics["arrival_time"] = metrics["arrival_time"][: metrics["n_agents"]]
            if metrics.get("complete") is not None:
                metrics["complete"] = bool(metrics["complete"])
        rows.append({"run": str(fixed["run"][i]), "seed": int(fixed["seed"][i]), "status": str(fixed["status"][i]),
                     "message": str(fixed["message"][i]), "elapsed": float(fixed["elapsed"][i]),
                     "grid": {key: _grid_value(values[i], toml) for key, (values, toml) in grid.items()},
                     "metrics": metrics})
    return rows


def _loaded(value: Any, null: Any) -> Any:
    if np.ndim(value):
        return [None if math.isnan(v) else float(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if math.isnan(value) else float(value)
    return None if int(value) == int(null) else int(value)


def _grid_value(value: Any, toml: bool) -> Any:
    if toml:
        return tomllib.loads(f"v = {value}")["v"]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    return str(value)


# ============================================================================ the sweep command

@dataclass
class SweepStats:
    """What one invocation did: runs planned, skipped (already in the summary), ok, failed."""

    summary: Path
    planned: int
    skipped: int
    workers: int
    ok: int = 0
    failed: int = 0
    elapsed: float = 0.0

    @property
    def executed(self) -> int:
        return self.ok + self.failed

    def count(self, status: str) -> None:
        if status == "ok":
            self.ok += 1
        else:
            self.failed += 1

    def line(self) -> str:
        if not self.executed:
            return f"{self.summary}: nothing to run, all {self.planned} runs are in the summary"
        rate = f", {self.executed / self.elapsed:.3g} runs/s" if self.executed and self.elapsed > 0 else ""
        skipped = f"; {self.skipped} already in the summary" if self.skipped else ""
        return (f"{self.summary}: {self.executed} runs ({self.ok} ok, {self.failed} failed) in {self.elapsed:.1f} s "
                f"on {self.workers} worker{'' if self.workers == 1 else 's'}{rate}{skipped}; "
                f"{self.skipped + self.executed} of {self.planned} done")


def sweep_command(sweep: Sweep, out: Path, scheduler: str | None = None, workers: int | None = None,
                  progress: bool = True) -> SweepStats:
    """`gplc sweep`: check DIR, then run what is not yet in its summary on the cluster of `scheduler`
    (or a local one of `workers` processes), started only when there is something to run."""
    done = SummaryWriter.check(out, sweep)
    if all(c.run_id in done for c in sweep.runs):
        return SweepStats(Path(out) / SUMMARY_NAME, len(sweep.runs), len(sweep.runs), 0)
    with sweep_client(scheduler, workers) as client:
        return execute_sweep(sweep, out, client, progress)


def execute_sweep(sweep: Sweep, out: Path, client, progress: bool = True) -> SweepStats:
    """Every run of `sweep` not yet in DIR/summary.h5 on `client`, each row written as it arrives.

    SIGINT and SIGTERM (main thread) stop it between two rows: Interrupted, the summary intact.
    """
    out = Path(out)
    with SummaryWriter.open(out, sweep) as summary:
        pending = [c for c in sweep.runs if c.run_id not in summary.done]
        stats = SweepStats(summary.path, len(sweep.runs), len(sweep.runs) - len(pending), len(client.nthreads()))
        if sweep.keep_runs and pending:
            (out / "runs").mkdir(parents=True, exist_ok=True)
        first, rest = _warm_up(pending, sweep.backend)
        submitted: dict[str, Combination] = {}
        futures: list = []

        def submit(combinations: list[Combination]) -> list:
            if not combinations:
                return []
            tag = os.urandom(4).hex()  # one sweep's keys never meet another's on a shared scheduler
            batch = client.map(run_one, [sweep.task(c, out) for c in combinations],
                               key=[f"gplc-run-{c.run_id}-{tag}" for c in combinations], pure=False)
            submitted.update((f.key, c) for f, c in zip(batch, combinations))
            futures.extend(batch)
            return batch

        start = time.perf_counter()
        try:
            with reporter(len(pending), "sweep", "runs", enabled=progress) as bar, stop_requests(Stop()) as stop:
                from distributed import as_completed
                queue = as_completed(submit(first))
                waiting = len(first)
                while queue.count():  # runs computing, or finished and not yet written
                    stop.check()
                    finished = queue.next_batch(block=False)
                    if not finished:
                        time.sleep(POLL)
                        continue
                    returned = [f for f in finished if f.status == "finished"]
                    results = dict(zip((f.key for f in returned), client.gather(returned)))  # one round trip
                    for future in finished:
                        combination = submitted[future.key]
                        result = results[future.key] if future.key in results else _outcome(future, combination)
                        summary.append(combination, result)  # no signal acts inside: the handler only records
                        stats.count(summary.last_status)
                        bar.update()
                        waiting -= 1
                    if not waiting and rest:  # the warm-up runs are done: now all the others
                        queue.update(submit(rest))
                        waiting, rest = len(rest), []
        except (Interrupted, KeyboardInterrupt) as exc:
            raise Interrupted(f"{exc or 'interrupted by SIGINT'}; {summary.rows} runs are in {summary.path} "
                              f"({stats.executed} of {len(pending)} this time): the same command does the rest") from None
        finally:
            stats.elapsed = time.perf_counter() - start
            client.cancel([f for f in futures if not f.done()])
    return stats


POLL = 0.05
"""s between two looks for finished runs: how soon a SIGINT or SIGTERM is acted on."""


def _warm_up(pending: list[Combination], backend: str) -> tuple[list[Combination], list[Combination]]:
    """FMU backends: one run per law first, so its FMU is built once (into the shared cache), not
    by every worker at once; then all the others."""
    if backend == "python":
        return pending, []
    first: dict[Any, Combination] = {}
    for combination in pending:
        first.setdefault(combination.structure, combination)
    chosen = {c.run_id for c in first.values()}
    return list(first.values()), [c for c in pending if c.run_id not in chosen]


def _outcome(future, combination: Combination) -> dict:
    """The result of a finished task; a task that did not return one (its worker died) is a failed run."""
    if future.status == "finished":
        return future.result()
    if future.status == "cancelled":
        raise Interrupted(f"the cluster cancelled run {combination.run_id}")
    error = future.exception()
    if isinstance(error, (KeyboardInterrupt, Interrupted)):
        raise Interrupted(f"run {combination.run_id} was interrupted in its worker")
    return {"status": "error", "message": f"{type(error).__name__}: {error}", "metrics": None, "elapsed": math.nan}
