"""Analytic parameter selection of Section 4 (eq. 24-26).

An active constraint that starts at g(t_o) = c with rate g'(t_o) > 0 overshoots to
    g_max - c = (g'(t_o) / omega) F(zeta),
so the allowed violation fixes omega. For a head-on approach at closing speed v = 2V with
buffers d = 2r: norm-based rows have g' = 2 d v and violation d^2 - D^2 for a minimum centroid
distance D; component-based rows have g' = v and violation d - D along the approach axis.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from .formulations import NORM_BASED

LARGE_ZETA = 1e150
"""Above it zeta**2 nears overflow, and sqrt(zeta^2 - 1) = zeta to double precision: F = 1 / (2 zeta)."""


class SelectionInputError(ValueError):
    """Inputs of :func:`select` without a usable answer; ``inputs`` names the ones to blame.

    The names are select's parameter names (``zeta``, ``speed``, ``buffer``, ``min_distance``),
    so a command line can map them to its own option names.
    """

    def __init__(self, message: str, inputs: Sequence[str]):
        super().__init__(message)
        self.inputs = tuple(inputs)


def overshoot_factor(zeta: float) -> float:
    """F(zeta) of eq. 25-26: the peak of the unit-rate oscillator response times omega.

    Defined for every zeta > 0; for a huge zeta it underflows towards 0 (a subnormal or 0.0),
    which :func:`select` reports as unusable.
    """
    if zeta <= 0:
        raise ValueError(f"zeta must be > 0, got {zeta}")
    if zeta < 1:
        s = math.sqrt(1 - zeta ** 2)
        return math.exp(-zeta / s * math.atan(s / zeta))
    if zeta == 1:
        return math.exp(-1)
    if zeta > LARGE_ZETA:
        return 0.5 / zeta
    s = math.sqrt(zeta ** 2 - 1)
    return math.exp(-zeta / s * math.log(zeta + s))


def g_max(g_dot_onset: float, omega: float, zeta: float, c: float = 0.0) -> float:
    """Peak constraint value after an onset at g = c with rate g_dot_onset (eq. 25-26)."""
    return c + g_dot_onset / omega * overshoot_factor(zeta)


def _rate_and_violation(formulation: str, speed: float, buffer: float, distance: float) -> tuple[float, float]:
    v, d = 2 * speed, 2 * buffer
    if formulation in NORM_BASED:
        return 2 * d * v, d * d - distance * distance  # products: inf on overflow, where ** raises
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
    """omega_crit (D = 0) and omega_min (D = min_distance, default r) for a head-on pair.

    Raises :class:`SelectionInputError` for inputs out of range and for inputs whose answer
    (or a quantity on the way to it) is not a finite, normal double: 1e308 is a float, but an
    omega computed from it would be inf or 0 and mean nothing.
    """
    for name, value in (("zeta", zeta), ("speed", speed), ("buffer", buffer)):
        if not (math.isfinite(value) and value > 0):
            raise SelectionInputError(f"{name} must be a finite number > 0, got {value}", (name,))
    distance = buffer if min_distance is None else min_distance
    if not (math.isfinite(distance) and 0 <= distance < 2 * buffer):
        raise SelectionInputError(f"min-distance must be in [0, {2 * buffer:g}) (twice the buffer), got {distance}",
                                  ("min_distance",))
    factor = _usable(overshoot_factor(zeta), "F(zeta)", ("zeta",))
    geometry = ("speed", "buffer") if formulation in NORM_BASED else ("speed",)
    everything = ("zeta", "speed", "buffer") + (() if min_distance is None else ("min_distance",))
    omegas = []
    for target in (0.0, distance):
        rate, violation = _rate_and_violation(formulation, speed, buffer, target)
        _usable(rate, "the onset rate g'(t_o)", geometry)
        _usable(violation, "the allowed violation", ("buffer",) if min_distance is None else ("buffer", "min_distance"))
        omegas.append(_usable(rate * factor / violation, "omega", everything))
    return Selection(formulation, zeta, speed, buffer, distance, factor, *omegas)


def _usable(value: float, what: str, inputs: Sequence[str]) -> float:
    """``value`` if it is finite and a normal double > 0, else the inputs that made it are to blame."""
    if not (math.isfinite(value) and value >= sys.float_info.min):
        raise SelectionInputError(f"{what} = {value:.6g} is not a finite positive double "
                                  f"(out of the range of the computation)", inputs)
    return value
