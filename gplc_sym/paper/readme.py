"""The phrases README.md quotes from a reproduction, written to `readme_numbers.md`.

README's section "What the reproduction shows" states numbers and outcomes. Each is produced
here by a function of the measured number, worded by it, and `gplc paper` writes them all; the
test suite then requires README to contain every phrase verbatim (up to line breaks) and every
decimal number of that section to lie inside one, so a stale number fails a test instead of
misleading a reader.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from ..sweep import AGREEMENT_BOUND, EDGE_MARGIN, SweepResult
from . import measures as m
from .claims import IDENTICAL, claim_f3_larger_distance, claim_f3_twice_force, names, turn_direction
from .layout import F1, F2, F3, UNDER, ZETAS, paper_omegas, short

TITLE = '# Phrases of README.md, section "What the reproduction shows"'


def case_phrase(zeta: float, omega: float) -> str:
    regime = "Underdamped" if zeta < 1 else ("Critically damped" if zeta == 1 else "Overdamped")
    return f"{regime} head-on case (zeta = {zeta:g}, omega = {omega:g})"


def onset_phrase(onsets: Mapping[str, float]) -> str:
    """`onsets`: onset time of the head-on run per formulation (nan: no row ever active)."""
    never = [f for f, t in onsets.items() if math.isnan(t)]
    if never:
        return f"avoidance never starts in {names(never)}"
    lo, hi = min(onsets.values()), max(onsets.values())
    if hi - lo <= IDENTICAL:
        return f"avoidance starts at t = {lo:g} s in every formulation"
    return f"avoidance starts between t = {lo:g} s and t = {hi:g} s"


def deadlock_phrase(max_y: float) -> str:
    """`max_y`: largest |y| over the F1 runs."""
    if max_y <= IDENTICAL:
        return "pushes along the line of centres and never leaves the x axis (a deadlock)"
    return f"leaves the x axis (max |y| = {max_y:.2g} m)"


def turn_phrase(finals: Mapping[str, tuple[float, float]]) -> str:
    """`finals`: final y of robot 1 and 2 per formulation (F2, F3)."""
    directions = {turn_direction(*y) for y in finals.values()}
    if directions == {"turn right"}:
        return f"{names(list(finals))} both turn right"
    if len(directions) == 1:
        return f"{names(list(finals))} both {directions.pop()}"
    return f"{names(list(finals))} do not turn the same way"


def departure_phrase(separation: Mapping[str, float | None], speed: Mapping[str, float],
                     distance: Mapping[str, float]) -> str:
    """How F2 and F3 leave compared with F1: separation time, final speed, final distance."""
    never = [f for f, t in separation.items() if t is None]
    if never:
        return f"the buffers never separate in {names(never)}"
    leads = {f: separation[F1] - separation[f] for f in (F2, F3)}
    if abs(leads[F2] - leads[F3]) <= IDENTICAL:
        lead = abs(leads[F2])
        when = f"{lead:.3f} s {'earlier' if leads[F2] > 0 else 'later'}" if lead > IDENTICAL else "at the same time"
    else:
        when = " and ".join(f"{abs(v):.3f} s {'earlier' if v > 0 else 'later'} ({short(f)})" for f, v in leads.items())
    faster = _comparison(speed, "faster", "slower")
    farther = _comparison(distance, "farther apart", "closer together")
    return f"leave {when}, {faster} and {farther}"


def _comparison(values: Mapping[str, float], more: str, less: str) -> str:
    """`more` if F2 and F3 both exceed F1, `less` if both fall short, otherwise says it is mixed."""
    if all(values[f] > values[F1] for f in (F2, F3)):
        return more
    if all(values[f] < values[F1] for f in (F2, F3)):
        return less
    return f"not both {more}"


def dissipation_phrase(largest_energy: float) -> str:
    """`largest_energy`: largest final control work over every head-on run."""
    if largest_energy < 0:
        return "every formulation dissipates energy"
    return f"not every formulation dissipates energy (largest E(4 s) = {largest_energy:.1f} J)"


def table_rows(minima: Mapping[tuple[str, str, float], float], omegas: Mapping[tuple[str, float], tuple[float, float]],
               target: float) -> list[str]:
    """The README's analytic table. `minima`: simulated minimum per (kind, formulation, zeta);
    `omegas`: analytic (omega_crit, omega_min) per (formulation, zeta). F2 and F3 share a row
    when their minima agree to the digits shown."""
    rows = ["| formulation | zeta | omega_crit paper / analytic [rad/s] | min at omega_crit [m] "
            f"| omega_min paper / analytic [rad/s] | min at omega_min [m] (target {target:g}) |",
            "|---|---|---|---|---|---|"]
    for zeta in ZETAS:
        shown = {f: (f"{minima[('omega_crit', f, zeta)]:.3f}", f"{minima[('omega_min', f, zeta)]:.4f}")
                 for f in (F1, F2, F3)}
        groups = [("1 norm-centralized", F1)]
        groups += ([("2, 3 component", F2)] if shown[F2] == shown[F3]
                   else [("2 component-centralized", F2), ("3 component-decentralized", F3)])
        for label, f in groups:
            (paper_crit, paper_min), (crit, low) = paper_omegas(f, zeta), omegas[(f, zeta)]
            rows.append(f"| {label} | {zeta:g} | {paper_crit:.3f} / {crit:.6f} | {shown[f][0]} "
                        f"| {paper_min:.3f} / {low:.6f} | {shown[f][1]} |")
    return rows


def method_phrase(backend: str, step: float) -> str:
    return f"{backend}, step {step:g} s"


def map_phrase(errors: Mapping[str, float], edge: float = EDGE_MARGIN, bound: float = AGREEMENT_BOUND) -> str:
    """`errors`: largest |simulated - predicted| away from the edge, per swept formulation."""
    agree = all(v <= bound for v in errors.values())
    observed = ", ".join(f"{v:.4f} m for {short(f)}" for f, v in errors.items())
    return (f"away from the pass-through edge (predicted minimum >= {edge:g} m) they "
            f"{'agree' if agree else 'do not agree'} within {bound:g} m (observed {observed})")


def residual_phrase(event_minimum: float | None, fixed_minimum: float, target: float) -> str:
    """Whether the event-located run comes closer to the target than the fixed-step one."""
    if event_minimum is None:
        return "The event-located run was not made (no FMU backend)"
    closer = abs(event_minimum - target) < abs(fixed_minimum - target)
    return "The residual is the fixed step" if closer else "The residual is not the fixed step"


def event_phrase(event_minimum: float | None) -> str:
    if event_minimum is None:
        return "is not run with the python backend"
    return f"gives {event_minimum:.4f} m at F1's omega_min"


def same_trajectory_phrase(difference: float) -> str:
    """`difference`: largest |p(F3) - p(F2)| over every run [m]."""
    if difference <= IDENTICAL:
        return f"the equations give F2 and F3 the same trajectory (max difference {difference:.0e} m)"
    return f"F2 and F3 follow different trajectories (max difference {difference:.2g} m)"


def multiplier_phrase(ratio: tuple[float, float]) -> str:
    """`ratio`: range of F3's multiplier over F2's, row by row."""
    lo, hi = ratio
    if math.isnan(lo):
        return "its multiplier is not recorded"
    if hi - lo > 1e-6:
        return f"its multiplier comes out {lo:.3g} to {hi:.3g} times F2's"
    middle = (lo + hi) / 2
    words = {0.25: "a quarter of F2's", 0.5: "half of F2's", 1.0: "equal to F2's", 2.0: "twice F2's"}
    word = next((w for r, w in words.items() if abs(middle - r) <= 1e-6), f"{middle:.3g} times F2's")
    return f"its multiplier comes out {word}"


def force_phrase(difference: float, scale: float) -> str:
    """`difference`: largest |f_c(F3) - f_c(F2)|; `scale`: F2's peak force."""
    if difference <= IDENTICAL * scale:
        return "the force `A^T lambda` is the same"
    return f"the force `A^T lambda` differs (by up to {difference:.2g} N)"


