"""`gplc paper` end to end, and `gplc plot`: files, report numbers, sweep bound, refusals; README.md
held to what `gplc paper` measures; the wording of claims, report and README following the numbers."""

import math
import re

import numpy as np
import pytest
from PIL import Image

from gplc_sym.analysis import select
from gplc_sym.cli import main
from gplc_sym.paper import claims as C
from gplc_sym.paper import readme as M
from gplc_sym.paper import report as R
from gplc_sym.paper.readme import read_phrases
from gplc_sym.results import read_run
from gplc_sym.sweep import BackendMinDistance, PythonMinDistance

from conftest import FORMULATIONS, PAPER, ROOT

F1, F2, F3 = FORMULATIONS[:3]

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


# -- README.md quotes the reproduction ---------------------------------------------------------

README_SECTION = ("## What the reproduction shows", "### What each formulation does")
"""The part of README.md that states measured numbers and outcomes (up to its explanatory subsection)."""
DECIMAL = re.compile(r"(?<![\w.])\d+(?:\.\d+)?e[-+]?\d+|(?<![\w.])\d+\.\d+")


@pytest.fixture(scope="module")
def full_paper(tmp_path_factory):
    """`gplc paper` exactly as README describes it: full mode, default backend."""
    out = tmp_path_factory.mktemp("paper-full") / "paper"
    assert main(["paper", "--out", str(out)]) == 0
    return out


def squeeze(text: str) -> str:
    """Line breaks and runs of spaces as one space: README wraps its lines."""
    return " ".join(text.split())


def readme_measured_part() -> str:
    text = (ROOT / "README.md").read_text()
    start, end = text.index(README_SECTION[0]), text.index(README_SECTION[1])
    return squeeze("\n".join(line for line in text[start:end].splitlines() if not line.startswith("![")))


def test_readme_quotes_what_gplc_paper_measures(full_paper):
    quoted = read_phrases((full_paper / "readme_numbers.md").read_text())
    section = readme_measured_part()
    missing = [phrase for phrase in quoted if squeeze(phrase) not in section]
    assert not missing, f"README.md's section does not say what `gplc paper` measured; expected: {missing}"
    covered = [(i, i + len(squeeze(p))) for p in quoted for i in _occurrences(section, squeeze(p))]
    unchecked = [match.group() for match in DECIMAL.finditer(section)
                 if not any(a <= match.start() and match.end() <= b for a, b in covered)]
    assert not unchecked, f"README.md quotes numbers no phrase of readme_numbers.md produces: {unchecked}"


def _occurrences(text: str, phrase: str) -> list[int]:
    starts, i = [], text.find(phrase)
    while i >= 0:
        starts.append(i)
        i = text.find(phrase, i + 1)
    return starts


def test_full_report_agrees_with_readme_numbers(full_paper):
    report = (full_paper / "report.md").read_text()
    assert "Backend `fmu-cs`;" in report and "quick mode" not in report
    assert "Bound holds away from the edge" in report
    assert "the event location removes most of the residual" in report


def test_paper_modules_import_no_cycle():
    """Each module of gplc_sym.paper imports only modules above it (layout < measures < claims < ...)."""
    folder = ROOT / "gplc_sym" / "paper"
    imports = {p.stem: set(re.findall(r"^from \.(\w+) import|^from \. import (\w+)", p.read_text(), re.M))
               for p in folder.glob("*.py")}
    edges = {name: {a or b for a, b in found} for name, found in imports.items()}

    def reaches(start: str, goal: str, seen: frozenset = frozenset()) -> bool:
        return any(n == goal or (n not in seen and reaches(n, goal, seen | {n})) for n in edges.get(start, ()))

    assert not [name for name in edges if reaches(name, name)]
    assert "__init__" not in {n for targets in edges.values() for n in targets}


# -- the wording of claims, report and README follows the measured number ---------------------

