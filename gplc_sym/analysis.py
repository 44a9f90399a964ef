"""Analytic parameter selection of Section 4 (eq. 24-26).

An active constraint that starts at g(t_o) = c with rate g'(t_o) > 0 overshoots to
    g_max - c = (g'(t_o) / omega) F(zeta),
so the allowed violation fixes omega. For a head-on approach at closing speed v = 2V with
buffers d = 2r: norm-based rows have g' = 2 d v and violation d^2 - D^2 for a minimum centroid
distance D; component-based rows have g' = v and violation d - D along the approach axis.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .formulations import NORM_BASED


def overshoot_factor(zeta: float) -> float:
    """F(zeta) of eq. 25-26: the peak of the unit-rate oscillator response times omega."""
    if zeta <= 0:
        raise ValueError(f"zeta must be > 0, got {zeta}")
    if zeta < 1:
        s = math.sqrt(1 - zeta ** 2)
        return math.exp(-zeta / s * math.atan(s / zeta))
    if zeta == 1:
        return math.exp(-1)
    s = math.sqrt(zeta ** 2 - 1)
    return math.exp(-zeta / s * math.log(zeta + s))


def g_max(g_dot_onset: float, omega: float, zeta: float, c: float = 0.0) -> float:
    """Peak constraint value after an onset at g = c with rate g_dot_onset (eq. 25-26)."""
    return c + g_dot_onset / omega * overshoot_factor(zeta)


def _rate_and_violation(formulation: str, speed: float, buffer: float, distance: float) -> tuple[float, float]:
    v, d = 2 * speed, 2 * buffer
    if formulation in NORM_BASED:
        return 2 * d * v, d ** 2 - distance ** 2
    return v, d - distance


def omega_for_distance(formulation: str, zeta: float, speed: float, buffer: float, distance: float) -> float:
    """The omega whose overshoot brings a head-on pair exactly to `distance` (and no closer)."""
    rate, violation = _rate_and_violation(formulation, speed, buffer, distance)
    if violation <= 0:
        raise ValueError(f"minimum distance {distance} must be below the buffer sum {2 * buffer}")
    return rate * overshoot_factor(zeta) / violation


def predicted_min_distance(formulation: str, omega: float, zeta: float, speed: float, buffer: float) -> float:
    """Minimum centroid distance (norm) or approach-axis distance (component) of a head-on pair.

    0 when the prediction says the pair would pass through (the overshoot exceeds the buffer).
    """
    rate, _ = _rate_and_violation(formulation, speed, buffer, 0.0)
    overshoot = rate / omega * overshoot_factor(zeta)
    d = 2 * buffer
    if formulation in NORM_BASED:
        return math.sqrt(max(d ** 2 - overshoot, 0.0))
    return max(d - overshoot, 0.0)


@dataclass(frozen=True)
class Selection:
    formulation: str
    zeta: float
    speed: float
    buffer: float
    min_distance: float
    overshoot_factor: float
    omega_crit: float
    omega_min: float

    def as_dict(self) -> dict:
        return asdict(self)


def select(formulation: str, zeta: float, speed: float = 10.0, buffer: float = 6.0,
           min_distance: float | None = None) -> Selection:
    """omega_crit (D = 0) and omega_min (D = min_distance, default r) for a head-on pair."""
    for name, value in (("zeta", zeta), ("speed", speed), ("buffer", buffer)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value}")
    distance = buffer if min_distance is None else min_distance
    if not (math.isfinite(distance) and 0 <= distance < 2 * buffer):
        raise ValueError(f"min-distance must be in [0, {2 * buffer}) (twice the buffer), got {distance}")
    return Selection(formulation, zeta, speed, buffer, distance, overshoot_factor(zeta),
                     omega_for_distance(formulation, zeta, speed, buffer, 0.0),
                     omega_for_distance(formulation, zeta, speed, buffer, distance))
