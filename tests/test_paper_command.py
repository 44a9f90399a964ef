"""`gplc paper --quick` end to end, and `gplc plot`: files, report numbers, sweep bound, refusals."""

import re

import numpy as np
import pytest
from PIL import Image

from gplc_sym.analysis import select
from gplc_sym.cli import main
from gplc_sym.results import read_run
from gplc_sym.sweep import BackendMinDistance, PythonMinDistance

from conftest import FORMULATIONS, PAPER

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
KINDS = ["headon", "omega_crit", "omega_min"]
ZETAS = ["0.5", "1.1"]
RUNS = [f"runs/{kind}_zeta{zeta}_{formulation}.h5" for kind in KINDS for zeta in ZETAS for formulation in FORMULATIONS[:3]]
FIGURES = ["figures/fig1_zeta0.5_formulations.png", "figures/fig2_zeta0.5_norm_analytic_omegas.png",
           "figures/fig3_zeta0.5_component_analytic_omegas.png", "figures/fig4_zeta1.1_formulations.png",
           "figures/fig5_zeta1.1_norm_analytic_omegas.png", "figures/fig6_zeta1.1_component_analytic_omegas.png",
           "sweep/min_distance_map.png", "sweep/error_map.png"]
GIFS = [f"animations/headon_zeta0.5_{formulation}.gif" for formulation in FORMULATIONS[:3]]
SWEEP_BOUND = 0.02  # m, |simulated - predicted| where the predicted minimum is >= the edge margin
PAPER_OMEGAS = {("norm-centralized", 0.5): (1.821, 2.428), ("component-centralized", 0.5): (0.911, 1.821),
                ("norm-centralized", 1.1): (1.149, 1.533), ("component-centralized", 1.1): (0.575, 1.149)}


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "tmp"
    assert main(["paper", "--quick", "--out", str(out)]) == 0
    return out


def approach(run) -> np.ndarray:
    dp = run.position[:, 0] - run.position[:, 1]
    return np.linalg.norm(dp, axis=1) if run.attrs["formulation"].startswith("norm") else np.abs(dp[:, 0])


def table(report: str, first_column: str) -> list[dict[str, str]]:
    """The markdown table whose header starts with `first_column`, as dicts by header."""
    lines = report.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_column} |"))
    header = [cell.strip() for cell in lines[start].strip("|").split("|")]
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(dict(zip(header, (cell.strip() for cell in line.strip("|").split("|")))))
    return rows


def matches(cell: str, value: float) -> bool:
    """A table cell shows `value` rounded to the cell's own number of decimals."""
    decimals = len(cell.split(".")[1]) if "." in cell else 0
    return abs(float(cell) - value) <= 0.5 * 10 ** -decimals + 1e-9


def test_every_file_exists_and_opens(paper):
    for name in FIGURES:
        data = (paper / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE), name
        with Image.open(paper / name) as image:
            image.verify()
    for name in GIFS:
        with Image.open(paper / name) as image:
            assert image.format == "GIF" and image.n_frames > 1, name
    for name in RUNS:
        run = read_run(paper / name)
        assert run.attrs["complete"] is True and run.attrs["backend"] == "fmu-cs", name
    with np.load(paper / "sweep" / "min_distance.npz") as data:
        assert data["simulated"].shape == data["predicted"].shape == (2, len(data["zeta"]), len(data["omega"]))
    assert (paper / "report.md").read_text().startswith("# Reproduction of Section 4")


def test_run_table_equals_the_files(paper):
    rows = table((paper / "report.md").read_text(), "case")
    assert sorted(row["run"] for row in rows) == sorted(RUNS)
    for row in rows:
        run = read_run(paper / row["run"])
        distance = np.linalg.norm(run.position[:, 0] - run.position[:, 1], axis=1)
        active = run.active_count > 0
        onset = int(np.argmax(active))
        assert row["formulation"] == run.attrs["formulation"] and float(row["ζ"]) == run.parameters["zeta"]
        assert matches(row["ω [rad/s]"], run.parameters["omega"])
        assert matches(row["onset [s]"], run.time[onset])
        assert matches(row["min centroid distance [m]"], distance.min())
        assert matches(row["min x distance [m]"], np.abs(run.position[:, 0, 0] - run.position[:, 1, 0]).min())
        assert matches(row["final energy [J]"], run.energy[-1])
        assert matches(row["centroid distance at end [m]"], distance[-1])
        assert matches(row["peak force [N]"], np.linalg.norm(run.control_force, axis=2).max())
        free = np.flatnonzero(~active[onset:])
        separation = row["buffers separate [s]"]
        assert separation == "never" if free.size == 0 else matches(separation, run.time[onset + free[0]])


