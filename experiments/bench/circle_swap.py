"""Circle-swap benchmark: GPLC against ORCA and a CBF-QP filter, side by side, N = 16 ... 10000.

    python experiments/bench/circle_swap.py --n 16 64 256 1024 4096 10000 \
        --methods orca cbf gplc [--gplc-backend fmu-cs] [--wall-budget 900] [--out DIR]

Why: the README's claim that GPLC scales has to be measured against the peers a reader would
name, on one task, in one run, with one set of measures. The task and the two peers are in
baselines.py (its docstring states the geometry, the time limit, the ORCA settings, the
CBF-QP filter and every measure). This script runs them, runs GPLC through the product's
public API on the same task, and writes into DIR (default experiments/bench/results/):
  circle_swap.json  every result (merged with the file's earlier results unless --fresh, so
                    methods and sizes can be run at different times),
  circle_swap.md    the table and the issue's targets, each with the number that decides it,
  circle_swap.png   wall time per simulated step against N, log-log: per method the core time
                    (solid: ORCA's doStep, CBF-QP's solve call, GPLC's fmi2DoStep; what the
                    targets compare) and the whole step (dashed), each with the least-squares
                    slope in log-log of its points N >= 256 in the legend.

GPLC, exactly: the task is written as a scenario TOML (format of experiments/scenarios/
circle16.toml: norm-decentralized, step = dt = 0.05 s, mass 10, buffer 0.9 m, omega 4, zeta 1,
max_speed 1.5, relax_time 1.0, "right-hand-clear" deadlock resolution at 45 degrees (clearance
gain and margin at their defaults, 2 1/s and 1.2 m), engine "crowd" (the
O(N) engine at every N, also at 16 where "auto" would pick the symbolic one), radius 0.5 m and goal_tolerance
0.05 m for the measures, duration = the baselines' time limit rounded up to whole output
intervals), loaded with gplc_sym.scenario.load_scenario, derived with gplc_sym.laws.law_of
(timed: `derive_s`), its FMU built by gplc_sym.fmu.products.cached_fmu(law, "cs") (timed:
`build_s`, ~0 when the cache already had it; --fresh-fmu-cache makes it a first-use build), then run by gplc_sym.run.run_scenario with
constraints=False (the measures need positions only). The same scenario cut to one output
interval is run first: its wall time (`setup_s`: loading and instantiating the FMU, opening the
result file) is subtracted, so `wall_per_step` = (full run wall - setup_s) / steps, as the
baselines time their stepping only. It includes writing the HDF5 samples. The output interval
is one step while steps * N <= 2e7 agent-samples, coarser above (stated per run), so the
distance measures of GPLC are taken at the output samples; gplc_sym.metrics.metrics_of computes
them (body collisions, min distance, arrivals); deadlock is the baselines' definition applied to
the recorded velocities. A wall budget stops the run by SIGINT, which run_scenario turns into a
partial file (RUN.partial.h5) that is measured like a whole one and marked as cut.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # baselines.py beside this file

from baselines import (CbfSettings, OrcaSettings, Result, STALL_SPEED, STALL_WINDOW, Swap, Tracker,  # noqa: E402
                       circle_swap, peak_rss_mb, simulate_cbf, simulate_orca, stderr_progress)

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE / "results"
DEFAULT_N = (16, 64, 256, 1024, 4096, 10000)
METHODS = ("orca", "cbf", "gplc")
SLOPE_FROM = 256
MAX_AGENT_SAMPLES = 2 * 10 ** 7
# right_hand_angle 45 (default 75) and relax_time 1.0 (0.5 elsewhere): one of the three settings of
# circle_swap_tuning.py's 18 at N = 256 (docs/circle_swap_tuning.md) that brought all 256 robots
# home without a body contact; the defaults leave 9 behind after a squeeze diverged (README "Scale").
# "right-hand-clear" (the rule plus the clearance push) because the plain rule's squeezes diverge
# at N = 1024 (991 of 1024 home, 7 contacts; README "Scale").
GPLC_PARAMETERS = {"mass": 10.0, "buffer": 0.9, "omega": 4.0, "zeta": 1.0, "max_speed": 1.5,
                   "relax_time": 1.0, "deadlock_resolution": "right-hand-clear", "right_hand_angle": 45.0,
                   "engine": "crowd"}
TARGETS = {"orca_ratio_1024": 1.0, "cbf_speedup_64": 20.0, "gplc_slope": 1.1}


# --------------------------------------------------------------------------- slope

def loglog_slope(n: list[float] | np.ndarray, t: list[float] | np.ndarray) -> float:
    """Least-squares slope of log t against log n (the exponent k of t ~ c n^k)."""
    x, y = np.log(np.asarray(n, dtype=float)), np.log(np.asarray(t, dtype=float))
    if x.size < 2 or np.ptp(x) == 0:
        raise ValueError("a slope needs at least two different N")
    slope, _ = np.polyfit(x, y, 1)
    return float(slope)


def fitted_slope(points: list[tuple[int, float]], start: int = SLOPE_FROM) -> float | None:
    """The slope of the points with N >= start, None with fewer than two of them."""
    kept = [(n, t) for n, t in points if n >= start and t > 0 and math.isfinite(t)]
    if len({n for n, _ in kept}) < 2:
        return None
    return loglog_slope([n for n, _ in kept], [t for _, t in kept])


# --------------------------------------------------------------------------- GPLC

def output_every(swap: Swap) -> int:
    """Steps per output sample: 1 while steps * N <= MAX_AGENT_SAMPLES (result files bounded)."""
    return max(1, math.ceil(swap.n_steps * swap.n / MAX_AGENT_SAMPLES))


def gplc_scenario(swap: Swap, name: str, samples: int | None = None, parameters: dict | None = None) -> dict:
    """The scenario dict (TOML layout of circle16.toml) of `swap` for GPLC; `samples` output
    intervals long (default: the time limit, rounded up to whole intervals); `parameters`
    override GPLC_PARAMETERS (circle_swap_tuning.py)."""
    interval = output_every(swap) * swap.dt
    samples = math.ceil(swap.time_limit / interval - 1e-9) if samples is None else samples
    return {
        "name": name, "formulation": "norm-decentralized",
        "duration": round(samples * interval, 9), "step": swap.dt, "output_interval": round(interval, 9),
        "parameters": {**GPLC_PARAMETERS, **(parameters or {}), "max_speed": swap.max_speed,
                       "radius": swap.body_radius, "goal_tolerance": swap.goal_tolerance},
        "agents": [{"position": list(p), "velocity": [0.0, 0.0], "goal": list(g)}
                   for p, g in zip(swap.starts.tolist(), swap.goals.tolist())],
    }


def write_toml(data: dict, path: Path) -> Path:
    import tomli_w
    path.write_text(tomli_w.dumps(data))
    return path


class SigintBudget:
    """SIGINT this process after `budget` s unless cancelled: run_scenario then keeps a partial file."""

    def __init__(self, budget: float | None):
        self.fired = False
        self._done = threading.Event()
        self._timer = None if budget is None else threading.Timer(budget, self._fire)

    def _fire(self) -> None:
        if not self._done.is_set():
            self.fired = True
            os.kill(os.getpid(), signal.SIGINT)

    def __enter__(self) -> "SigintBudget":
        if self._timer is not None:
            self._timer.daemon = True
            self._timer.start()
        return self

    def __exit__(self, *exc) -> None:
        self._done.set()
        if self._timer is not None:
            self._timer.cancel()


def _timed_run(scenario, out: Path, backend: str, budget: float | None, progress: bool) -> tuple[Path, float, bool]:
    """run_scenario under a wall budget: (result file, wall s, cut by the budget)."""
    from gplc_sym.results import Interrupted, partial_path
    from gplc_sym.run import run_scenario
    start = time.perf_counter()
    with SigintBudget(budget) as guard:
        try:
            path = run_scenario(scenario, out, backend=backend, force=True, progress=progress, constraints=False)
        except Interrupted:
            if not guard.fired:
                raise
            path = partial_path(out)
    return path, time.perf_counter() - start, guard.fired


def _deadlocked(run, arrival: list, swap: Swap) -> int:
    """Not arrived and every recorded speed of the last STALL_WINDOW s below STALL_SPEED."""
    time_ = np.asarray(run.time)
    window = time_ >= time_[-1] - STALL_WINDOW + 1e-9
    speed = np.linalg.norm(np.asarray(run.velocity[window]), axis=2)
    stalled = np.all(speed < STALL_SPEED, axis=0)
    return int(sum(1 for i, t in enumerate(arrival) if t is None and stalled[i]))


def simulate_gplc(swap: Swap, backend: str = "fmu-cs", wall_budget: float | None = None,
                  progress: bool = True, workdir: Path | None = None, keep: bool = False,
                  parameters: dict | None = None) -> Result:
    """GPLC on `swap` through the public API (module docstring: what is timed and how)."""
    from gplc_sym.laws import law_of
    from gplc_sym.metrics import metrics_of
    from gplc_sym.results import read_run
    from gplc_sym.scenario import load_scenario
    folder = Path(tempfile.mkdtemp(prefix="circle_swap_")) if workdir is None else workdir
    name = f"circle_swap_{swap.n}"
    scenario = load_scenario(write_toml(gplc_scenario(swap, name, parameters=parameters), folder / f"{name}.toml"))
    short = load_scenario(write_toml(gplc_scenario(swap, f"{name}_setup", samples=1, parameters=parameters),
                                     folder / f"{name}_setup.toml"))
    start = time.perf_counter()
    law = law_of(scenario)
    derive_s = time.perf_counter() - start
    build_s = 0.0
    if backend.startswith("fmu"):
        from gplc_sym.fmu.products import cached_fmu
        start = time.perf_counter()
        cached_fmu(law, backend.split("-")[1] if backend != "fmu-cosim" else "cs")
        build_s = time.perf_counter() - start
    core = _core_per_step(law, scenario, wall_budget) if backend == "fmu-cs" else None
    _, setup_s, _ = _timed_run(short, folder / f"{name}_setup.h5", backend, None, False)
    path, wall, cut = _timed_run(scenario, folder / f"{name}.h5", backend, wall_budget, progress)
    run = read_run(path, warn=False)
    measured = metrics_of(run)
    steps = int(round(float(run.time[-1]) / swap.dt))
    result = _gplc_result(swap, run, measured, steps, wall, setup_s, cut, backend, core,
                          {"derive_s": derive_s, "build_s": build_s, "setup_s": setup_s,
                           "output_every_steps": output_every(swap), "scenario": str(folder / f"{name}.toml")})
    if not keep:
        for file in folder.glob(f"{name}*"):
            file.unlink()
    return result


def started_cs(law, step: float):
    """The law's cs FMU (built on first use), loaded once per process as run_scenario loads it
    (gplc_sym.fmu.simulate.load: so a run after this one reuses the extracted FMU and its
    value references), reset and initialized at the law's start: (instance, value references)."""
    from gplc_sym.fmu.products import cached_fmu
    from gplc_sym.fmu.simulate import load, start_values
    loaded = load(cached_fmu(law, "cs"), "cs")
    return loaded.started(start_values(law, "cs", step)), loaded.value_reference


