"""`gplc paper`: Section 4 of the paper end to end, from scenario to report.

Runs every case of Section 4 into one HDF5 file each, draws the equivalents of Figures 1-6,
animates the head-on runs, maps the analytic prediction against simulation, and writes
`report.md`. Every number in the report is computed from the files just written (read back
with `results.read_run`), so the report cannot drift from the data. The backend is one
argument; everything downstream of the run files is backend-agnostic.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .analysis import Selection, select
from .results import Run, read_run
from .run import run_scenario
from .formulations import NAMES as FORMULATIONS
from .scenario import load_scenario
from .sweep import (AGREEMENT_BOUND, EDGE_MARGIN, FULL_GRID, QUICK_GRID, SweepResult, approach_distance,
                    available_workers, first_minimum, head_on_geometry, min_distance_function, parallel_map,
                    run_sweep)

DEFAULT_BACKEND = "fmu-cs"
"""The backend of `gplc paper` when none is given: the product's path, generated C in FMUs."""
BACKENDS = ("python", "fmu-cs")
SCENARIO = Path(__file__).resolve().parents[1] / "experiments" / "paper" / "headon.toml"
PAPER_FORMULATIONS = FORMULATIONS[:3]
ZETAS = (0.5, 1.1)
KINDS = ("headon", "omega_crit", "omega_min")
PAPER_OMEGAS = {  # the paper's (omega_crit, omega_min) [rad/s], Section 4.1 and 4.2
    ("norm-centralized", 0.5): (1.821, 2.428),
    ("component-centralized", 0.5): (0.911, 1.821),
    ("norm-centralized", 1.1): (1.149, 1.533),
    ("component-centralized", 1.1): (0.575, 1.149),
}
"""The paper gives one pair for "Formulations 2 and 3"; formulation 3 looks up 2's."""
GIF_FRAMES, QUICK_GIF_FRAMES, GIF_FPS = 25, 8, 6
"""25 frames of a 4 s run at 6 fps: about real time, and about 2 s of drawing per GIF."""


class OutputExistsError(FileExistsError):
    """`gplc paper` would overwrite files of an earlier reproduction."""


@dataclass(frozen=True)
class Case:
    """One run of Section 4: the head-on case at omega = 2, or an analytic omega."""

    kind: str
    formulation: str
    zeta: float
    omega: float

    @property
    def file(self) -> str:
        return f"runs/{self.kind}_zeta{self.zeta:g}_{self.formulation}.h5"

    @property
    def label(self) -> str:
        number = FORMULATIONS.index(self.formulation) + 1
        return f"{self.kind:<10} F{number} {self.formulation:<24} ζ={self.zeta:<4g} ω={self.omega:.4f}"


def paper_cases(scenario_path: Path) -> list[Case]:
    """The head-on case at the scenario's omega and the analytic omegas, per formulation and zeta."""
    speed, buffer = head_on_geometry(scenario_path)
    omega = load_scenario(scenario_path).omega
    cases = []
    for zeta in ZETAS:
        for formulation in PAPER_FORMULATIONS:
            selection = select(formulation, zeta, speed, buffer)
            cases += [Case("headon", formulation, zeta, omega),
                      Case("omega_crit", formulation, zeta, selection.omega_crit),
                      Case("omega_min", formulation, zeta, selection.omega_min)]
    return cases


@dataclass(frozen=True)
class Layout:
    """Every file a reproduction writes, known before anything is written."""

    out: Path
    cases: tuple[Case, ...]

    def run(self, case: Case) -> Path:
        return self.out / case.file

    def comparison(self, zeta: float) -> Path:
        return self.out / "figures" / f"fig{1 if zeta == ZETAS[0] else 4}_zeta{zeta:g}_formulations.png"

    def distances(self, zeta: float, family: str) -> Path:
        number = (2 if family == "norm" else 3) + (0 if zeta == ZETAS[0] else 3)
        return self.out / "figures" / f"fig{number}_zeta{zeta:g}_{family}_analytic_omegas.png"

    def animation(self, formulation: str) -> Path:
        return self.out / "animations" / f"headon_zeta{ZETAS[0]:g}_{formulation}.gif"

    @property
    def sweep_data(self) -> Path:
        return self.out / "sweep" / "min_distance.npz"

    @property
    def sweep_maps(self) -> tuple[Path, Path]:
        return self.out / "sweep" / "min_distance_map.png", self.out / "sweep" / "error_map.png"

    @property
    def report(self) -> Path:
        return self.out / "report.md"

    def figures(self) -> list[Path]:
        return [p for z in ZETAS for p in (self.comparison(z), self.distances(z, "norm"),
                                           self.distances(z, "component"))]

    def all(self) -> list[Path]:
        return ([self.run(c) for c in self.cases] + self.figures()
                + [self.animation(f) for f in PAPER_FORMULATIONS]
                + [self.sweep_data, *self.sweep_maps, self.report])