def test_analytic_table_equals_analysis_and_files(paper):
    rows = table((paper / "report.md").read_text(), "formulation")
    assert len(rows) == 12
    for row in rows:
        formulation, zeta = row["formulation"], float(row["ζ"])
        selection = select(formulation, zeta)
        omega = selection.omega_crit if row["quantity"] == "omega_crit" else selection.omega_min
        paper_key = ("component-centralized" if formulation == "component-decentralized" else formulation, zeta)
        assert float(row["paper [rad/s]"]) == PAPER_OMEGAS[paper_key][row["quantity"] == "omega_min"]
        assert matches(row["analytic [rad/s]"], omega)
        run = read_run(paper / row["run"])
        assert run.parameters["omega"] == pytest.approx(omega, rel=1e-12)
        assert matches(row["simulated minimum [m]"], approach(run).min())


def test_omega_min_runs_keep_six_metres(paper):
    for name in (n for n in RUNS if n.startswith("runs/omega_min")):
        assert approach(read_run(paper / name)).min() == pytest.approx(6.0, abs=0.05), name


def test_claims_checklist(paper):
    report = (paper / "report.md").read_text()
    claims = re.findall(r"^- \[[ x]\] \*\*(reproduced|not reproduced|differs)\*\*: (.*)$", report, re.M)
    assert len(claims) >= 15

    def outcome(phrase: str) -> list[str]:
        return [o for o, text in claims if phrase in text]

    for phrase in ("twice the peak control force", "F3 attains larger pairwise distances"):
        assert outcome(phrase) == ["differs"], phrase
    for phrase in ("t = 0.4 s", "never leave the x axis", "turning right", "dissipates energy",
                   "comes close to 0", "minimum distance is 6 m", "never detach", "0.6 s before F1"):
        assert outcome(phrase) == ["reproduced"], phrase


def test_sweep_within_bound_away_from_the_edge(paper):
    with np.load(paper / "sweep" / "min_distance.npz") as data:
        simulated, predicted = data["simulated"], data["predicted"]
        regular = predicted >= float(data["edge_margin"])
        assert float(data["agreement_bound"]) == SWEEP_BOUND
    assert regular.sum() >= 10 and (~regular).sum() >= 3  # both sides of the edge are sampled
    assert np.abs(simulated - predicted)[regular].max() <= SWEEP_BOUND


def test_sweep_fast_path_is_the_scenario_run():
    """Controller built once, free flight shared, stopped early: still exactly the full run."""
    for formulation in ("norm-centralized", "component-centralized"):
        fast = PythonMinDistance(str(PAPER))(formulation, 1.7, 0.8)
        assert fast == pytest.approx(BackendMinDistance(str(PAPER), "python")(formulation, 1.7, 0.8), abs=1e-12)


def test_plot_command(paper, tmp_path, capsys):
    out = tmp_path / "figure.png"
    assert main(["plot", str(paper / RUNS[0]), str(paper / RUNS[-1]), "--out", str(out)]) == 0
    assert out.read_bytes().startswith(PNG_SIGNATURE)
    missing = tmp_path / "missing.h5"
    assert main(["plot", str(paper / RUNS[0]), str(missing), "--out", str(tmp_path / "no.png")]) == 2
    assert str(missing) in capsys.readouterr().err
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert main(["plot", str(bad), "--out", str(tmp_path / "no.png")]) == 2
    assert str(bad) in capsys.readouterr().err
    assert not (tmp_path / "no.png").exists()


def test_rerun_without_force_refuses_and_changes_nothing(paper, capsys):
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(paper.rglob("*")) if p.is_file()}
    assert main(["paper", "--quick", "--out", str(paper)]) == 2
    assert str(paper) in capsys.readouterr().err
    after = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(paper.rglob("*")) if p.is_file()}
    assert after == before