T = {F1: 2.215, F2: 1.61, F3: 1.61}
GAPS = {(k, z): 0.1 for k in KINDS for z in (0.5, 1.1)}
WORDING = [  # (case, produce(), outcome or None, words that must appear, words that must not)
    ("onset at 0.4 s", lambda: C.claim_onset([0.4] * 18, 0.005), "reproduced", "starts at t = 0.400 s", "not at"),
    ("onset elsewhere", lambda: C.claim_onset([0.4] * 17 + [0.45], 0.005), "not reproduced", "not at t = 0.4 s", None),
    ("no onset", lambda: C.claim_onset([0.4, math.nan], 0.005), "not reproduced", "no row ever becomes active", None),
    ("on the axis", lambda: C.claim_deadlock(1e-14, 9e-15, 6), "reproduced", "F1 stays on the x axis", "leaves"),
    ("off the axis", lambda: C.claim_deadlock(0.3, 0.1, 6), "not reproduced", "F1 leaves the x axis", "stays"),
    ("turn right", lambda: C.claim_turn_right({(F2, 0.5): (-14.5, 14.5), (F3, 0.5): (-14.5, 14.5)}), "reproduced",
     "both robots turn right", "left"),
    ("turn left", lambda: C.claim_turn_right({(F2, 0.5): (14.5, -14.5), (F3, 0.5): (14.5, -14.5)}), "not reproduced",
     "both robots turn left", "turn right"),
    ("turn mixed", lambda: C.claim_turn_right({(F2, 0.5): (-14.5, 14.5), (F3, 0.5): (0.0, 0.0)}), "not reproduced",
     "do not turn the same way", None),
    ("F2 departs farthest", lambda: C.claim_departure_distance({F1: 17.8, F2: 37.3, F3: 37.3}), "reproduced",
     "F2 and F3 tie for the largest", None),
    ("F1 departs farthest", lambda: C.claim_departure_distance({F1: 40.0, F2: 37.3, F3: 37.3}), "not reproduced",
     "F1 has the largest", "F2 and F3 tie"),
    ("F2 fastest", lambda: C.claim_final_speed({F1: 1.6, F2: 4.7, F3: 4.6}), "reproduced", "F2 has the largest", None),
    ("F3 fastest", lambda: C.claim_final_speed({F1: 1.6, F2: 4.6, F3: 4.7}), "not reproduced", "F3 has the largest", None),
    ("constant velocity", lambda: C.claim_constant_velocity({F1: 0.0, F2: 0.0, F3: 0.0}), "reproduced",
     "F1, F2 and F3 keep a constant velocity", "still change"),
    ("velocity changes", lambda: C.claim_constant_velocity({F1: 0.0, F2: 0.5, F3: math.nan}), "not reproduced",
     "F2 still change velocity", None),
    ("never separates", lambda: C.claim_constant_velocity({F1: 0.0, F2: 0.0, F3: math.nan}), "not reproduced",
     "in F3 the buffers never separate", None),
    ("avoidance earlier", lambda: C.claim_faster_avoidance(T), "reproduced", "F2 finishes 0.605 s before F1", "after"),
    ("avoidance later", lambda: C.claim_faster_avoidance({**T, F1: 1.5}), "not reproduced",
     "F2 finishes 0.110 s after F1", "before"),
    ("avoidance never", lambda: C.claim_faster_avoidance({**T, F2: None}), "not reproduced",
     "in F2 the buffers never separate", None),
    ("F3 as fast", lambda: C.claim_f3_faster_response(1.61, 1.61), "differs", "at the same time as F2", None),
    ("F3 faster", lambda: C.claim_f3_faster_response(1.61, 1.5), "reproduced", "0.110 s before F2", None),
    ("F3 slower", lambda: C.claim_f3_faster_response(1.5, 1.61), "not reproduced", "0.110 s after F2", None),
    ("F3 force is F2's", lambda: C.claim_f3_twice_force({0.5: 1.0, 1.1: 1.0}, 4e-13, 500.0), "differs",
     "F3's control force is F2's", "twice F2's"),
    ("F3 force twice", lambda: C.claim_f3_twice_force({0.5: 2.0, 1.1: 1.9}, 300.0, 500.0), "reproduced",
     "is about twice F2's", "not about"),
    ("F3 force not twice", lambda: C.claim_f3_twice_force({0.5: 1.2, 1.1: 1.1}, 50.0, 500.0), "not reproduced",
     "not about twice", None),
    ("F3 path is F2's", lambda: C.claim_f3_larger_distance(5e-15, GAPS), "differs", "F3's trajectories are F2's", None),
    ("F3 farther", lambda: C.claim_f3_larger_distance(0.5, GAPS), "reproduced", "in 6 of 6 runs", None),
    ("F3 closer", lambda: C.claim_f3_larger_distance(0.5, {**GAPS, ("headon", 0.5): -0.1}), "not reproduced",
     "in 5 of 6 runs", None),
    ("F1 closest", lambda: C.claim_f1_smallest_distance({F1: 3.6, F2: 7.6, F3: 7.6}), "reproduced",
     "F1 has the smallest", None),
    ("F1 not closest", lambda: C.claim_f1_smallest_distance({F1: 8.0, F2: 7.6, F3: 7.6}), "not reproduced",
     "F2 and F3 tie for the smallest", None),
    ("F2 least", lambda: C.claim_f2_least_force({F1: 376, F2: 312, F3: 312}, {F1: 973, F2: 783, F3: 783}),
     "reproduced", "F2 and F3 tie for the smallest peak", None),
    ("F2 not least", lambda: C.claim_f2_least_force({F1: 300, F2: 312, F3: 312}, {F1: 973, F2: 783, F3: 783}),
     "not reproduced", "F1 has the smallest peak", None),
    ("dissipates", lambda: C.claim_dissipation(-783.4, -5.35), "reproduced", "ends with negative control work", "≥ 0"),
    ("gains energy", lambda: C.claim_dissipation(10.0, -5.35), "not reproduced", "E(4 s) = 10.0 J ≥ 0", "negative"),
    ("leaves faster", lambda: C.claim_dissipation(-783.4, 1.0), "not reproduced", "no slower than it came", None),
    ("energy oscillates", lambda: C.claim_energy_oscillates({F1: 6.7, F2: 0.3, F3: 0.3}), "reproduced",
     "rises at times in F1, F2 and F3", "never"),
    ("energy monotone", lambda: C.claim_energy_oscillates({F1: 6.7, F2: 0.0, F3: 0.3}), "not reproduced",
     "it never rises in F2", None),
    ("no detach", lambda: C.claim_no_detach({F1: 1, F2: 2, F3: 4}), "reproduced", "stay in contact", "detach in"),
    ("detach", lambda: C.claim_no_detach({F1: 1, F2: 0, F3: 4}), "not reproduced", "they detach in F2", None),
    ("same energy", lambda: C.claim_same_energy({F1: -1000.0, F2: -999.8, F3: -999.8}), "reproduced",
     "agree within 0.0 %", "spread"),
    ("different energy", lambda: C.claim_same_energy({F1: -1000.0, F2: -500.0, F3: -999.8}), "not reproduced",
     "spread over 50.0 %", "agree"),
    ("F2, F3 farther", lambda: C.claim_overdamped_departure({F1: 11.9, F2: 16.8, F3: 16.8}), "reproduced",
     "F2 ends farther apart than F1", "no farther"),
    ("F1 farther", lambda: C.claim_overdamped_departure({F1: 20.0, F2: 16.8, F3: 16.8}), "not reproduced",
     "F2 ends no farther apart than F1", None),
    ("table matches", lambda: C.claim_table({(F1, 0.5, "ω_crit"): 5e-4}), "reproduced", "match the paper's", "differ"),
    ("table differs", lambda: C.claim_table({(F1, 0.5, "ω_crit"): 5e-2}), "not reproduced", "differ from the paper's", None),
    ("crit near 0", lambda: C.claim_omega_crit({(F1, 0.5): 0.137}), "reproduced", "comes within 0.5 m of 0", "stays"),
    ("crit far", lambda: C.claim_omega_crit({(F1, 0.5): 0.7}), "not reproduced", "stays 0.5 m or more from 0 in F1", None),
    ("min at 6", lambda: C.claim_omega_min({(F1, 0.5): 6.0058}, 6.0), "reproduced", "is within 0.05 m of 6 m", "not"),
    ("min off 6", lambda: C.claim_omega_min({(F1, 0.5): 6.2}, 6.0), "not reproduced", "is not within 0.05 m", None),
    ("coincide", lambda: C.claim_coincidence({0.5: (1.820977, 1.820977)}), "reproduced", "equals", "differs"),
    ("apart", lambda: C.claim_coincidence({0.5: (1.82, 1.83)}), "not reproduced", "differs from ω_crit", None),
    # report sentences
    ("bound holds", lambda: R.bound_sentence({F1: 0.0175, F2: 0.0131}), None, "Bound holds", "VIOLATED"),
    ("bound violated", lambda: R.bound_sentence({F1: 0.03, F2: 0.0131}), None, "Bound VIOLATED", "holds"),
    ("error near edge", lambda: R.edge_sentence(F1, 2.3), None, "just above it", "not just"),
    ("error elsewhere", lambda: R.edge_sentence(F1, 3.4), None, "not just above the edge", None),
    ("overlap after", lambda: R.overlap_sentence([("headon ζ=0.5", 1.0, 1.6), ("headon ζ=1.1", 0.9, None)])[0], None,
     "The F2 runs agree", "do not"),
    ("overlap before", lambda: R.overlap_sentence([("headon ζ=0.5", 1.0, 0.8)])[0], None, "do not all agree", None),
    ("sweep equals run", lambda: R.cross_check_line(F1, 0.5, 3.595294, 3.595294), None, "(equal)", "differ"),
    ("sweep differs", lambda: R.cross_check_line(F1, 0.5, 3.6, 3.5), None, "differ by 0.1 m", "equal"),
    ("event closer", lambda: R.event_sentence(6.0001, 6.0058, 6.0), None, "removes most of the residual", "not"),
    ("event farther", lambda: R.event_sentence(6.01, 6.0058, 6.0), None, "does not come closer", "removes"),
    ("F2 = F3 note", lambda: R.f2_f3_note(5e-15, ["differs"] * 3), None, "follow the same trajectories", "different"),
    ("F2 != F3 note", lambda: R.f2_f3_note(0.3, ["reproduced"]), None, "follow different trajectories", "same"),
    # README phrases
    ("readme onset", lambda: M.onset_phrase({F1: 0.4, F2: 0.4, F3: 0.4}), None, "at t = 0.4 s in every formulation", None),
    ("readme onset spread", lambda: M.onset_phrase({F1: 0.4, F2: 0.45, F3: 0.4}), None, "between t = 0.4 s and t = 0.45 s",
     "every"),
    ("readme deadlock", lambda: M.deadlock_phrase(1e-14), None, "never leaves the x axis (a deadlock)", None),
    ("readme no deadlock", lambda: M.deadlock_phrase(0.3), None, "leaves the x axis (max |y| = 0.3 m)", "never"),
    ("readme right", lambda: M.turn_phrase({F2: (-14.5, 14.5), F3: (-14.5, 14.5)}), None, "F2 and F3 both turn right", None),
    ("readme left", lambda: M.turn_phrase({F2: (14.5, -14.5), F3: (14.5, -14.5)}), None, "both turn left", "right"),
    ("readme leave earlier", lambda: M.departure_phrase(T, {F1: 1.6, F2: 4.7, F3: 4.7}, {F1: 17.8, F2: 37.3, F3: 37.3}),
     None, "leave 0.605 s earlier, faster and farther apart", None),
    ("readme leave later", lambda: M.departure_phrase({**T, F1: 1.5}, {F1: 5.0, F2: 4.7, F3: 4.7},
                                                      {F1: 40.0, F2: 37.3, F3: 37.3}),
     None, "leave 0.110 s later, slower and closer together", "earlier"),
    ("readme dissipates", lambda: M.dissipation_phrase(-783.4), None, "every formulation dissipates energy", "not"),
    ("readme gains", lambda: M.dissipation_phrase(5.0), None, "not every formulation dissipates energy", None),
    ("readme map agrees", lambda: M.map_phrase({F1: 0.0175, F2: 0.0131}), None,
     "they agree within 0.02 m (observed 0.0175 m for F1, 0.0131 m for F2)", "do not"),
    ("readme map disagrees", lambda: M.map_phrase({F1: 0.0375, F2: 0.0131}), None, "do not agree within 0.02 m", None),
    ("readme residual", lambda: M.residual_phrase(6.0001, 6.0058, 6.0), None, "The residual is the fixed step", "not"),
    ("readme other residual", lambda: M.residual_phrase(6.01, 6.0058, 6.0), None, "is not the fixed step", None),
    ("readme same path", lambda: M.same_trajectory_phrase(5.3e-15), None, "same trajectory (max difference 5e-15 m)", None),
    ("readme other path", lambda: M.same_trajectory_phrase(0.25), None, "different trajectories (max difference 0.25 m)",
     "same"),
    ("readme half", lambda: M.multiplier_phrase((0.4999999999, 0.5000000001)), None, "comes out half of F2's", None),
    ("readme quarter", lambda: M.multiplier_phrase((0.25, 0.25)), None, "comes out a quarter of F2's", None),
    ("readme ratio range", lambda: M.multiplier_phrase((0.3, 0.6)), None, "0.3 to 0.6 times F2's", None),
    ("readme same force", lambda: M.force_phrase(4e-13, 500.0), None, "is the same", "differs"),
    ("readme other force", lambda: M.force_phrase(30.0, 500.0), None, "differs (by up to 30 N)", "same"),
    ("readme differs", lambda: M.marked_phrase(["differs", "differs"]), None, "those claims *differs*", "and"),
    ("readme mixed", lambda: M.marked_phrase(["differs", "reproduced"]), None, "*differs* and *reproduced*", None),
]


