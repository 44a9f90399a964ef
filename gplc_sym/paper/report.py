"""The text of `report.md`: tables, the claims checklist and the parameter map, from measures.

Every sentence that states an outcome is built by a small function of the number that decides
it (`bound_sentence`, `overlap_sentence`, ...), so the wording follows the runs; the prose in
between only explains the method.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..formulations import NORM_BASED
from ..sweep import AGREEMENT_BOUND, EDGE_MARGIN, SweepResult, first_minimum
from . import measures as m
from .claims import DIFFERS, IDENTICAL, OUTCOMES, REPRODUCED, Claim, claims
from .layout import F1, PAPER_FORMULATIONS, UNDER, ZETAS, paper_omegas


def analytic_table(e: m.Evidence) -> list[str]:
    rows = ["| formulation | ζ | quantity | paper [rad/s] | analytic [rad/s] | target distance [m] "
            "| simulated minimum [m] | run |", "|---|---|---|---|---|---|---|---|"]
    for zeta in ZETAS:
        for formulation in PAPER_FORMULATIONS:
            selection = e.selection(formulation, zeta)
            paper = paper_omegas(formulation, zeta)
            for kind, omega, target, value in (("omega_crit", selection.omega_crit, 0.0, paper[0]),
                                               ("omega_min", selection.omega_min, selection.min_distance, paper[1])):
                case = e.layout.case(kind, formulation, zeta)
                rows.append(f"| {formulation} | {zeta:g} | {kind} | {value:.3f} | {omega:.6f} | {target:g} "
                            f"| {m.min_approach(e.runs[case]):.4f} | {case.file} |")
    return rows


def run_table(e: m.Evidence) -> list[str]:
    rows = ["| case | formulation | ζ | ω [rad/s] | onset [s] | min centroid distance [m] | min x distance [m] "
            "| final energy [J] | buffers separate [s] | centroid distance at end [m] | peak force [N] | run |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for case, run in e.runs.items():
        s = m.Summary.of(run)
        separation = "never" if s.separation is None else f"{s.separation:.3f}"
        rows.append(f"| {case.kind} | {case.formulation} | {case.zeta:g} | {case.omega:.6f} | {s.onset:.3f} "
                    f"| {s.min_centroid:.4f} | {s.min_x:.4f} | {s.final_energy:.2f} | {separation} "
                    f"| {s.final_distance:.4f} | {s.peak_force:.1f} | {case.file} |")
    return rows


def claims_section(checked: Sequence[Claim]) -> list[str]:
    """The count per outcome and one checklist line per claim: statement, then the finding."""
    counts = {o: sum(c.outcome == o for c in checked) for o in OUTCOMES}
    lines = [f"{counts['reproduced']} reproduced, {counts['not reproduced']} not reproduced, "
             f"{counts['differs']} differ.", ""]
    return lines + [f"- [{'x' if c.outcome == REPRODUCED else ' '}] **{c.outcome}**: {c.statement}. "
                    f"Measured: {c.finding}." for c in checked]


def f2_f3_note(difference: float, outcomes: Sequence[str]) -> str:
    """Whether F2 and F3 coincide, from their largest position difference [m]."""
    differing = sum(o == DIFFERS for o in outcomes)
    if difference <= IDENTICAL:
        return (f"Formulations 2 and 3 follow the same trajectories in this symmetric case (max |p(F3) - p(F2)| = "
                f"{difference:.1e} m; SPEC 2, reproduction note): the paper's figures show differences its "
                f"equations do not produce; {differing} claim(s) that rest on them are marked *differs*.")
    return (f"Formulations 2 and 3 follow different trajectories in these runs (max |p(F3) - p(F2)| = "
            f"{difference:.2g} m); {differing} claim(s) are marked *differs*.")


def sweep_error_lines(sweep: SweepResult) -> list[str]:
    lines = []
    for k, formulation in enumerate(sweep.formulations):
        regular, error = sweep.regular[k], sweep.error[k]
        inside = f"{np.abs(error[regular]).max():.4f}" if regular.any() else "n/a"
        outside = f"{np.abs(error[~regular]).max():.4f}" if (~regular).any() else "n/a"
        spread = (f"error range {error[regular].min():+.4f} to {error[regular].max():+.4f} m" if regular.any()
                  else "no point")
        lines.append(f"- {formulation}: max |error| {inside} m over {int(regular.sum())} points ({spread}); "
                     f"at or past the edge ({int((~regular).sum())} points) up to {outside} m")
    return lines


def bound_sentence(errors: Mapping[str, float], bound: float = AGREEMENT_BOUND) -> str:
    """`errors`: largest |simulated - predicted| away from the edge per formulation (nan: no point)."""
    over = [f for f, v in errors.items() if not v <= bound]
    if not over:
        return f"Bound holds away from the edge: every formulation agrees within {bound:g} m."
    return ("Bound VIOLATED away from the edge: "
            + ", ".join(f"{f} {errors[f]:.4f} m" for f in over) + f" exceed {bound:g} m.")


def edge_sentence(formulation: str, predicted_at_worst: float, edge: float = EDGE_MARGIN) -> str:
    """Where the largest error of a norm-based formulation lies, from the prediction at that point."""
    if math.isnan(predicted_at_worst):
        return f"{formulation} has no point away from the edge."
    if predicted_at_worst < edge + 1.0:
        return (f"The largest {formulation} error away from the edge is just above it (predicted minimum "
                f"{predicted_at_worst:.2f} m), as D = sqrt(d² - overshoot) amplifies an error in g by 1/(2D).")
    return (f"The largest {formulation} error away from the edge is at a predicted minimum of "
            f"{predicted_at_worst:.2f} m, not just above the edge.")


def overlap_sentence(order: Sequence[tuple[str, float, float | None]]) -> list[str]:
    """Whether the y overlap outlasts the x minimum in each F2 run: (label, x minimum time, overlap end)."""
    early = [label for label, t_min, t_end in order if t_end is not None and t_end <= t_min]
    head = ("The F2 runs agree: in each the x distance is smallest before the y overlap ends:" if not early else
            f"The F2 runs do not all agree: the y overlap ends before the x minimum in {', '.join(early)}:")
    return [head, ""] + [f"- {label}: x distance minimum at t = {t_min:.3f} s, overlap ends "
                         f"{'never' if t_end is None else f'at t = {t_end:.3f} s'}" for label, t_min, t_end in order]


def cross_check_line(formulation: str, zeta: float, swept: float, run: float) -> str:
    agreement = "equal" if abs(swept - run) <= IDENTICAL else f"differ by {abs(swept - run):.2g} m"
    return f"- {formulation} ζ={zeta:g}: sweep {swept:.6f} m, run {run:.6f} m ({agreement})"


def event_sentence(event_minimum: float | None, fixed_minimum: float, target: float) -> str:
    """The fixed-step residual against an event-located run of F1 at omega_min (None: not run)."""
    if event_minimum is None:
        return "The event-located run (fmu-me) is made only with an FMU backend; this reproduction has none."
    closer = abs(event_minimum - target) < abs(fixed_minimum - target)
    return (f"With the switch located by the solver (fmu-me), F1's ω_min run at ζ = {UNDER:g} comes to "
            f"{event_minimum:.4f} m against {fixed_minimum:.4f} m with the fixed step (target {target:g} m): "
            + ("the event location removes most of the residual, which is the fixed step's." if closer else
               "the event location does not come closer, so the residual is not the fixed step's."))


def sweep_section(e: m.Evidence, sweep: SweepResult, event_minimum: float | None) -> list[str]:
    """How well eq. 25-26 predict the simulated minimum, where they are not meant to, and a check
    that the sweep's runs are the run files' runs."""
    lines = [f"Grid: {len(sweep.omega)} ω in [{sweep.omega[0]:g}, {sweep.omega[-1]:g}] rad/s x {len(sweep.zeta)} ζ "
             f"in [{sweep.zeta[0]:g}, {sweep.zeta[-1]:g}], formulations {', '.join(sweep.formulations)}, "
             f"backend {sweep.backend}. Each run stops when the approach distance rises again after the onset "
             "(a run that does not reach its minimum within the scenario's duration is an error).", "",
             f"Away from the pass-through edge (predicted minimum ≥ {EDGE_MARGIN:g} m) the stated bound is "
             f"|simulated - predicted| ≤ {AGREEMENT_BOUND:g} m:", "", *sweep_error_lines(sweep), "",
             bound_sentence(m.regular_errors(sweep)), "",
             event_sentence(event_minimum, m.min_approach(e.run("omega_min", F1, UNDER)), e.buffer), "",
             "At or below ω_crit the prediction is 0 (the pair passes through) and is not meant to hold: the "
             "component-based x distance crosses zero between two samples, so its simulated minimum is a "
             "sampling residue; for the norm-based row the Jacobian -2Δp vanishes as the centroids meet, so "
             "keeping g on its oscillator would need g' = -2 s s' finite as s -> 0 and the force grows "
             "without bound."]
    lines += [edge_sentence(f, m.worst_regular_point(sweep, f)) for f in sweep.formulations if f in NORM_BASED]
    lines += ["", "The other edge, the y overlap ending before the x peak, is not expected here: with the same "
              "ω and ζ on both axes the y overlap ends at ω_d t = π - φ, after the x peak at ω_d t = φ < π/2 "
              "(φ = atan(sqrt(1-ζ²)/ζ); for ζ ≥ 1 it never ends).",
              *overlap_sentence([(f"{c.kind} ζ={c.zeta:g}", t_min, t_end) for c, t_min, t_end in m.overlap_order(e)]),
              "", "Cross-check, sweep point vs run file at the head-on ω (same step, same backend):", ""]
    for zeta in ZETAS:
        for formulation in sweep.formulations:
            run = e.run("headon", formulation, zeta)
            swept = m.sweep_at(sweep, formulation, zeta, run.parameters["omega"])
            if swept is not None:
                lines.append(cross_check_line(formulation, zeta, swept, first_minimum([run], formulation)))
    return lines


def report_text(e: m.Evidence, sweep: SweepResult, phases: Mapping[str, float], backend: str, quick: bool,
                event_minimum: float | None) -> str:
    """The reproduction report: tables and claims computed from the run files and the sweep."""
    checked = claims(e)
    out = e.layout.out
    lines = ["# Reproduction of Section 4 (head-on collision of two robots)", "",
             f"Backend `{backend}`{', quick mode' if quick else ''}; scenario `experiments/paper/headon.toml` "
             f"(step {e.step:g} s). Every number below is computed from the run files in `runs/` and "
             f"`{e.layout.sweep_data.relative_to(out)}`.", "",
             "Wall time: " + ", ".join(f"{k} {v:.1f} s" for k, v in phases.items())
             + f"; total {sum(phases.values()):.1f} s.", "",
             "## Analytic parameter selection (eq. 24-26)", "",
             "Simulated minimum: centroid distance for F1, x distance for F2 and F3, from the run at that ω.", "",
             *analytic_table(e), "", "## Runs", "", *run_table(e), "",
             "## Claims of Section 4", "", *claims_section(checked), "",
             f2_f3_note(m.position_difference(e), [c.outcome for c in checked]), "",
             "## Parameter map: simulated vs predicted minimum distance", "", *sweep_section(e, sweep, event_minimum),
             "", "## Files", "", *[f"- `{p.relative_to(out)}`" for p in e.layout.figures()],
             *[f"- `{e.layout.animation(f).relative_to(out)}`" for f in PAPER_FORMULATIONS],
             *[f"- `{p.relative_to(out)}`" for p in e.layout.sweep_maps],
             f"- `{e.layout.readme_numbers.relative_to(out)}`", ""]
    return "\n".join(lines)

