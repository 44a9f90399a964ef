"""Numbers computed from the run files and the sweep, nothing else.

Claims, report and README phrases are decided by these numbers only; keeping the measuring
apart from the wording lets a test feed the wording any number, on either side of a decision.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..analysis import Selection, select
from ..results import Run
from ..sweep import SweepResult, approach_distance
from .layout import F1, F2, F3, KINDS, OVER, PAPER_FORMULATIONS, UNDER, ZETAS, Case, Layout

# -- one run -----------------------------------------------------------------------------------


def onset_time(run: Run) -> float:
    """Time of the first sample with an active row: the onset of avoidance (nan if none)."""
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


def x_distance(run: Run) -> np.ndarray:
    """Distance |Δx| of robots 1 and 2 along the approach axis over time."""
    return np.abs(run.position[:, 0, 0] - run.position[:, 1, 0])


def min_approach(run: Run) -> float:
    """Minimum of the distance the formulation's analysis is about (centroid or x distance)."""
    return float(approach_distance(run.position, run.attrs["formulation"]).min())


def x_minimum_time(run: Run) -> float:
    """When the x distance is smallest."""
    return float(run.time[np.argmin(x_distance(run))])


def peak_force(run: Run) -> float:
    """Largest control force magnitude of any robot at any sample."""
    return float(np.linalg.norm(run.control_force, axis=2).max())


def final_speed(run: Run) -> float:
    """Speed of robot 1 at the end of the run."""
    return float(np.linalg.norm(run.velocity[-1, 0]))


def speed_change(run: Run) -> float:
    """Final minus initial speed of robot 1: negative when it leaves slower than it came."""
    return final_speed(run) - float(np.linalg.norm(run.velocity[0, 0]))


def velocity_change_after_separation(run: Run) -> float:
    """How much the velocities change once no row is active (nan if the buffers never separate)."""
    start = separation_time(run)
    if start is None:
        return math.nan
    after = run.velocity[run.time >= start]
    return float(np.abs(after - after[0]).max())


def fewest_active_after_onset(run: Run) -> int:
    """Fewest active rows from the onset to the end: 0 when the buffers detached at some sample."""
    return int(run.active_count[run.time >= onset_time(run)].min())


def largest_energy_rise(run: Run) -> float:
    """Largest increase of the control work between two samples: > 0 when the energy oscillates."""
    return float(np.max(np.diff(run.energy)))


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
        distance = pair_distance(run)
        return Summary(onset_time(run), float(distance.min()), float(x_distance(run).min()), min_approach(run),
                       float(run.energy[-1]), separation_time(run), float(distance[-1]), peak_force(run))

    def line(self, case: Case) -> str:
        metric = "|Δp|" if case.formulation.startswith("norm") else "|Δx|"
        return (f"{case.label}  min {metric} {self.min_approach:8.4f} m  onset {self.onset:.3f} s  "
                f"final energy {self.final_energy:10.2f} J")


# -- all runs ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Evidence:
    """The runs read back from their files, addressed by case."""

    layout: Layout
    runs: dict[Case, Run]
    speed: float
    buffer: float

    def run(self, kind: str, formulation: str, zeta: float) -> Run:
        return self.runs[self.layout.case(kind, formulation, zeta)]

    def case_runs(self, kinds: Sequence[str] = KINDS, formulations: Sequence[str] = PAPER_FORMULATIONS,
                  zetas: Sequence[float] = ZETAS) -> list[tuple[Case, Run]]:
        return [(c, r) for c, r in self.runs.items()
                if c.kind in kinds and c.formulation in formulations and c.zeta in zetas]

    def headon(self, measure: Callable[[Run], float], zeta: float,
               formulations: Sequence[str] = PAPER_FORMULATIONS) -> dict[str, float]:
        """A measure of the head-on run at `zeta`, per formulation."""
        return {f: measure(self.run("headon", f, zeta)) for f in formulations}

    def selection(self, formulation: str, zeta: float) -> Selection:
        return select(formulation, zeta, self.speed, self.buffer)

    @property
    def step(self) -> float:
        return float(next(iter(self.runs.values())).parameters["step"])


def onsets(e: Evidence) -> list[float]:
    """Onset time of every run."""
    return [onset_time(r) for _, r in e.case_runs()]


def lateral_excursion(e: Evidence, formulation: str = F1) -> tuple[float, float, int]:
    """(max |y|, max |v_y|, number of runs) over every run of `formulation`: 0 on the x axis."""
    runs = [r for _, r in e.case_runs(formulations=[formulation])]
    return (max(float(np.abs(r.position[..., 1]).max()) for r in runs),
            max(float(np.abs(r.velocity[..., 1]).max()) for r in runs), len(runs))


def final_lateral(e: Evidence, formulations: Sequence[str] = (F2, F3)) -> dict[tuple[str, float], tuple[float, float]]:
    """Final y of robot 1 and robot 2 in the head-on runs, per (formulation, zeta)."""
    return {(c.formulation, c.zeta): (float(r.position[-1, 0, 1]), float(r.position[-1, 1, 1]))
            for c, r in e.case_runs(["headon"], formulations)}


def final_distances(e: Evidence, zeta: float) -> dict[str, float]:
    """Centroid distance at the end of the head-on run, per formulation."""
    return e.headon(lambda r: float(pair_distance(r)[-1]), zeta)


def separation_times(e: Evidence, zeta: float = UNDER) -> dict[str, float | None]:
    return e.headon(separation_time, zeta)


