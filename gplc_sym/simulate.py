"""The Python reference simulator (SPEC 3): classical RK4, control evaluated at every stage.

The state is [q, qd, E]: the work of the control forces E is integrated by the same RK4, so the
energy in a result file is exactly what the FMUs compute. This backend is the reference, not
the fast path: it calls the CasADi Function at every stage and stays simple and exact.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Iterator

import numpy as np

from .kkt import evaluate_step
from .formulations import AgentController

BLOCK = 256  # samples per block handed to the result writer


class SimulationError(RuntimeError):
    """The control law produced a non-finite value: reported, never integrated silently."""


@dataclass
class Samples:
    """A block of output samples (leading axis: sample), the shape of a result file's datasets."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    control_force: np.ndarray
    energy: np.ndarray
    active_count: np.ndarray
    value: np.ndarray
    multiplier: np.ndarray
    active: np.ndarray

    @staticmethod
    def concatenate(blocks: list["Samples"]) -> "Samples":
        return Samples(*(np.concatenate([getattr(b, f.name) for b in blocks]) for f in fields(Samples)))


def _control(controller: AgentController, p: np.ndarray, t: float, x: np.ndarray, n: int):
    r = evaluate_step(controller.step, x[:n], x[n:2 * n], t, p)
    if not (np.all(np.isfinite(r.qdd)) and np.all(np.isfinite(r.f_c))):
        raise SimulationError(f"non-finite control at t = {t:.6g} s (state {x[:2 * n].tolist()})")
    return r


def rk4(controller: AgentController, p: np.ndarray, q0, qd0, n_steps: int, h: float,
        every: int = 1, t0: float = 0.0, block: int = BLOCK) -> Iterator[Samples]:
    """Integrate n_steps of RK4 with step h from time t0, yielding a sample every `every` steps
    (the start included) in blocks of `block` samples: computed only as far as the consumer reads."""
    n = controller.system.n
    x = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float), [0.0]])

    def deriv(t: float, x: np.ndarray) -> np.ndarray:
        r = _control(controller, p, t, x, n)
        return np.concatenate([x[n:2 * n], r.qdd, [r.f_c @ x[n:2 * n]]])

    rows: list[tuple] = []
    for k in range(n_steps + 1):
        t = t0 + k * h
        if k % every == 0 or k == n_steps:
            r = _control(controller, p, t, x, n)
            rows.append((t, x[:n].copy(), x[n:2 * n].copy(), r.f_c, x[2 * n], int(r.active.sum()),
                         r.g, r.lam, r.active))
            if len(rows) == block:
                yield _block(rows)
                rows = []
        if k == n_steps:
            break
        k1 = deriv(t, x)
        k2 = deriv(t + h / 2, x + h / 2 * k1)
        k3 = deriv(t + h / 2, x + h / 2 * k2)
        k4 = deriv(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if rows:
        yield _block(rows)


def _block(rows: list[tuple]) -> Samples:
    t, q, qd, fc, e, count, g, lam, act = (np.array(c) for c in zip(*rows))
    k = len(rows)
    return Samples(t, q.reshape(k, -1, 2), qd.reshape(k, -1, 2), fc.reshape(k, -1, 2), e,
                   count.astype(np.int32), g.reshape(k, -1), lam.reshape(k, -1),
                   act.reshape(k, -1).astype(np.uint8))