def refuse_overwrite(layout: Layout, force: bool) -> None:
    """Stop before writing anything if an earlier reproduction is there (unless force)."""
    existing = [path for path in layout.all() if path.exists()]
    if existing and not force:
        more = f" and {len(existing) - 1} more file(s)" if len(existing) > 1 else ""
        raise OutputExistsError(f"{existing[0]}{more}: exists; pass --force to overwrite")


# -- measures on one run ---------------------------------------------------------------------

def onset_time(run: Run) -> float:
    """Time of the first sample with an active row: the onset of avoidance."""
    active = run.active_count > 0
    return float(run.time[np.argmax(active)]) if active.any() else math.nan


def separation_time(run: Run) -> float | None:
    """First sample after the onset with no active row: the buffers have separated."""
    active = run.active_count > 0
    start = int(np.argmax(active))
    free = np.flatnonzero(~active[start:])
    return float(run.time[start + free[0]]) if active.any() and free.size else None


def pair_distance(run: Run) -> np.ndarray:
    """Centroid distance |Δp| of robots 1 and 2 over time."""
    return np.linalg.norm(run.position[:, 0] - run.position[:, 1], axis=1)


def min_approach(run: Run) -> float:
    """Minimum of the distance the formulation's analysis is about (centroid or x distance)."""
    return float(approach_distance(run.position, run.attrs["formulation"]).min())


def min_x_distance(run: Run) -> float:
    return float(np.abs(run.position[:, 0, 0] - run.position[:, 1, 0]).min())


def _x_minimum_time(run: Run) -> float:
    return float(run.time[np.argmin(np.abs(run.position[:, 0, 0] - run.position[:, 1, 0]))])


def peak_force(run: Run) -> float:
    """Largest control force magnitude of any robot at any sample."""
    return float(np.linalg.norm(run.control_force, axis=2).max())


def final_speed(run: Run) -> float:
    """Speed of robot 1 at the end of the run."""
    return float(np.linalg.norm(run.velocity[-1, 0]))


@dataclass(frozen=True)
class Summary:
    """The measures the run table and the per-case line show, all computed from the file."""

    onset: float
    min_centroid: float
    min_x: float
    min_approach: float
    final_energy: float
    separation: float | None
    final_distance: float
    peak_force: float

    @staticmethod
    def of(run: Run) -> "Summary":
        return Summary(onset_time(run), float(pair_distance(run).min()), min_x_distance(run), min_approach(run),
                       float(run.energy[-1]), separation_time(run), float(pair_distance(run)[-1]), peak_force(run))

    def line(self, case: Case) -> str:
        metric = "|Δp|" if case.formulation.startswith("norm") else "|Δx|"
        return (f"{case.label}  min {metric} {self.min_approach:8.4f} m  onset {self.onset:.3f} s  "
                f"final energy {self.final_energy:10.2f} J")


# -- running ---------------------------------------------------------------------------------

def _run_case(task: tuple[Case, Path, Path, str]) -> Path:
    case, scenario_path, out, backend = task
    scenario = load_scenario(scenario_path, case.formulation, [f"zeta={case.zeta!r}", f"omega={case.omega!r}"])
    return run_scenario(scenario, out, backend, force=True)  # refuse_overwrite has decided already