def marked_phrase(outcomes: Sequence[str]) -> str:
    """`outcomes`: of the claims "F3 twice the force" and "F3 larger distances"."""
    return f"the report marks those claims {' and '.join(sorted({f'*{o}*' for o in outcomes}))}"


def phrases(e: m.Evidence, sweep: SweepResult, event_minimum: float | None, backend: str) -> list[str]:
    """Every phrase README quotes, measured on the reproduction `e`, in README's order."""
    f3_claims = (claim_f3_twice_force(m.peak_force_ratios(e), *m.force_difference(e)),
                 claim_f3_larger_distance(m.position_difference(e), m.min_centroid_gaps(e)))
    minima = {(c.kind, c.formulation, c.zeta): m.min_approach(r) for c, r in e.case_runs(["omega_crit", "omega_min"])}
    omegas = {(f, z): (e.selection(f, z).omega_crit, e.selection(f, z).omega_min) for f in (F1, F2, F3) for z in ZETAS}
    return [
        case_phrase(UNDER, e.run("headon", F1, UNDER).parameters["omega"]),
        onset_phrase(e.headon(m.onset_time, UNDER)),
        deadlock_phrase(m.lateral_excursion(e, F1)[0]),
        turn_phrase({f: y for (f, z), y in m.final_lateral(e, (F2, F3)).items() if z == UNDER}),
        departure_phrase(m.separation_times(e, UNDER), e.headon(m.final_speed, UNDER), m.final_distances(e, UNDER)),
        dissipation_phrase(m.head_on_energies(e)[0]),
        method_phrase(backend, e.step),
        *table_rows(minima, omegas, e.buffer),
        map_phrase(m.regular_errors(sweep)),
        residual_phrase(event_minimum, m.min_approach(e.run("omega_min", F1, UNDER)), e.buffer),
        event_phrase(event_minimum),
        same_trajectory_phrase(m.position_difference(e)),
        multiplier_phrase(m.multiplier_ratio(e)),
        force_phrase(*m.force_difference(e)),
        marked_phrase([c.outcome for c in f3_claims]),
    ]


def readme_numbers_text(quoted: Sequence[str], backend: str, quick: bool) -> str:
    """`readme_numbers.md`: one phrase per line ("- ...", table rows as they are)."""
    note = ("Quick mode: the parameter map is the coarse grid, so its phrase is not the one README quotes "
            "(README quotes the full mode)." if quick else "Full mode, the one README quotes.")
    lines = [TITLE, "", f"Backend `{backend}`. {note} `tests/test_paper_command.py` requires README.md to "
             "contain every phrase below (line breaks aside).", ""]
    return "\n".join(lines + [q if q.startswith("|") else f"- {q}" for q in quoted] + [""])


def read_phrases(text: str) -> list[str]:
    """The phrases of a `readme_numbers.md`, as `readme_numbers_text` wrote them."""
    return [line[2:] if line.startswith("- ") else line for line in text.splitlines()
            if line.startswith(("- ", "|"))]