def largest_difference(e: Evidence, series: Callable[[Run], np.ndarray], kinds: Sequence[str] = KINDS,
                       zetas: Sequence[float] = ZETAS) -> float:
    """Largest |series(F3) - series(F2)| over the given runs: 0 when the two formulations agree."""
    return max(float(np.abs(series(e.run(k, F3, z)) - series(e.run(k, F2, z))).max()) for k in kinds for z in zetas)


def position_difference(e: Evidence) -> float:
    """Largest |p(F3) - p(F2)| [m] over every run."""
    return largest_difference(e, lambda r: r.position)


def force_difference(e: Evidence) -> tuple[float, float]:
    """(largest |f_c(F3) - f_c(F2)| in the head-on runs, largest F2 peak force) [N]."""
    return (largest_difference(e, lambda r: r.control_force, kinds=["headon"]),
            max(peak_force(e.run("headon", F2, z)) for z in ZETAS))


def peak_force_ratios(e: Evidence) -> dict[float, float]:
    """Peak force of F3 over that of F2 in the head-on runs, per zeta."""
    return {z: peak_force(e.run("headon", F3, z)) / peak_force(e.run("headon", F2, z)) for z in ZETAS}


def min_centroid_gaps(e: Evidence) -> dict[tuple[str, float], float]:
    """Minimum centroid distance of F3 minus that of F2, per (kind, zeta): > 0 when F3 keeps farther."""
    return {(k, z): float(pair_distance(e.run(k, F3, z)).min() - pair_distance(e.run(k, F2, z)).min())
            for k in KINDS for z in ZETAS}


def multiplier_ratio(e: Evidence) -> tuple[float, float]:
    """Range (min, max) of F3's multiplier over F2's, row by row, where F2's row is active.

    F3's rows are named after F2's with the agent's copy appended (`x[0,1]@0`); a ratio is
    taken wherever F2's multiplier is not zero, over the head-on runs at both zetas.
    """
    ratios = []
    for z in ZETAS:
        f2, f3 = e.run("headon", F2, z), e.run("headon", F3, z)
        if f2.constraint_names is None or f3.constraint_names is None:
            return math.nan, math.nan
        for k, name in enumerate(f2.constraint_names):
            for j, copy in enumerate(f3.constraint_names):
                if copy.startswith(f"{name}@"):
                    a, b = f2.constraint_multiplier[:, k], f3.constraint_multiplier[:, j]
                    active = np.abs(a) > 1e-9
                    ratios.append(b[active] / a[active])
    values = np.concatenate(ratios) if ratios else np.array([])
    return (float(values.min()), float(values.max())) if values.size else (math.nan, math.nan)


def head_on_energies(e: Evidence) -> tuple[float, float]:
    """(largest final energy, largest speed change of robot 1) over every head-on run."""
    runs = [r for _, r in e.case_runs(["headon"])]
    return max(float(r.energy[-1]) for r in runs), max(speed_change(r) for r in runs)


def final_energies(e: Evidence, zeta: float) -> dict[str, float]:
    return e.headon(lambda r: float(r.energy[-1]), zeta)


def fewest_active(e: Evidence, zeta: float = OVER) -> dict[str, int]:
    return e.headon(fewest_active_after_onset, zeta)


def analytic_minima(e: Evidence, kind: str) -> dict[tuple[str, float], float]:
    """Simulated minimum of the approach distance at an analytic omega, per (formulation, zeta)."""
    return {(c.formulation, c.zeta): min_approach(r) for c, r in e.case_runs([kind])}


def coincidences(e: Evidence) -> dict[float, tuple[float, float]]:
    """(omega_min of F2, omega_crit of F1) per zeta."""
    return {z: (e.selection(F2, z).omega_min, e.selection(F1, z).omega_crit) for z in ZETAS}


def table_gaps(e: Evidence, paper: dict[tuple[str, float], tuple[float, float]]) -> dict[tuple[str, float, str], float]:
    """Analytic minus paper omega, per (formulation, zeta, quantity)."""
    gaps = {}
    for (f, z), omegas in paper.items():
        selection = e.selection(f, z)
        for kind, value, stated in zip(("ω_crit", "ω_min"), (selection.omega_crit, selection.omega_min), omegas):
            gaps[(f, z, kind)] = value - stated
    return gaps


def overlap_order(e: Evidence) -> list[tuple[Case, float, float | None]]:
    """(case, time of the x minimum, time the overlap ends or None) of every F2 run."""
    return [(c, x_minimum_time(r), separation_time(r)) for c, r in e.case_runs(formulations=[F2])]


# -- the sweep ---------------------------------------------------------------------------------


def regular_errors(sweep: SweepResult) -> dict[str, float]:
    """Largest |simulated - predicted| away from the pass-through edge, per formulation (nan if no point)."""
    return {f: float(np.abs(sweep.error[k][sweep.regular[k]]).max()) if sweep.regular[k].any() else math.nan
            for k, f in enumerate(sweep.formulations)}


def worst_regular_point(sweep: SweepResult, formulation: str) -> float:
    """Predicted minimum [m] at the point of largest error away from the edge (nan if no point)."""
    k = sweep.formulations.index(formulation)
    regular = sweep.regular[k]
    if not regular.any():
        return math.nan
    errors = np.where(regular, np.abs(sweep.error[k]), -np.inf)
    return float(sweep.predicted[k].flat[int(np.argmax(errors))])


def sweep_at(sweep: SweepResult, formulation: str, zeta: float, omega: float) -> float | None:
    """The sweep's simulated minimum at a grid node, or None if (zeta, omega) is not a node."""
    i, j = np.flatnonzero(np.isclose(sweep.zeta, zeta)), np.flatnonzero(np.isclose(sweep.omega, omega))
    if not (i.size and j.size):
        return None
    return float(sweep.simulated[sweep.formulations.index(formulation), i[0], j[0]])
