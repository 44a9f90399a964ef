"""The claims of Section 4, each decided by a measured number.

Every `claim_*` function takes numbers (never runs) and returns the paper's statement, the
outcome, and a finding: a sentence whose wording is chosen by the same numbers that decide the
outcome, so the report can never say "turns right" of a run that turned left. `claims(e)`
measures a reproduction (`measures`) and judges every claim.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from . import measures as m
from .layout import F1, F2, F3, OVER, PAPER_OMEGAS, UNDER, short

REPRODUCED, NOT_REPRODUCED, DIFFERS = "reproduced", "not reproduced", "differs"
OUTCOMES = (REPRODUCED, NOT_REPRODUCED, DIFFERS)
"""`differs`: the paper shows an effect its own equations do not produce in this symmetric case."""

IDENTICAL = 1e-9
"""Relative (forces) or absolute (m, s) difference below which two formulations count as the same:
far above round-off (1e-14) and far below any physical effect."""


@dataclass(frozen=True)
class Claim:
    statement: str  # what the paper says
    outcome: str  # one of OUTCOMES
    finding: str  # what the runs show, in words the measured numbers chose


def verdict(holds: bool) -> str:
    return REPRODUCED if holds else NOT_REPRODUCED


def names(formulations: Sequence[str]) -> str:
    """"F1", "F1 and F2", "F1, F2 and F3"."""
    shorts = [short(f) for f in formulations]
    return shorts[0] if len(shorts) == 1 else f"{', '.join(shorts[:-1])} and {shorts[-1]}"


def per_formulation(values: Mapping[str, float], unit: str, digits: int = 3) -> str:
    return ", ".join(f"{short(f)} {v:.{digits}f}{unit}" for f, v in values.items())


def leaders(values: Mapping[str, float], largest: bool, tie: float) -> list[str]:
    """The formulations within `tie` of the best value (largest or smallest)."""
    best = max(values.values()) if largest else min(values.values())
    return [f for f, v in values.items() if abs(v - best) <= tie]


def lead_sentence(values: Mapping[str, float], largest: bool, tie: float, what: str, unit: str,
                  digits: int = 3) -> str:
    """"F2 and F3 tie for the largest X: ..." or "F1 has the largest X: ..."."""
    first = leaders(values, largest, tie)
    verb = "tie for" if len(first) > 1 else "has"
    return f"{names(first)} {verb} the {'largest' if largest else 'smallest'} {what} ({per_formulation(values, unit, digits)})"


def claim_onset(onsets: Sequence[float], step: float, expected: float = 0.4) -> Claim:
    statement = f"Avoidance starts at t = {expected:g} s (Fig. 1c-d)"
    missing = sum(math.isnan(t) for t in onsets)
    if missing:
        return Claim(statement, NOT_REPRODUCED, f"no row ever becomes active in {missing} of the {len(onsets)} runs")
    lo, hi = min(onsets), max(onsets)
    holds = all(abs(t - expected) <= step / 2 for t in onsets)
    when = f"t = {lo:.3f} s" if lo == hi else f"t = {lo:.3f}-{hi:.3f} s"
    return Claim(statement, verdict(holds), f"avoidance starts at {when} in the {len(onsets)} runs"
                 + ("" if holds else f", not at t = {expected:g} s in every one"))


def claim_deadlock(max_y: float, max_vy: float, runs: int) -> Claim:
    stays = max_y <= IDENTICAL
    return Claim("F1 cannot resolve the deadlock: the robots never leave the x axis (Fig. 1a, 1f, 1h)", verdict(stays),
                 f"F1 {'stays on' if stays else 'leaves'} the x axis: max |y| = {max_y:.1e} m, "
                 f"max |v_y| = {max_vy:.1e} m/s over the {runs} F1 runs")


def turn_direction(y1: float, y2: float) -> str:
    """How a head-on pair turned, from the final y of robot 1 (came from x < 0) and robot 2.

    Robot 1 moves along +x, so its right is -y; robot 2 moves along -x, its right is +y.
    """
    if abs(y1) <= IDENTICAL and abs(y2) <= IDENTICAL:
        return "stay on the x axis"
    if y1 < 0 < y2:
        return "turn right"
    if y2 < 0 < y1:
        return "turn left"
    return "end on the same side"


def claim_turn_right(finals: Mapping[tuple[str, float], tuple[float, float]]) -> Claim:
    directions = {key: turn_direction(*y) for key, y in finals.items()}
    holds = all(d == "turn right" for d in directions.values())
    distinct = sorted(set(directions.values()))
    summary = (f"in every F2 and F3 head-on run both robots {distinct[0]}" if len(distinct) == 1
               else "the robots do not turn the same way in every run")
    shown = "; ".join(f"{short(f)} ζ={z:g}: {y[0]:.2f} / {y[1]:.2f} m ({directions[(f, z)]})"
                      for (f, z), y in finals.items())
    return Claim("F2 and F3 resolve it by both robots turning right: robot 1 (from x = -10) ends at y < 0 "
                 "(Fig. 1a, 4a)", verdict(holds), f"{summary}; final y of robot 1 / robot 2: {shown}")


def claim_departure_distance(final: Mapping[str, float]) -> Claim:
    return Claim("ζ = 0.5: F2 achieves the largest departure distance in the same time frame (Fig. 1a)",
                 verdict(F2 in leaders(final, True, IDENTICAL)),
                 lead_sentence(final, True, IDENTICAL, "centroid distance at t = 4 s", " m"))


def claim_final_speed(speed: Mapping[str, float]) -> Claim:
    return Claim("ζ = 0.5: F2 leaves with the largest constant speed (Fig. 1g)",
                 verdict(F2 in leaders(speed, True, IDENTICAL)),
                 lead_sentence(speed, True, IDENTICAL, "speed of robot 1 at t = 4 s", " m/s"))


def claim_constant_velocity(change: Mapping[str, float]) -> Claim:
    """`change`: largest velocity change after the buffers separate (nan: they never do)."""
    never = [f for f, v in change.items() if math.isnan(v)]
    constant = [f for f, v in change.items() if v <= IDENTICAL]
    moving = [f for f, v in change.items() if v > IDENTICAL]
    parts = ([f"{names(constant)} keep a constant velocity once the buffers separate"] if constant else []) \
        + ([f"{names(moving)} still change velocity after the buffers separate"] if moving else []) \
        + ([f"in {names(never)} the buffers never separate"] if never else [])
    return Claim("ζ = 0.5: after the buffers separate the robots move at constant velocity (Fig. 1g-h)",
                 verdict(not never and not moving),
                 f"{'; '.join(parts)} (max velocity change after separation: {per_formulation(change, ' m/s', 1)})")


def _separations(t: Mapping[str, float | None]) -> str:
    return ", ".join(f"{short(f)} {'never' if v is None else f'{v:.3f} s'}" for f, v in t.items())


def _relative(gain: float, other: str) -> str:
    """"0.605 s before F1", "0.100 s after F1" or "at the same time as F1"."""
    if abs(gain) <= IDENTICAL:
        return f"at the same time as {other}"
    return f"{abs(gain):.3f} s {'before' if gain > 0 else 'after'} {other}"


def claim_faster_avoidance(t: Mapping[str, float | None], margin: float = 0.6) -> Claim:
    """`t`: time the buffers separate per formulation (None: never)."""
    statement = f"ζ = 0.5: F2 and F3 complete avoidance more than {margin:g} s before F1"
    never = [f for f, v in t.items() if v is None]
    if never:
        return Claim(statement, NOT_REPRODUCED, f"in {names(never)} the buffers never separate ({_separations(t)})")
    gains = {f: t[F1] - t[f] for f in (F2, F3)}
    finish = ", ".join(f"{short(f)} finishes {_relative(g, 'F1')}" for f, g in gains.items())
    return Claim(statement, verdict(min(gains.values()) > margin),
                 f"{finish} (time the buffers separate, no active row: {_separations(t)})")


def claim_f3_faster_response(t2: float | None, t3: float | None) -> Claim:
    statement = "ζ = 0.5: F3 responds slightly faster than F2 (Fig. 1)"
    shown = _separations({F2: t2, F3: t3})
    if t2 is None or t3 is None:
        return Claim(statement, NOT_REPRODUCED, f"the buffers do not separate in both ({shown})")
    gain = t2 - t3
    outcome = DIFFERS if abs(gain) <= IDENTICAL else verdict(gain > 0)
    return Claim(statement, outcome, f"F3's buffers separate {_relative(gain, 'F2')} ({shown})")


def claim_f3_twice_force(ratios: Mapping[float, float], difference: float, f2_peak: float) -> Claim:
    """`difference`: largest |f_c(F3) - f_c(F2)|; `f2_peak`: the scale it is compared with."""
    identical = difference <= IDENTICAL * f2_peak
    shown = ", ".join(f"ζ={z:g}: {v:.6f}" for z, v in ratios.items())
    twice = all(1.5 <= v <= 2.5 for v in ratios.values())
    if identical:
        finding = (f"F3's control force is F2's at every sample (max |f_c(F3) - f_c(F2)| = {difference:.1e} N; "
                   f"peak ratio F3 / F2 {shown}): the doubled partitioned row is compensated by the multiplier")
    else:
        finding = (f"F3's peak control force is {'about' if twice else 'not about'} twice F2's (ratio F3 / F2 "
                   f"{shown}; max |f_c(F3) - f_c(F2)| = {difference:.1e} N)")
    return Claim("F3 has about twice the peak control force of F2, at the same peak time (Fig. 1c, 4c)",
                 DIFFERS if identical else verdict(twice), finding)


def claim_f3_larger_distance(difference: float, gaps: Mapping[tuple[str, float], float]) -> Claim:
    """`difference`: largest |p(F3) - p(F2)|; `gaps`: F3's minimum centroid distance minus F2's per run."""
    statement = "F3 attains larger pairwise distances than F2 (Fig. 1e-f, Fig. 3)"
    if difference <= IDENTICAL:
        return Claim(statement, DIFFERS, f"F3's trajectories are F2's: max |p(F3) - p(F2)| = {difference:.1e} m "
                     "over the head-on, ω_crit and ω_min runs at both ζ")
    larger = sum(g > 0 for g in gaps.values())
    return Claim(statement, verdict(larger == len(gaps)),
                 f"F3 keeps a larger minimum centroid distance than F2 in {larger} of {len(gaps)} runs "
                 f"(max |p(F3) - p(F2)| = {difference:.2g} m; smallest gap {min(gaps.values()):+.4f} m)")


def claim_f1_smallest_distance(closest: Mapping[str, float]) -> Claim:
    return Claim("ζ = 0.5: F1 comes closest (smallest relative distance, Fig. 1e-f)",
                 verdict(F1 in leaders(closest, False, IDENTICAL)),
                 lead_sentence(closest, False, IDENTICAL, "minimum centroid distance", " m"))


def claim_f2_least_force(force: Mapping[str, float], work: Mapping[str, float]) -> Claim:
    """`work`: dissipated energy -E(4 s) per formulation."""
    least = F2 in leaders(force, False, 1e-6) and F2 in leaders(work, False, 1e-6)
    return Claim("ζ = 0.5: F2 needs the least peak control force and the least work", verdict(least),
                 f"{lead_sentence(force, False, 1e-6, 'peak |f_c|', ' N', 1)}; "
                 f"{lead_sentence(work, False, 1e-6, 'dissipated work -E(4 s)', ' J', 1)}")


def claim_dissipation(largest_energy: float, largest_speed_change: float) -> Claim:
    """The largest final energy and speed change over the head-on runs: both < 0 when all dissipate."""
    energy = (f"every head-on run ends with negative control work (largest E(4 s) = {largest_energy:.1f} J)"
              if largest_energy < 0 else f"a head-on run ends with E(4 s) = {largest_energy:.1f} J ≥ 0")
    speed = (f"robot 1 leaves every run slower than it came (largest speed change {largest_speed_change:+.2f} m/s)"
             if largest_speed_change < 0 else
             f"robot 1 leaves a run no slower than it came (speed change {largest_speed_change:+.2f} m/s)")
    return Claim("Every formulation dissipates energy; the robots leave slower than they came (Fig. 1b, 4b)",
                 verdict(largest_energy < 0 and largest_speed_change < 0), f"{energy}; {speed}")


def claim_energy_oscillates(rise: Mapping[str, float]) -> Claim:
    """`rise`: largest increase of the energy between two samples, per formulation."""
    rising = [f for f, v in rise.items() if v > 0]
    flat = [f for f, v in rise.items() if v <= 0]
    parts = ([f"the energy rises at times in {names(rising)}"] if rising else []) \
        + ([f"it never rises in {names(flat)}"] if flat else [])
    return Claim("ζ = 0.5: the energy oscillates (rises at times) with the underdamped g (Fig. 1b)", verdict(not flat),
                 f"{'; '.join(parts)} (largest rise between two samples: {per_formulation(rise, ' J', 2)})")


def claim_no_detach(lowest: Mapping[str, int]) -> Claim:
    """`lowest`: fewest active rows from the onset to the end, per formulation."""
    detached = [f for f, n in lowest.items() if n == 0]
    held = [f for f, n in lowest.items() if n > 0]
    parts = ([f"the buffers stay in contact to t = 4 s in {names(held)}"] if held else []) \
        + ([f"they detach in {names(detached)}"] if detached else [])
    return Claim("ζ = 1.1: the buffers never detach by t = 4 s (Section 4.2)", verdict(not detached),
                 f"{'; '.join(parts)} (fewest active rows from the onset: "
                 f"{', '.join(f'{short(f)} {n}' for f, n in lowest.items())})")


def claim_same_energy(energy: Mapping[str, float], within: float = 0.1) -> Claim:
    spread = (max(energy.values()) - min(energy.values())) / max(abs(v) for v in energy.values())
    agree = spread <= within
    return Claim("ζ = 1.1: all formulations dissipate almost the same energy (Fig. 4b)", verdict(agree),
                 f"the final energies {'agree within' if agree else 'spread over'} {100 * spread:.1f} % of the "
                 f"largest (criterion {100 * within:g} %; E(4 s): {per_formulation(energy, ' J', 1)})")


def claim_overdamped_departure(final: Mapping[str, float]) -> Claim:
    words = ", ".join(f"{short(f)} ends {'farther apart than' if final[f] > final[F1] else 'no farther apart than'} F1"
                      for f in (F2, F3))
    return Claim("ζ = 1.1: F2 and F3 depart farther than F1 (Fig. 4)", verdict(min(final[F2], final[F3]) > final[F1]),
                 f"{words} (centroid distance at t = 4 s: {per_formulation(final, ' m')})")


def claim_table(gaps: Mapping[tuple[str, float, str], float], tolerance: float = 1e-3) -> Claim:
    """`gaps`: analytic minus paper omega per (formulation, zeta, quantity)."""
    (f, z, kind), gap = max(gaps.items(), key=lambda item: abs(item[1]))
    match = abs(gap) <= tolerance
    return Claim("The analytic ω_crit and ω_min of eq. 25-26 are the paper's", verdict(match),
                 f"the analytic values {'match' if match else 'differ from'} the paper's "
                 f"{'to within' if match else 'by up to'} {abs(gap):.1e} rad/s ({short(f)} ζ={z:g} {kind}; "
                 "criterion: one unit of the paper's third decimal)")


def claim_omega_crit(closest: Mapping[tuple[str, float], float], bound: float = 0.5) -> Claim:
    far = [(f, z) for (f, z), v in closest.items() if v >= bound]
    shown = "; ".join(f"{short(f)} ζ={z:g}: {v:.3f} m" for (f, z), v in closest.items())
    summary = (f"at ω_crit every minimum comes within {bound:g} m of 0" if not far else
               f"at ω_crit the minimum stays {bound:g} m or more from 0 in "
               + ", ".join(f"{short(f)} ζ={z:g}" for f, z in far))
    return Claim("At ω_crit the distance (F1) or x distance (F2, F3) comes close to 0 (Fig. 2a, 3a, 5a, 6a)",
                 verdict(not far), f"{summary} (minimum: {shown})")


def claim_omega_min(closest: Mapping[tuple[str, float], float], target: float, tolerance: float = 0.05) -> Claim:
    worst = max(abs(v - target) for v in closest.values())
    near = worst <= tolerance
    shown = "; ".join(f"{short(f)} ζ={z:g}: {v:.4f} m" for (f, z), v in closest.items())
    return Claim(f"At ω_min the minimum distance is {target:g} m (Fig. 2b, 3b, 5b, 6b)", verdict(near),
                 f"at ω_min every minimum is {'within' if near else 'not within'} {tolerance:g} m of {target:g} m "
                 f"(largest deviation {worst:.4f} m; minimum: {shown})")


def claim_coincidence(pairs: Mapping[float, tuple[float, float]]) -> Claim:
    """`pairs`: (omega_min of F2, omega_crit of F1) per zeta."""
    apart = [z for z, (a, b) in pairs.items() if not math.isclose(a, b, rel_tol=1e-12)]
    summary = ("ω_min of F2 equals ω_crit of F1 at every ζ" if not apart else
               "ω_min of F2 differs from ω_crit of F1 at " + ", ".join(f"ζ={z:g}" for z in apart))
    return Claim("ω_min of F2 coincides with ω_crit of F1 (Section 4.2)", verdict(not apart),
                 f"{summary} ({'; '.join(f'ζ={z:g}: {a:.6f} vs {b:.6f} rad/s' for z, (a, b) in pairs.items())})")


def claims(e: m.Evidence) -> list[Claim]:
    """Every claim of Section 4, measured on the reproduction `e`, in the report's order."""
    separations = m.separation_times(e, UNDER)
    return [
        claim_onset(m.onsets(e), e.step),
        claim_deadlock(*m.lateral_excursion(e, F1)),
        claim_turn_right(m.final_lateral(e, (F2, F3))),
        claim_departure_distance(m.final_distances(e, UNDER)),
        claim_final_speed(e.headon(m.final_speed, UNDER)),
        claim_constant_velocity(e.headon(m.velocity_change_after_separation, UNDER)),
        claim_faster_avoidance(separations),
        claim_f3_faster_response(separations[F2], separations[F3]),
        claim_f3_twice_force(m.peak_force_ratios(e), *m.force_difference(e)),
        claim_f3_larger_distance(m.position_difference(e), m.min_centroid_gaps(e)),
        claim_f1_smallest_distance(e.headon(lambda r: float(m.pair_distance(r).min()), UNDER)),
        claim_f2_least_force(e.headon(m.peak_force, UNDER), e.headon(lambda r: -float(r.energy[-1]), UNDER)),
        claim_dissipation(*m.head_on_energies(e)),
        claim_energy_oscillates(e.headon(m.largest_energy_rise, UNDER)),
        claim_no_detach(m.fewest_active(e, OVER)),
        claim_same_energy(m.final_energies(e, OVER)),
        claim_overdamped_departure(m.final_distances(e, OVER)),
        claim_table(m.table_gaps(e, PAPER_OMEGAS)),
        claim_omega_crit(m.analytic_minima(e, "omega_crit")),
        claim_omega_min(m.analytic_minima(e, "omega_min"), e.buffer),
        claim_coincidence(m.coincidences(e)),
    ]