def _core_per_step(law, scenario, budget: float | None) -> float:
    """The FMU's stepping alone, as ORCA's `core`: fmi2DoStep of one 0.05 s step after another
    over the whole swap (or as far as the wall budget reaches), nothing read or recorded."""
    slave, _ = started_cs(law, scenario.step)
    start, steps = time.perf_counter(), 0
    while steps < scenario.n_steps and (budget is None or time.perf_counter() - start < budget):
        slave.doStep(steps * scenario.step, scenario.step)
        steps += 1
    return (time.perf_counter() - start) / max(steps, 1)


def _gplc_result(swap: Swap, run, measured: dict, steps: int, wall: float, setup_s: float, cut: bool,
                 backend: str, core: float | None, extra: dict) -> Result:
    arrival = measured["arrival_time"]
    per_step = (wall - setup_s) / steps if steps else math.nan
    min_distance = measured["min_distance"]
    settings = {**GPLC_PARAMETERS, "formulation": "norm-decentralized", "backend": backend,
                "step": swap.dt, "radius": swap.body_radius, "goal_tolerance": swap.goal_tolerance}
    return Result(
        method="gplc", n=swap.n, settings=settings, steps=steps, steps_planned=swap.n_steps,
        simulated_time=steps * swap.dt, time_limit=swap.time_limit, completed=not cut,
        stop_reason=f"wall budget: timed out after {wall:.0f} s wall, {steps} steps" if cut else "time limit",
        wall_stepping=wall - setup_s, wall_per_step=per_step, wall_per_step_median=per_step, wall_per_step_peak=None,
        core_per_step=core, wall_total=wall, arrived=int(measured["arrived"]),
        all_arrived=measured["arrived"] == swap.n, makespan=measured["makespan"],
        collisions=int(measured["collisions"]),
        min_distance_ratio=None if min_distance is None else min_distance / (2.0 * swap.body_radius),
        deadlocked=None if cut else _deadlocked(run, arrival, swap), peak_rss_mb=peak_rss_mb(),
        extra={**extra, "wall_per_step_raw": wall / steps if steps else math.nan})