def run_cases(layout: Layout, scenario_path: Path, backend: str, workers: int) -> dict[Case, Run]:
    """Every case into its file, a summary line per case as it finishes."""
    tasks = [(case, scenario_path, layout.run(case), backend) for case in layout.cases]
    runs = {}
    for case, path in zip(layout.cases, parallel_map(_run_case, tasks, workers, "runs")):
        runs[case] = read_run(path)
        tqdm.write(Summary.of(runs[case]).line(case), file=sys.stdout)
    return runs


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
    from .plots import comparison_figure, distance_figure, sweep_figures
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
    from .plots import NAMES, animate_run
    return [Drawing(animate_run, (runs[c], f"{NAMES[c.formulation]}, ζ = {c.zeta:g}, ω = {c.omega:g} rad/s",
                                  layout.animation(c.formulation), frames, GIF_FPS))
            for c in layout.cases if c.kind == "headon" and c.zeta == ZETAS[0]]


def reproduce(out: Path, quick: bool = False, backend: str = DEFAULT_BACKEND, force: bool = False,
              scenario_path: Path = SCENARIO, workers: int | None = None) -> Path:
    """Run, plot, animate, sweep and report Section 4 into `out`; return the report's path."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
    if not Path(scenario_path).is_file():
        raise FileNotFoundError(f"{scenario_path}: the paper's scenario is missing; `gplc paper` runs from a "
                                f"checkout of the repository installed with `pip install -e .`")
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
    with clock("figures"):
        list(parallel_map(_draw, figure_drawings(layout, runs, sweep, buffer), workers, "figures", "file"))
    with clock("animations"):
        frames = QUICK_GIF_FRAMES if quick else GIF_FRAMES
        list(parallel_map(_draw, animation_drawings(layout, runs, frames), workers, "animations", "file"))
    evidence = Evidence(layout, runs, speed, buffer)
    layout.report.write_text(report_text(evidence, SweepResult.load(layout.sweep_data), clock, backend, quick))
    print(f"{layout.report}: {len(layout.all())} files, {clock.total():.1f} s "
          f"({', '.join(f'{k} {v:.1f} s' for k, v in clock.phases.items())})")
    return layout.report


@dataclass
class Stopwatch:
    """Wall time per phase, for the report and the final line."""

    phases: dict[str, float] = field(default_factory=dict)

    def __call__(self, phase: str):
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


# -- the report ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Evidence:
    """The runs read back from their files, addressed by case."""

    layout: Layout
    runs: dict[Case, Run]
    speed: float
    buffer: float

    def run(self, kind: str, formulation: str, zeta: float) -> Run:
        return next(self.runs[c] for c in self.layout.cases
                    if (c.kind, c.formulation, c.zeta) == (kind, formulation, zeta))

    def case_runs(self, kinds: Sequence[str] = KINDS, formulations: Sequence[str] = PAPER_FORMULATIONS,
                  zetas: Sequence[float] = ZETAS) -> list[tuple[Case, Run]]:
        return [(c, r) for c, r in self.runs.items()
                if c.kind in kinds and c.formulation in formulations and c.zeta in zetas]

    def selection(self, formulation: str, zeta: float) -> Selection:
        return select(formulation, zeta, self.speed, self.buffer)

    @property
    def step(self) -> float:
        return float(next(iter(self.runs.values())).parameters["step"])


@dataclass(frozen=True)
class Claim:
    statement: str
    outcome: str  # "reproduced", "not reproduced" or "differs"
    evidence: str


def _verdict(holds: bool) -> str:
    return "reproduced" if holds else "not reproduced"


def _short(formulation: str) -> str:
    return f"F{FORMULATIONS.index(formulation) + 1}"


def _per_formulation(values: dict[str, float], unit: str, digits: int = 3) -> str:
    return ", ".join(f"{_short(f)} {v:.{digits}f}{unit}" for f, v in values.items())


def _ranked_first(values: dict[str, float], best: str, largest: bool, tie: float) -> tuple[bool, str]:
    """Whether `best` is first (ties allowed) and which formulations tie with it."""
    sign = 1 if largest else -1
    top = max(sign * v for v in values.values())
    ties = [_short(f) for f, v in values.items() if f != best and abs(v - values[best]) <= tie]
    return sign * values[best] >= top - tie, (f" (tied with {', '.join(ties)})" if ties else "")


F1, F2, F3 = PAPER_FORMULATIONS
UNDER, OVER = ZETAS


def claim_onset(e: Evidence) -> Claim:
    onsets = [onset_time(r) for _, r in e.case_runs()]
    holds = all(abs(t - 0.4) <= e.step / 2 for t in onsets)
    return Claim("Avoidance starts at t = 0.4 s (Fig. 1c-d)", _verdict(holds),
                 f"first sample with an active row: {min(onsets):.3f}-{max(onsets):.3f} s over all {len(onsets)} runs")


def claim_deadlock(e: Evidence) -> Claim:
    runs = [r for _, r in e.case_runs(formulations=[F1])]
    y = max(float(np.abs(r.position[..., 1]).max()) for r in runs)
    vy = max(float(np.abs(r.velocity[..., 1]).max()) for r in runs)
    return Claim("F1 cannot resolve the deadlock: the robots never leave the x axis (Fig. 1a, 1f, 1h)",
                 _verdict(y <= 1e-9), f"max |y| = {y:.1e} m, max |v_y| = {vy:.1e} m/s over the {len(runs)} F1 runs")


def claim_turn_right(e: Evidence) -> Claim:
    finals = {(c.formulation, c.zeta): r.position[-1, :, 1] for c, r in e.case_runs(["headon"], [F2, F3])}
    holds = all(y[0] < 0 < y[1] for y in finals.values())
    shown = "; ".join(f"{_short(f)} ζ={z:g}: {y[0]:.2f} / {y[1]:.2f} m" for (f, z), y in finals.items())
    return Claim("F2 and F3 resolve it by both robots turning right: robot 1 (from x = -10) ends at y < 0 "
                 "(Fig. 1a, 4a)", _verdict(holds), f"final y of robot 1 / robot 2: {shown}")


def claim_departure_distance(e: Evidence) -> Claim:
    final = {f: float(pair_distance(e.run("headon", f, UNDER))[-1]) for f in PAPER_FORMULATIONS}
    holds, ties = _ranked_first(final, F2, largest=True, tie=1e-9)
    return Claim("ζ = 0.5: F2 achieves the largest departure distance in the same time frame (Fig. 1a)",
                 _verdict(holds), f"centroid distance at t = 4 s: {_per_formulation(final, ' m')}{ties}")


def claim_final_speed(e: Evidence) -> Claim:
    speed = {f: final_speed(e.run("headon", f, UNDER)) for f in PAPER_FORMULATIONS}
    holds, ties = _ranked_first(speed, F2, largest=True, tie=1e-9)
    return Claim("ζ = 0.5: F2 leaves with the largest constant speed (Fig. 1g)", _verdict(holds),
                 f"speed of robot 1 at t = 4 s: {_per_formulation(speed, ' m/s')}{ties}")


def _velocity_change_after_separation(run: Run) -> float:
    """How much the velocities change once no row is active (nan if the buffers never separate)."""
    start = separation_time(run)
    if start is None:
        return math.nan
    after = run.velocity[run.time >= start]
    return float(np.abs(after - after[0]).max())


def claim_constant_velocity(e: Evidence) -> Claim:
    change = {f: _velocity_change_after_separation(e.run("headon", f, UNDER)) for f in PAPER_FORMULATIONS}
    return Claim("ζ = 0.5: after the buffers separate the robots move at constant velocity (Fig. 1g-h)",
                 _verdict(all(v <= 1e-9 for v in change.values())),
                 f"max velocity change after separation: {_per_formulation(change, ' m/s', 1)}")


def claim_faster_avoidance(e: Evidence) -> Claim:
    t = {f: separation_time(e.run("headon", f, UNDER)) for f in PAPER_FORMULATIONS}
    if any(v is None for v in t.values()):
        return Claim("ζ = 0.5: F2 and F3 complete avoidance more than 0.6 s before F1", "not reproduced",
                     f"buffers do not separate in every run: {t}")
    gains = {f: t[F1] - t[f] for f in (F2, F3)}
    return Claim("ζ = 0.5: F2 and F3 complete avoidance more than 0.6 s before F1", _verdict(min(gains.values()) > 0.6),
                 f"measure: time the buffers separate (no active row): {_per_formulation(t, ' s')}; "
                 f"lead over F1: {_per_formulation(gains, ' s')}")


def _largest_difference(e: Evidence, series: Callable[[Run], np.ndarray], zetas=ZETAS, kinds=KINDS) -> float:
    return max(float(np.abs(series(e.run(k, F3, z)) - series(e.run(k, F2, z))).max()) for k in kinds for z in zetas)


def claim_f3_twice_force(e: Evidence) -> Claim:
    ratio = {z: peak_force(e.run("headon", F3, z)) / peak_force(e.run("headon", F2, z)) for z in ZETAS}
    difference = _largest_difference(e, lambda r: r.control_force, kinds=["headon"])
    identical = difference <= 1e-9 * max(peak_force(e.run("headon", F2, z)) for z in ZETAS)
    outcome = "differs" if identical else _verdict(all(1.5 <= v <= 2.5 for v in ratio.values()))
    return Claim("F3 has about twice the peak control force of F2, at the same peak time (Fig. 1c, 4c)", outcome,
                 f"peak |f_c| F3 / F2: {', '.join(f'ζ={z:g}: {v:.6f}' for z, v in ratio.items())}; "
                 f"max |f_c(F3) - f_c(F2)| = {difference:.1e} N. In the symmetric case the partitioned rows "
                 "give each robot the acceleration F2 gives it (pdd_i = b_hat/2), so the doubled A is "
                 "compensated exactly (SPEC 2)")


def claim_f3_larger_distance(e: Evidence) -> Claim:
    difference = _largest_difference(e, lambda r: r.position)
    return Claim("F3 attains larger pairwise distances than F2 (Fig. 1e-f, Fig. 3)",
                 "differs" if difference <= 1e-9 else _verdict(False),
                 f"max |p(F3) - p(F2)| = {difference:.1e} m over the head-on, ω_crit and ω_min runs at both ζ: "
                 "the trajectories are identical")


def claim_f3_faster_response(e: Evidence) -> Claim:
    t = {f: separation_time(e.run("headon", f, UNDER)) for f in (F2, F3)}
    if None in t.values():
        outcome = "not reproduced"
    else:
        outcome = "differs" if t[F2] == t[F3] else _verdict(t[F3] < t[F2])
    shown = ", ".join(f"{_short(f)} {'never' if v is None else f'{v:.3f} s'}" for f, v in t.items())
    return Claim("ζ = 0.5: F3 responds slightly faster than F2 (Fig. 1)", outcome,
                 f"time the buffers separate: {shown}")


def claim_f1_smallest_distance(e: Evidence) -> Claim:
    closest = {f: float(pair_distance(e.run("headon", f, UNDER)).min()) for f in PAPER_FORMULATIONS}
    holds, ties = _ranked_first(closest, F1, largest=False, tie=1e-9)
    return Claim("ζ = 0.5: F1 comes closest (smallest relative distance, Fig. 1e-f)", _verdict(holds),
                 f"minimum centroid distance: {_per_formulation(closest, ' m')}{ties}")


def claim_f2_least_force(e: Evidence) -> Claim:
    force = {f: peak_force(e.run("headon", f, UNDER)) for f in PAPER_FORMULATIONS}
    work = {f: -float(e.run("headon", f, UNDER).energy[-1]) for f in PAPER_FORMULATIONS}
    least_force, force_ties = _ranked_first(force, F2, largest=False, tie=1e-6)
    least_work, work_ties = _ranked_first(work, F2, largest=False, tie=1e-6)
    return Claim("ζ = 0.5: F2 needs the least peak control force and the least work", _verdict(least_force and least_work),
                 f"peak |f_c|: {_per_formulation(force, ' N', 1)}{force_ties}; "
                 f"dissipated -E(4 s): {_per_formulation(work, ' J', 1)}{work_ties}")


def claim_dissipation(e: Evidence) -> Claim:
    pairs = [(c, r) for c, r in e.case_runs(["headon"])]
    energy = max(float(r.energy[-1]) for _, r in pairs)
    faster = max(final_speed(r) - float(np.linalg.norm(r.velocity[0, 0])) for _, r in pairs)
    return Claim("Every formulation dissipates energy; the robots leave slower than they came (Fig. 1b, 4b)",
                 _verdict(energy < 0 and faster < 0),
                 f"largest final energy over the 6 head-on runs {energy:.1f} J; largest final minus initial "
                 f"speed {faster:.2f} m/s")


def claim_energy_oscillates(e: Evidence) -> Claim:
    rise = {f: float(np.max(np.diff(e.run("headon", f, UNDER).energy))) for f in PAPER_FORMULATIONS}
    return Claim("ζ = 0.5: the energy oscillates (rises at times) with the underdamped g (Fig. 1b)",
                 _verdict(all(v > 0 for v in rise.values())),
                 f"largest rise of the energy between two samples: {_per_formulation(rise, ' J', 2)}")


def claim_no_detach(e: Evidence) -> Claim:
    lowest = {}
    for case, run in e.case_runs(["headon"], zetas=[OVER]):
        after = run.time >= onset_time(run)
        lowest[case.formulation] = int(run.active_count[after].min())
    return Claim("ζ = 1.1: the buffers never detach by t = 4 s (Section 4.2)", _verdict(min(lowest.values()) > 0),
                 f"fewest active rows from the onset to t = 4 s: "
                 f"{', '.join(f'{_short(f)} {n}' for f, n in lowest.items())}")


def claim_same_energy(e: Evidence) -> Claim:
    energy = {f: float(e.run("headon", f, OVER).energy[-1]) for f in PAPER_FORMULATIONS}
    spread = (max(energy.values()) - min(energy.values())) / max(abs(v) for v in energy.values())
    return Claim("ζ = 1.1: all formulations dissipate almost the same energy (Fig. 4b)", _verdict(spread <= 0.1),
                 f"E(4 s): {_per_formulation(energy, ' J', 1)}; spread {100 * spread:.1f} % of the largest "
                 "(criterion: within 10 %)")


def claim_overdamped_departure(e: Evidence) -> Claim:
    final = {f: float(pair_distance(e.run("headon", f, OVER))[-1]) for f in PAPER_FORMULATIONS}
    return Claim("ζ = 1.1: F2 and F3 depart farther than F1 (Fig. 4)", _verdict(min(final[F2], final[F3]) > final[F1]),
                 f"centroid distance at t = 4 s: {_per_formulation(final, ' m')}")


def claim_omega_crit(e: Evidence) -> Claim:
    closest = {(c.formulation, c.zeta): min_approach(r) for c, r in e.case_runs(["omega_crit"])}
    shown = "; ".join(f"{_short(f)} ζ={z:g}: {v:.3f} m" for (f, z), v in closest.items())
    return Claim("At ω_crit the distance (F1) or x distance (F2, F3) comes close to 0 (Fig. 2a, 3a, 5a, 6a)",
                 _verdict(max(closest.values()) < 0.5), f"minimum (criterion < 0.5 m): {shown}")


def claim_omega_min(e: Evidence) -> Claim:
    closest = {(c.formulation, c.zeta): min_approach(r) for c, r in e.case_runs(["omega_min"])}
    worst = max(abs(v - e.buffer) for v in closest.values())
    shown = "; ".join(f"{_short(f)} ζ={z:g}: {v:.4f} m" for (f, z), v in closest.items())
    return Claim(f"At ω_min the minimum distance is {e.buffer:g} m (Fig. 2b, 3b, 5b, 6b)", _verdict(worst <= 0.05),
                 f"minimum: {shown} (largest deviation {worst:.4f} m, criterion 0.05 m)")


def claim_coincidence(e: Evidence) -> Claim:
    pairs = {z: (e.selection(F2, z).omega_min, e.selection(F1, z).omega_crit) for z in ZETAS}
    holds = all(math.isclose(a, b, rel_tol=1e-12) for a, b in pairs.values())
    return Claim("ω_min of F2 coincides with ω_crit of F1 (Section 4.2)", _verdict(holds),
                 "; ".join(f"ζ={z:g}: {a:.6f} vs {b:.6f} rad/s" for z, (a, b) in pairs.items()))


def claim_table(e: Evidence) -> Claim:
    gaps = {(f, z, kind): value - paper for (f, z), omegas in PAPER_OMEGAS.items()
            for kind, value, paper in zip(("ω_crit", "ω_min"), (e.selection(f, z).omega_crit,
                                                               e.selection(f, z).omega_min), omegas)}
    (f, z, kind), gap = max(gaps.items(), key=lambda item: abs(item[1]))
    return Claim("The analytic ω_crit and ω_min of eq. 25-26 are the paper's", _verdict(abs(gap) <= 1e-3),
                 f"largest |analytic - paper| = {abs(gap):.1e} rad/s ({_short(f)} ζ={z:g} {kind}; criterion: one "
                 "unit of the paper's third decimal)")


CLAIMS = (claim_onset, claim_deadlock, claim_turn_right, claim_departure_distance, claim_final_speed,
          claim_constant_velocity, claim_faster_avoidance, claim_f3_faster_response, claim_f3_twice_force,
          claim_f3_larger_distance, claim_f1_smallest_distance, claim_f2_least_force, claim_dissipation,
          claim_energy_oscillates, claim_no_detach, claim_same_energy, claim_overdamped_departure,
          claim_table, claim_omega_crit, claim_omega_min, claim_coincidence)


def analytic_table(e: Evidence) -> list[str]:
    rows = ["| formulation | ζ | quantity | paper [rad/s] | analytic [rad/s] | target distance [m] "
            "| simulated minimum [m] | run |", "|---|---|---|---|---|---|---|---|"]
    for zeta in ZETAS:
        for formulation in PAPER_FORMULATIONS:
            selection = e.selection(formulation, zeta)
            paper = PAPER_OMEGAS[(F2 if formulation == F3 else formulation, zeta)]
            for kind, omega, target, value in (("omega_crit", selection.omega_crit, 0.0, paper[0]),
                                               ("omega_min", selection.omega_min, selection.min_distance, paper[1])):
                case = next(c for c in e.layout.cases if (c.kind, c.formulation, c.zeta) == (kind, formulation, zeta))
                rows.append(f"| {formulation} | {zeta:g} | {kind} | {value:.3f} | {omega:.6f} | {target:g} "
                            f"| {min_approach(e.runs[case]):.4f} | {case.file} |")
    return rows


def run_table(e: Evidence) -> list[str]:
    rows = ["| case | formulation | ζ | ω [rad/s] | onset [s] | min centroid distance [m] | min x distance [m] "
            "| final energy [J] | buffers separate [s] | centroid distance at end [m] | peak force [N] | run |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for case, run in e.runs.items():
        s = Summary.of(run)
        separation = "never" if s.separation is None else f"{s.separation:.3f}"
        rows.append(f"| {case.kind} | {case.formulation} | {case.zeta:g} | {case.omega:.6f} | {s.onset:.3f} "
                    f"| {s.min_centroid:.4f} | {s.min_x:.4f} | {s.final_energy:.2f} | {separation} "
                    f"| {s.final_distance:.4f} | {s.peak_force:.1f} | {case.file} |")
    return rows


def sweep_section(e: Evidence, sweep: SweepResult) -> list[str]:
    """How well eq. 25-26 predict the simulated minimum, where they are not meant to, and a check
    that the sweep's runs are the run files' runs."""
    lines = [f"Grid: {len(sweep.omega)} ω in [{sweep.omega[0]:g}, {sweep.omega[-1]:g}] rad/s x {len(sweep.zeta)} ζ "
             f"in [{sweep.zeta[0]:g}, {sweep.zeta[-1]:g}], formulations {', '.join(sweep.formulations)}, "
             f"backend {sweep.backend}. Each run stops when the approach distance rises again after the onset "
             "(a run that does not reach its minimum within the scenario's duration is an error).", "",
             f"Away from the pass-through edge (predicted minimum ≥ {EDGE_MARGIN:g} m) the stated bound is "
             f"|simulated - predicted| ≤ {AGREEMENT_BOUND:g} m:", ""]
    for k, formulation in enumerate(sweep.formulations):
        regular, error = sweep.regular[k], sweep.error[k]
        inside = f"{np.abs(error[regular]).max():.4f}" if regular.any() else "n/a"
        outside = f"{np.abs(error[~regular]).max():.4f}" if (~regular).any() else "n/a"
        lines.append(f"- {formulation}: max |error| {inside} m over {int(regular.sum())} points "
                     f"(error range {error[regular].min():+.4f} to {error[regular].max():+.4f} m); "
                     f"at or past the edge ({int((~regular).sum())} points) up to {outside} m")
    within = bool(np.all(np.abs(sweep.error[sweep.regular]) <= AGREEMENT_BOUND))
    lines += ["", f"Bound {'holds' if within else 'VIOLATED'} away from the edge. At or below ω_crit the "
              "prediction is 0 (the pair passes through). The component-based x distance then crosses zero "
              "between two samples, so its simulated minimum is a sampling residue. For the norm-based row the "
              "Jacobian -2Δp vanishes as the centroids meet: keeping g on its oscillator would need g' = -2 s s' "
              "finite as s -> 0, so the force turns attractive, grows without bound, and the simulated minimum "
              "is arbitrary. Just above the edge the F1 error grows, since D = sqrt(d² - overshoot) amplifies "
              "an error in g by 1/(2D).", "",
              "The other edge, the y overlap ending before the x peak, does not occur here: with the same ω "
              "and ζ on both axes the y overlap ends at ω_d t = π - φ, after the x peak at ω_d t = φ < π/2 "
              "(φ = atan(sqrt(1-ζ²)/ζ); for ζ ≥ 1 it never ends). The F2 runs agree:", ""]
    lines += [f"- {case.kind} ζ={case.zeta:g}: x distance minimum at t = {_x_minimum_time(run):.3f} s, overlap "
              f"ends {'never' if separation_time(run) is None else f'at t = {separation_time(run):.3f} s'}"
              for case, run in e.case_runs(formulations=[F2])]
    lines += ["", "Cross-check, sweep point vs run file at the head-on ω (same step, same backend):", ""]
    for zeta in ZETAS:
        for k, formulation in enumerate(sweep.formulations):
            run = e.run("headon", formulation, zeta)
            i, j = np.flatnonzero(np.isclose(sweep.zeta, zeta)), np.flatnonzero(np.isclose(sweep.omega, run.parameters["omega"]))
            if i.size and j.size:
                lines.append(f"- {formulation} ζ={zeta:g}: sweep {sweep.simulated[k, i[0], j[0]]:.6f} m, "
                             f"run {first_minimum([run], formulation):.6f} m")
    return lines


def report_text(e: Evidence, sweep: SweepResult, clock: Stopwatch, backend: str, quick: bool) -> str:
    """The reproduction report: tables and claims computed from the run files and the sweep."""
    claims = [claim(e) for claim in CLAIMS]
    counts = {o: sum(c.outcome == o for c in claims) for o in ("reproduced", "not reproduced", "differs")}
    figures = [p.relative_to(e.layout.out) for p in e.layout.figures()]
    lines = ["# Reproduction of Section 4 (head-on collision of two robots)", "",
             f"Backend `{backend}`{', quick mode' if quick else ''}; scenario `experiments/paper/headon.toml` "
             f"(step {e.step:g} s). Every number below is computed from the run files in `runs/` and "
             f"`{e.layout.sweep_data.relative_to(e.layout.out)}`.", "",
             "Wall time: " + ", ".join(f"{k} {v:.1f} s" for k, v in clock.phases.items())
             + f"; total {clock.total():.1f} s.", "",
             "## Analytic parameter selection (eq. 24-26)", "",
             "Simulated minimum: centroid distance for F1, x distance for F2 and F3, from the run at that ω.", "",
             *analytic_table(e), "", "## Runs", "", *run_table(e), "",
             "## Claims of Section 4", "",
             f"{counts['reproduced']} reproduced, {counts['not reproduced']} not reproduced, "
             f"{counts['differs']} differ.", ""]
    lines += [f"- [{'x' if c.outcome == 'reproduced' else ' '}] **{c.outcome}**: {c.statement}. {c.evidence}."
              for c in claims]
    lines += ["", "Formulations 2 and 3 are identical in this symmetric case (SPEC 2, reproduction note): "
              "the paper's figures show differences its equations do not produce; the claims that rest on "
              "them are marked *differs*.", "",
              "## Parameter map: simulated vs predicted minimum distance", "", *sweep_section(e, sweep), "",
              "## Files", "", *[f"- `{p}`" for p in figures],
              *[f"- `{e.layout.animation(f).relative_to(e.layout.out)}`" for f in PAPER_FORMULATIONS],
              *[f"- `{p.relative_to(e.layout.out)}`" for p in e.layout.sweep_maps], ""]
    return "\n".join(lines)
