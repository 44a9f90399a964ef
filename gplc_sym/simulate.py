"""The Python reference simulator (SPEC 3): classical RK4, control evaluated at every stage.

The state is [q, qd, E]: the work of the control forces E is integrated by the same RK4, so the
energy in a result file is exactly what the FMUs compute. This backend is the reference, not
the fast path: it calls the CasADi Function at every stage and stays simple and exact. It
serves every law, agents or a user's System, and yields the run record (record.Samples).
"""

from __future__ import annotations

from typing import Callable, Iterator

import numpy as np

from .kkt import StepResult, evaluate
from .laws import Law
from .record import Samples, block_samples



class SimulationError(RuntimeError):
    """The run cannot go on (a non-finite state or control): reported, never integrated silently."""


def _control(law: Law, t: float, x: np.ndarray, noise: tuple) -> StepResult:
    n = law.n
    r = evaluate(law.controller, x[:n], x[n:2 * n], t, law.p, *noise)
    if not (np.all(np.isfinite(r.qdd)) and np.all(np.isfinite(r.f_c))):
        bad = int(np.flatnonzero(~(np.isfinite(r.qdd) & np.isfinite(r.f_c)))[0])
        raise SimulationError(f"non-finite control at t = {t:.6g} s for {law.layout.coordinate_label(bad)}")
    return r


def power(f_c: np.ndarray, qd: np.ndarray) -> float:
    """f_c . qd summed left to right, as the generated C's casadi_dot does: numpy's dot may sum
    pairwise or in SIMD lanes (it does since numpy 2.4), which changes the energy's last bit."""
    return float(np.cumsum(f_c * qd)[-1]) if len(qd) else 0.0


def _check_state(law: Law, t: float, x: np.ndarray) -> None:
    finite = np.isfinite(x)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        who = "the energy (work of the control forces)" if bad == 2 * law.n else law.layout.coordinate_label(bad % law.n)
        raise SimulationError(f"the state became non-finite at t = {t:.6g} s for {who}")


def rk4(law: Law, n_steps: int, h: float, every: int = 1, t0: float = 0.0,
        block: int | None = None, stop: Callable[[], bool] = lambda: False) -> Iterator[Samples]:
    """Integrate n_steps of RK4 with step h from time t0, yielding a sample every `every` steps
    (the start included) in blocks of `block` samples (default: record.block_samples): computed
    only as far as the consumer reads.

    A sample's `regularized` says whether any evaluation of the law since the previous sample
    (every RK4 stage, the sample's own evaluation included) regularized. A noisy law sees the
    draws of step k in all four stages of step k and in the sample at its start (SPEC 9).
    Once stop() is true the samples so far are yielded and the run ends.
    """
    n = law.n
    block = block or block_samples(n)
    x = np.concatenate([law.q0, law.qd0, [0.0]])
    regularized = False

    def deriv(t: float, x: np.ndarray) -> np.ndarray:
        nonlocal regularized
        r = _control(law, t, x, noise)
        regularized |= r.regularized
        return np.concatenate([x[n:2 * n], r.qdd, [power(r.f_c, x[n:2 * n])]])

    rows: list[tuple] = []
    for k in range(n_steps + 1):
        t = t0 + k * h
        _check_state(law, t, x)
        noise = law.noise_inputs(k)
        if k % every == 0 or k == n_steps:
            r = _control(law, t, x, noise)
            rows.append((t, x[:n].copy(), x[n:2 * n].copy(), r.f_c, r.f, x[2 * n], r.active_count,
                         regularized or r.regularized, r.dropped, r.g, r.lam, r.active))
            regularized = False
            if len(rows) == block:
                yield _block(rows)
                rows = []
        if k == n_steps or stop():
            break
        k1 = deriv(t, x)
        k2 = deriv(t + h / 2, x + h / 2 * k1)
        k3 = deriv(t + h / 2, x + h / 2 * k2)
        k4 = deriv(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if rows:
        yield _block(rows)


def _block(rows: list[tuple]) -> Samples:
    t, q, qd, fc, f, e, count, reg, dropped, g, lam, act = (np.array(c) for c in zip(*rows))
    k = len(rows)
    return Samples(time=t, q=q, qd=qd, control_force=fc, applied_force=f, energy=e,
                   active_count=count.astype(np.int32), regularized=reg.astype(np.uint8),
                   dropped_count=dropped.astype(np.int32), value=g.reshape(k, -1), multiplier=lam.reshape(k, -1),
                   active=act.reshape(k, -1).astype(np.uint8))