@pytest.mark.parametrize("produce, outcome, present, absent", [w[1:] for w in WORDING], ids=[w[0] for w in WORDING])
def test_wording_follows_the_measured_number(produce, outcome, present, absent):
    result = produce()
    text = result.finding if isinstance(result, C.Claim) else result
    if outcome is not None:
        assert result.outcome == outcome
    assert present in text
    assert absent is None or absent not in text


def test_readme_table_splits_f2_and_f3_when_they_differ():
    omegas = {(f, z): (1.0, 2.0) for f in (F1, F2, F3) for z in (0.5, 1.1)}
    minima = {(k, f, z): 6.0 for k in ("omega_crit", "omega_min") for f in (F1, F2, F3) for z in (0.5, 1.1)}
    assert sum("| 2, 3 component |" in row for row in M.table_rows(minima, omegas, 6.0)) == 2
    minima[("omega_min", F3, 0.5)] = 6.5
    rows = M.table_rows(minima, omegas, 6.0)
    assert sum("| 2, 3 component |" in row for row in rows) == 1
    assert any(row.startswith("| 3 component-decentralized | 0.5 |") and row.endswith("| 6.5000 |") for row in rows)


def test_readme_numbers_round_trip():
    quoted = ["avoidance starts at t = 0.4 s in every formulation", "| a | b |", "|---|---|"]
    assert read_phrases(M.readme_numbers_text(quoted, "fmu-cs", quick=False)) == quoted
