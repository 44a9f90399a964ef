"""The record of a run: one block-of-samples type for every backend, the writer and the reader.

A run samples the same quantities whatever produced it (the Python RK4 reference, an FMU, a
controller + plant co-simulation) and whatever the system is (planar agents or a System of
the user's): coordinates q, velocities qd, the control force f_c and the applied force f per
coordinate, the energy, counts and flags, and per candidate row its value, multiplier and
activity. `FIELDS` names them once, with dtype and unit; `Layout` says how the coordinates
of a run map to datasets of the result file (agents: `position` (n, N, 2); a System: `q`
(n, nq)). Nothing else in the project lists these names.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Iterable

import numpy as np


@dataclass(frozen=True)
class Field:
    """One recorded quantity. `width`: "" one value per sample, "coord" one per coordinate,
    "row" one per candidate constraint row. `unit` None: the layout decides (coordinates of a
    user's System have no known unit)."""

    name: str
    dtype: type
    unit: str | None
    width: str
    meaning: str


FIELDS: tuple[Field, ...] = (
    Field("time", np.float64, "s", "", "sample times, 0 to duration"),
    Field("q", np.float64, None, "coord", "coordinates"),
    Field("qd", np.float64, None, "coord", "velocities"),
    Field("control_force", np.float64, None, "coord", "control force f_c = -A^T lambda, at the sample time"),
    Field("applied_force", np.float64, None, "coord", "applied force f (navigation, disturbance), at the sample time"),
    Field("energy", np.float64, "J", "", "work of the control forces since t = 0"),
    Field("active_count", np.int32, "1", "", "active constraint rows at the sample time"),
    Field("regularized", np.uint8, "1", "", "1 if any evaluation of the law since the previous sample regularized"),
    Field("dropped_count", np.int32, "1", "", "overlapping neighbours left out by max_neighbours"),
    Field("value", np.float64, None, "row", "constraint value g of each candidate row"),
    Field("multiplier", np.float64, None, "row", "multiplier lambda of each row (0 when inactive)"),
    Field("active", np.uint8, "1", "row", "1 when the row is active"),
)
BY_NAME = {f.name: f for f in FIELDS}
ROW_FIELDS = tuple(f.name for f in FIELDS if f.width == "row")
OPTIONAL_IN_VERSION_1 = ("applied_force", "regularized", "dropped_count")
"""Fields a format_version 1 file does not have; read back as None."""


SAMPLES_PER_BLOCK = 256
VALUES_PER_BLOCK = 1 << 20


def block_samples(n: int) -> int:
    """Samples per block a backend hands to the result writer, for a law of n coordinates.

    SAMPLES_PER_BLOCK, fewer for wide samples: a block (held as Python rows or arrays until it is
    written) stays near VALUES_PER_BLOCK values whatever N, so a run's memory is a few blocks,
    not its duration (10 000 robots: 13 samples a block, ~35 MB as fmpy's rows of floats).
    """
    return max(1, min(SAMPLES_PER_BLOCK, VALUES_PER_BLOCK // (4 * max(n, 1))))


@dataclass
class Samples:
    """A block of k consecutive samples (leading axis: sample); fields as FIELDS describes.

    Coordinates are flat: an agent run has q = [x_0, y_0, x_1, y_1, ...]. The row fields have
    width 0 when the run does not record its constraints.
    """

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    control_force: np.ndarray
    applied_force: np.ndarray | None
    energy: np.ndarray
    active_count: np.ndarray
    regularized: np.ndarray | None
    dropped_count: np.ndarray | None
    value: np.ndarray
    multiplier: np.ndarray
    active: np.ndarray

    def __len__(self) -> int:
        return len(self.time)

    @staticmethod
    def concatenate(blocks: Iterable["Samples"]) -> "Samples":
        blocks = list(blocks)
        if not blocks:
            raise ValueError("no sample blocks to concatenate")
        return Samples(**{f.name: _concat([getattr(b, f.name) for b in blocks]) for f in fields(Samples)})

    def typed(self) -> "Samples":
        """The same block with every field as a numpy array of its record dtype."""
        return replace(self, **{f.name: None if getattr(self, f.name) is None
                                else np.asarray(getattr(self, f.name), dtype=f.dtype) for f in FIELDS})

    def without_rows(self) -> "Samples":
        """The block with its per-row fields dropped (a run that does not record constraints)."""
        empty = np.zeros((len(self), 0))
        return replace(self, value=empty, multiplier=empty, active=empty.astype(np.uint8))


def _concat(parts: list):
    return None if any(p is None for p in parts) else np.concatenate(parts)


@dataclass(frozen=True)
class Layout:
    """How a run's coordinates map to result-file datasets.

    Agents (`n_agents` set): q is [x_0, y_0, ...] and is stored as `position` (n, N, 2), qd as
    `velocity`, forces as (n, N, 2), in metres, m/s and newtons. A System (`n_agents` None):
    `q`, `qd` and the forces as (n, nq), units unknown.
    """

    n_coordinates: int
    n_agents: int | None = None

    @staticmethod
    def agents(n_agents: int) -> "Layout":
        return Layout(2 * n_agents, n_agents)

    @property
    def is_agents(self) -> bool:
        return self.n_agents is not None

    def dataset(self, field: Field) -> str:
        """The dataset name of a field in the result file."""
        if field.width == "row":
            return f"constraints/{field.name}"
        if self.is_agents and field.name in ("q", "qd"):
            return {"q": "position", "qd": "velocity"}[field.name]
        return field.name

    def row_shape(self, field: Field, n_rows: int) -> tuple[int, ...]:
        """The shape of one sample of `field` in the file."""
        if field.width == "coord":
            return (self.n_agents, 2) if self.is_agents else (self.n_coordinates,)
        return (n_rows,) if field.width == "row" else ()

    def coordinate_label(self, index: int) -> str:
        """Who coordinate `index` belongs to, for messages: "agent 3 (y)" or "q[3]"."""
        return f"agent {index // 2} ({'xy'[index % 2]})" if self.is_agents else f"q[{index}]"

    def unit(self, field: Field, row_unit: str = "") -> str:
        if field.unit is not None:
            return field.unit
        if field.width == "row":
            return row_unit
        if not self.is_agents:
            return ""
        return {"q": "m", "qd": "m/s"}.get(field.name, "N")