# --------------------------------------------------------------------------- running

def run_one(method: str, n: int, args: argparse.Namespace) -> Result:
    swap = circle_swap(n)
    budget = args.wall_budget
    progress = stderr_progress
    if method == "orca":
        return simulate_orca(swap, OrcaSettings(), wall_budget=budget, progress=progress)
    if method == "cbf":
        return simulate_cbf(swap, CbfSettings(solver=args.cbf_solver), wall_budget=budget, progress=progress)
    workdir = None
    if args.keep_h5:
        workdir = Path(args.keep_h5)
        workdir.mkdir(parents=True, exist_ok=True)
    return simulate_gplc(swap, backend=args.gplc_backend, wall_budget=budget, keep=workdir is not None,
                         workdir=workdir)


def best_run(method: str, n: int, args: argparse.Namespace) -> Result:
    """The run of `args.repeat` with the least core (else whole-step) time per step: the least
    disturbed by other work on a shared machine, as bench_core.best_of. Every repeat is the
    same deterministic simulation, so only the timing differs."""
    best = None
    for repeat in range(args.repeat):
        stderr_progress(f"[{method} N={n}] starting" + (f", repeat {repeat + 1}/{args.repeat}" if args.repeat > 1 else ""))
        result = run_one(method, n, args)
        stderr_progress(result.summary())
        if best is None or _timing(result) < _timing(best):
            best = result
    best.extra["repeats"] = args.repeat
    return best


