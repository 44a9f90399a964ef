"""The cases of Section 4 and where a reproduction puts every file.

Everything here is known before anything runs, so `gplc paper` can refuse to overwrite an
earlier reproduction before it writes a single byte.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..analysis import select
from ..formulations import NAMES as FORMULATIONS
from ..scenario import load_scenario
from ..sweep import head_on_geometry

DEFAULT_BACKEND = "fmu-cs"
"""The backend of `gplc paper` when none is given: the product's path, generated C in FMUs."""
BACKENDS = ("python", "fmu-cs")
SCENARIO = Path(__file__).resolve().parents[2] / "experiments" / "paper" / "headon.toml"
PAPER_FORMULATIONS = FORMULATIONS[:3]
F1, F2, F3 = PAPER_FORMULATIONS
ZETAS = (0.5, 1.1)
UNDER, OVER = ZETAS
KINDS = ("headon", "omega_crit", "omega_min")
PAPER_OMEGAS = {  # the paper's (omega_crit, omega_min) [rad/s], Section 4.1 and 4.2
    ("norm-centralized", 0.5): (1.821, 2.428),
    ("component-centralized", 0.5): (0.911, 1.821),
    ("norm-centralized", 1.1): (1.149, 1.533),
    ("component-centralized", 1.1): (0.575, 1.149),
}
"""The paper gives one pair for "Formulations 2 and 3"; formulation 3 looks up 2's."""


class OutputExistsError(FileExistsError):
    """`gplc paper` would overwrite files of an earlier reproduction."""


def short(formulation: str) -> str:
    """The paper's name of a formulation: F1, F2, ..."""
    return f"F{FORMULATIONS.index(formulation) + 1}"


def paper_omegas(formulation: str, zeta: float) -> tuple[float, float]:
    """The paper's (omega_crit, omega_min) of a formulation; F3 shares F2's pair."""
    return PAPER_OMEGAS[(F2 if formulation == F3 else formulation, zeta)]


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
        return f"{self.kind:<10} {short(self.formulation)} {self.formulation:<24} ζ={self.zeta:<4g} ω={self.omega:.4f}"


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

    def case(self, kind: str, formulation: str, zeta: float) -> Case:
        return next(c for c in self.cases if (c.kind, c.formulation, c.zeta) == (kind, formulation, zeta))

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

    @property
    def readme_numbers(self) -> Path:
        """The phrases README.md quotes, so a test can hold the README to the measurement."""
        return self.out / "readme_numbers.md"

    def figures(self) -> list[Path]:
        return [p for z in ZETAS for p in (self.comparison(z), self.distances(z, "norm"),
                                           self.distances(z, "component"))]

    def all(self) -> list[Path]:
        return ([self.run(c) for c in self.cases] + self.figures()
                + [self.animation(f) for f in PAPER_FORMULATIONS]
                + [self.sweep_data, *self.sweep_maps, self.report, self.readme_numbers])


def refuse_overwrite(layout: Layout, force: bool) -> None:
    """Stop before writing anything if an earlier reproduction is there (unless force)."""
    existing = [path for path in layout.all() if path.exists()]
    if existing and not force:
        more = f" and {len(existing) - 1} more file(s)" if len(existing) > 1 else ""
        raise OutputExistsError(f"{existing[0]}{more}: exists; pass --force to overwrite")
