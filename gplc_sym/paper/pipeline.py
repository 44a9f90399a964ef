"""Running a reproduction: the runs, the sweep, the drawings, then the report and README phrases.

The backend is one argument; everything downstream of the run files is backend-agnostic, and
every number written is computed from the files just written (read back with
`results.read_run`), so nothing written can drift from the data.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from ..results import Run, read_run
from ..run import run_scenario
from ..scenario import load_scenario
from ..sweep import (FULL_GRID, QUICK_GRID, SweepResult, available_workers, head_on_geometry,
                     min_distance_function, parallel_map, run_sweep)
from .layout import (BACKENDS, DEFAULT_BACKEND, F1, KINDS, PAPER_FORMULATIONS, SCENARIO, UNDER, ZETAS, Case, Layout,
                     paper_cases, refuse_overwrite)
from .measures import Evidence, Summary, min_approach
from .readme import phrases, readme_numbers_text
from .report import report_text

GIF_FRAMES, QUICK_GIF_FRAMES, GIF_FPS = 25, 8, 6
"""25 frames of a 4 s run at 6 fps: about real time, and about 2 s of drawing per GIF."""
EVENT_BACKEND = "fmu-me"
"""The backend that locates the switch-on of the control by its event indicator, for the residual check."""


@dataclass
class Stopwatch:
    """Wall time per phase, for the report and the final line."""

    phases: dict[str, float] = field(default_factory=dict)

    def __call__(self, phase: str) -> "_Phase":
        return _Phase(self, phase)

    def total(self) -> float:
        return sum(self.phases.values())


@dataclass
class _Phase:
    watch: Stopwatch
    name: str
    start: float = 0.0

    def __enter__(self) -> None:
        self.start = time.perf_counter()

    def __exit__(self, *exc) -> None:
        self.watch.phases[self.name] = time.perf_counter() - self.start


def _case_scenario(case: Case, scenario_path: Path):
    return load_scenario(scenario_path, case.formulation, [f"zeta={case.zeta!r}", f"omega={case.omega!r}"])


def _run_case(task: tuple[Case, Path, Path, str]) -> Path:
    case, scenario_path, out, backend = task
    return run_scenario(_case_scenario(case, scenario_path), out, backend, force=True)  # refuse_overwrite decided


def run_cases(layout: Layout, scenario_path: Path, backend: str, workers: int) -> dict[Case, Run]:
    """Every case into its file, a summary line per case as it finishes."""
    tasks = [(case, scenario_path, layout.run(case), backend) for case in layout.cases]
    runs = {}
    for case, path in zip(layout.cases, parallel_map(_run_case, tasks, workers, "runs")):
        runs[case] = read_run(path)
        tqdm.write(Summary.of(runs[case]).line(case), file=sys.stdout)
    return runs


def event_located_minimum(layout: Layout, scenario_path: Path, backend: str) -> float | None:
    """F1's minimum at omega_min (zeta 0.5) with the switch located by the solver (fmu-me).

    The fixed-step runs overshoot the predicted minimum slightly because the control switches
    on inside an RK4 step; this run tells whether that is the whole residual. Written to a
    temporary file, so the reproduction's files stay the ones `Layout` lists. Made only with an
    FMU backend (the python backend promises no C compiler): None otherwise.
    """
    if backend == "python":
        return None
    with tempfile.TemporaryDirectory() as folder:
        path = run_scenario(_case_scenario(layout.case("omega_min", F1, UNDER), scenario_path),
                            Path(folder) / "event.h5", EVENT_BACKEND)
        return min_approach(read_run(path))


@dataclass(frozen=True)
class Drawing:
    """One figure or animation to make: a `plots` function and its arguments (picklable)."""

    function: Callable
    args: tuple

    def __call__(self) -> object:
        return self.function(*self.args)


def _draw(drawing: Drawing) -> object:
    return drawing()


def figure_drawings(layout: Layout, runs: dict[Case, Run], sweep: SweepResult, target: float) -> list[Drawing]:
    """Equivalents of Figures 1-6 of the paper, and the two maps of the sweep."""
    from ..plots import comparison_figure, distance_figure, sweep_figures  # matplotlib only when drawing
    drawings = []
    for zeta, regime in zip(ZETAS, ("underdamped", "overdamped")):
        headon = [runs[c] for c in layout.cases if c.kind == "headon" and c.zeta == zeta]
        omega = headon[0].parameters["omega"]
        drawings.append(Drawing(comparison_figure, (headon, f"Head-on collision of two robots, three constraint "
                                f"formulations, {regime} ζ = {zeta:g}, ω = {omega:g} rad/s", layout.comparison(zeta))))
        for family, names in (("norm", PAPER_FORMULATIONS[:1]), ("component", PAPER_FORMULATIONS[1:])):
            panels = []
            for letter, kind, (name, target_text) in zip("ab", KINDS[1:], (("ω_crit", "0"), ("ω_min", f"{target:g} m"))):
                chosen = [runs[c] for c in layout.cases if c.kind == kind and c.zeta == zeta and c.formulation in names]
                omega = chosen[0].parameters["omega"]
                panels.append((f"({letter}) {name} = {omega:.4g} rad/s: minimum distance {target_text} predicted", chosen))
            drawings.append(Drawing(distance_figure, (panels, f"{family.capitalize()}-based formulations at the "
                                    f"analytic frequencies, {regime} ζ = {zeta:g}", layout.distances(zeta, family), target)))
    return drawings + [Drawing(sweep_figures, (sweep, *layout.sweep_maps))]


def animation_drawings(layout: Layout, runs: dict[Case, Run], frames: int) -> list[Drawing]:
    """GIFs of the underdamped head-on runs, one per formulation."""
    from ..plots import NAMES, animate_run
    return [Drawing(animate_run, (runs[c], f"{NAMES[c.formulation]}, ζ = {c.zeta:g}, ω = {c.omega:g} rad/s",
                                  layout.animation(c.formulation), frames, GIF_FPS))
            for c in layout.cases if c.kind == "headon" and c.zeta == ZETAS[0]]


def check_inputs(backend: str, scenario_path: Path) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
    if not Path(scenario_path).is_file():
        raise FileNotFoundError(f"{scenario_path}: the paper's scenario is missing; `gplc paper` runs from a "
                                f"checkout of the repository installed with `pip install -e .`")


def reproduce(out: Path, quick: bool = False, backend: str = DEFAULT_BACKEND, force: bool = False,
              scenario_path: Path = SCENARIO, workers: int | None = None) -> Path:
    """Run, plot, animate, sweep and report Section 4 into `out`; return the report's path."""
    check_inputs(backend, scenario_path)
    layout = Layout(Path(out), tuple(paper_cases(scenario_path)))
    refuse_overwrite(layout, force)
    workers = available_workers() if workers is None else workers
    speed, buffer = head_on_geometry(scenario_path)
    clock = Stopwatch()
    with clock("runs"):
        runs = run_cases(layout, scenario_path, backend, workers)
    with clock("sweep"):
        sweep = run_sweep(min_distance_function(scenario_path, backend), backend, speed, buffer,
                          *(QUICK_GRID if quick else FULL_GRID), workers=workers)
        layout.sweep_data.parent.mkdir(parents=True, exist_ok=True)
        sweep.save(layout.sweep_data)
    with clock("event-located run"):
        event_minimum = event_located_minimum(layout, scenario_path, backend)
    with clock("figures"):
        list(parallel_map(_draw, figure_drawings(layout, runs, sweep, buffer), workers, "figures", "file"))
    with clock("animations"):
        frames = QUICK_GIF_FRAMES if quick else GIF_FRAMES
        list(parallel_map(_draw, animation_drawings(layout, runs, frames), workers, "animations", "file"))
    evidence, saved = Evidence(layout, runs, speed, buffer), SweepResult.load(layout.sweep_data)
    layout.report.write_text(report_text(evidence, saved, clock.phases, backend, quick, event_minimum))
    layout.readme_numbers.write_text(readme_numbers_text(phrases(evidence, saved, event_minimum, backend), backend, quick))
    print(f"{layout.report}: {len(layout.all())} files, {clock.total():.1f} s "
          f"({', '.join(f'{k} {v:.1f} s' for k, v in clock.phases.items())})")
    return layout.report