def _timing(result: Result) -> float:
    return result.core_per_step or result.wall_per_step


def load_results(path: Path) -> dict[str, dict]:
    """Earlier results keyed "method/N" (empty when the file is absent)."""
    if not path.exists():
        return {}
    return {f"{r['method']}/{r['n']}": r for r in json.loads(path.read_text())["results"]}


def save_results(results: dict[str, dict], path: Path) -> None:
    ordered = sorted(results.values(), key=lambda r: (METHODS.index(r["method"]), r["n"]))
    path.write_text(json.dumps({"benchmark": "circle_swap", "results": ordered}, indent=1, default=_json))


def _json(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON: {type(value)}")


# --------------------------------------------------------------------------- table and plot

def _ms(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{1e3 * value:.3g}"


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def table_rows(results: list[dict]) -> list[str]:
    head = ("| method | N | ms / step | peak ms / step | core ms / step | steps run / planned | arrived | "
            "makespan [s] | body collisions | min d / 2r | deadlocked | note |")
    lines = [head, "|" + "---|" * 12]
    for r in results:
        note = "" if r["completed"] else f"cut: {r['stop_reason']}"
        if r["method"] == "cbf":
            note = (f"{r['settings']['solver_used']}, QP failures {r['extra'].get('qp_failures', 0)}, "
                    f"inaccurate {r['extra'].get('qp_inaccurate', 0)}; " + note)
        if r["method"] == "gplc":
            note = (f"{r['settings']['backend']}, build {r['extra']['build_s']:.1f} s, setup "
                    f"{r['extra']['setup_s']:.2f} s, output every {r['extra']['output_every_steps']} step(s); " + note)
        makespan = "-" if r["makespan"] is None else f"{r['makespan']:.2f}"
        lines.append(f"| {r['method']} | {r['n']} | {_ms(r['wall_per_step'])} | {_ms(r.get('wall_per_step_peak'))} | "
                     f"{_ms(r['core_per_step'])} | "
                     f"{r['steps']} / {r['steps_planned']} | {r['arrived']} / {r['n']} | {makespan} | "
                     f"{r['collisions']} | {_ratio(r['min_distance_ratio'])} | "
                     f"{_deadlock_cell(r)} | {note.strip('; ')} |")
    return lines


def _deadlock_cell(r: dict) -> str:
    """The deadlock count; for a cut run, the robots stalled at its last step, marked as such."""
    if r["deadlocked"] is not None:
        return str(r["deadlocked"])
    stalled = r.get("extra", {}).get("stalled_at_end")
    return "-" if stalled is None else f"({stalled} stalled at the cut)"


def _per_step(results: list[dict], method: str, completed_only: bool = False) -> dict[int, float]:
    """Time per step of the stepping alone: the core time where measured (ORCA's doStep, CBF-QP's
    solve call, GPLC's fmi2DoStep), else the wall's. `completed_only` leaves out runs cut by
    their wall budget: their mean covers another mix of free and crowded steps, so a slope
    through them would compare different things (the slopes use completed runs only)."""
    return {r["n"]: r["core_per_step"] or r["wall_per_step"] for r in results
            if r["method"] == method and (r["completed"] or not completed_only)}


def _cut(results: list[dict], method: str, n: int) -> str:
    row = next((r for r in results if r["method"] == method and r["n"] == n), None)
    return "" if row is None or row["completed"] else f"; the {method} run was cut at {row['steps']} steps"


def _slope_text(points: dict[int, float]) -> str:
    slope = fitted_slope(list(points.items()))
    if slope is None:
        return "none (fewer than two completed runs with N >= 256)"
    return f"{slope:.3g} over N = {', '.join(str(n) for n in sorted(points) if n >= SLOPE_FROM)}"


def target_lines(results: list[dict]) -> list[str]:
    """The issue's targets, each with the measured number that decides it (or 'not measured')."""
    orca, cbf, gplc = (_per_step(results, m) for m in ("orca", "cbf", "gplc"))
    lines = []
    if 1024 in gplc and 1024 in orca:
        ratio = gplc[1024] / orca[1024]
        lines.append(f"- GPLC time per step at N=1024 <= ORCA's: GPLC / ORCA = {ratio:.3g} "
                     f"({'met' if ratio <= TARGETS['orca_ratio_1024'] else 'not met'}"
                     f"{_cut(results, 'gplc', 1024)}{_cut(results, 'orca', 1024)})")
    else:
        lines.append("- GPLC time per step at N=1024 <= ORCA's: not measured")
    if 64 in gplc and 64 in cbf:
        speedup = cbf[64] / gplc[64]
        lines.append(f"- GPLC >= 20x faster than CBF-QP at N=64: CBF-QP / GPLC = {speedup:.3g} "
                     f"({'met' if speedup >= TARGETS['cbf_speedup_64'] else 'not met'}"
                     f"{_cut(results, 'gplc', 64)}{_cut(results, 'cbf', 64)})")
    else:
        lines.append("- GPLC >= 20x faster than CBF-QP at N=64: not measured")
    completed = _per_step(results, "gplc", completed_only=True)
    slope = fitted_slope(list(completed.items()))
    lines.append(f"- GPLC slope <= 1.1 from N=256 to 10000: " + (
        "not measured (fewer than two completed runs with N >= 256)" if slope is None else
        f"{_slope_text(completed)} ({'met' if slope <= TARGETS['gplc_slope'] else 'not met'})"))
    for method in METHODS:
        row = next((r for r in results if r["method"] == method and r["n"] == 16), None)
        if row is not None:
            lines.append(f"- N=16, {method}: {row['arrived']} / 16 arrived, {row['deadlocked']} deadlocked")
    return lines


def write_markdown(results: list[dict], path: Path) -> None:
    text = ["# Circle swap: GPLC, ORCA, CBF-QP", "",
            "Written by `experiments/bench/circle_swap.py` (task, settings and measures: its docstring and "
            "`baselines.py`'s). ms / step: mean wall time per simulated step (dt = 0.05 s) of the stepping "
            "alone; peak: the largest mean over 1/40 of the run (the crowded phase); core: ORCA's doStep / "
            "the QP solve call / the GPLC FMU's fmi2DoStep alone (GPLC's ms / step also records every "
            "output sample through fmpy into HDF5). The targets compare core times (for CBF-QP that "
            "leaves out its NumPy assembly and pair search, in its favour). A run marked *cut* stopped "
            "at its wall budget: its time per step "
            "covers only the steps run, which may miss the crowded middle of the swap (see peak).",
            "", *table_rows(results), "",
            "Slopes of the core time per step (least squares in log-log, completed runs with N >= 256):",
            *(f"- {m}: {_slope_text(_per_step(results, m, completed_only=True))}" for m in METHODS), "",
            "Targets:", *target_lines(results), ""]
    path.write_text("\n".join(text))


def write_plot(results: list[dict], path: Path) -> None:
    """Solid: core time per step (what the targets compare), dashed: the whole step; slopes of both."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    for method, marker in zip(METHODS, "osD"):
        rows = sorted((r for r in results if r["method"] == method), key=lambda r: r["n"])
        if not rows:
            continue
        name = {"orca": "ORCA", "cbf": "CBF-QP", "gplc": "GPLC"}[method]
        color = None
        for key, style, what in (("core_per_step", "-", "core"), ("wall_per_step", "--", "whole step")):
            points = [(r["n"], r[key], r["completed"]) for r in rows if r.get(key)]
            if not points:
                continue
            slope = fitted_slope([(n, t) for n, t, done in points if done])  # cut runs: not in the fit
            label = f"{name} {what}" + ("" if slope is None else f" (slope {slope:.2f}, N >= {SLOPE_FROM})")
            line, = ax.loglog([n for n, _, _ in points], [1e3 * t for _, t, _ in points], linestyle=style,
                              marker=marker, color=color, label=label, alpha=1.0 if style == "-" else 0.6)
            color = line.get_color()
            cut = [(n, 1e3 * t) for n, t, done in points if not done]
            if cut:
                ax.loglog(*zip(*cut), linestyle="none", marker=marker, color=color, markerfacecolor="white",
                          markeredgecolor=color)
    ax.set_xlabel("N robots")
    ax.set_ylabel("wall time per simulated step [ms]")
    ax.set_title("Antipodal circle swap, dt = 0.05 s (open marker: run cut by its wall budget, "
                 "not in the slope)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


# --------------------------------------------------------------------------- command line

def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=list(DEFAULT_N), help="robot counts")
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder of the JSON, table and plot")
    ap.add_argument("--gplc-backend", default="fmu-cs", choices=("fmu-cs", "fmu-me", "python"))
    ap.add_argument("--cbf-solver", default="auto", choices=("auto", "daqp", "osqp"),
                    help="auto: daqp (dense) while 2N <= 512, OSQP (sparse) above")
    ap.add_argument("--wall-budget", type=float, default=None,
                    help="wall seconds per run; a longer run is cut and reported as such")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs per method and N; the least disturbed (fastest core time) is kept")
    ap.add_argument("--fresh", action="store_true", help="discard the JSON's earlier results")
    ap.add_argument("--keep-h5", metavar="DIR", help="keep GPLC's scenario and result files in DIR")
    ap.add_argument("--fresh-fmu-cache", action="store_true",
                    help="build GPLC's FMUs in a new empty cache (XDG_CACHE_HOME), so build_s is a first-use build")
    ap.add_argument("--report-only", action="store_true", help="only rewrite the table and plot from the JSON")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.fresh_fmu_cache:
        os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="circle_swap_cache_")
    args.out.mkdir(parents=True, exist_ok=True)
    store = args.out / "circle_swap.json"
    results = {} if args.fresh else load_results(store)
    if not args.report_only:
        for n in args.n:
            for method in args.methods:
                result = best_run(method, n, args)
                results[f"{method}/{n}"] = result.as_dict()
                save_results(results, store)  # after every run: a long sweep keeps what it measured
    ordered = json.loads(store.read_text())["results"] if store.exists() else []
    write_markdown(ordered, args.out / "circle_swap.md")
    write_plot(ordered, args.out / "circle_swap.png")
    print((args.out / "circle_swap.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
