"""Disturbances, measurement errors and model errors (SPEC 9), the same on every backend.

Noise is a pure function of (seed, integration step k, agent, component): no generator state is
carried, so the Python reference and the C inside the FMUs draw the same numbers without
sharing anything, and a run can be resumed or parallelized without changing its draws.
Component j of agent a in step k is its standard deviation times normal(seed, (k N + a) 6 + j),
j = 0-1 the disturbance force (x, y), 2-3 the position error, 4-5 the velocity error.

The law runs on what it measures, p~ = p + e_p, v~ = v + e_v, and believes the agent's mass is
`model_mass` (in M and in the navigation force); the plant integrates the true state under the
true mass, m pdd = f_nav + d + f_c. `NoisyController` wraps any agent law that way, as one
CasADi Function with one more input `w` (the step's standard normal draws), so it is derived,
generated and latched like the rest.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .kkt import STEP_INPUTS, STEP_OUTPUTS, StepResult, evaluate_step

MASK = (1 << 64) - 1
COMPONENTS = 6
"""Draws per agent and step: force x, y; position x, y; velocity x, y."""
NOISE_PARAMETERS = ("model_mass", "force_noise", "position_noise", "velocity_noise", "seed")
MAX_SEED = 2 ** 53
"""Seeds travel as FMU parameters (doubles): integers below 2^53 are exact."""


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """SPEC 9's splitmix64 on uint64 arrays (numpy wraps uint64 arithmetic modulo 2^64)."""
    x = x + np.uint64(0x9E3779B97F4A7C15)
    z = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def uniform(seed: int, counters) -> np.ndarray:
    """uniform(seed, c) = ((splitmix64(splitmix64(seed) + c) >> 11) + 0.5) 2^-53, in (0, 1)."""
    with np.errstate(over="ignore"):
        base = _splitmix64(np.array([seed & MASK], np.uint64))[0]
        bits = _splitmix64(base + np.asarray(counters, np.uint64))
    return ((bits >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0 ** -53


def normal(seed: int, counters) -> np.ndarray:
    """normal(seed, c) = sqrt(-2 ln uniform(seed, 2c)) cos(2 pi uniform(seed, 2c + 1)).

    ln and cos come from the C library (Python's math), as in the FMUs: numpy's own log differs
    from it in the last bit for a few values in a thousand, and the draws must be the same bits.
    """
    c = np.asarray(counters, np.uint64)
    with np.errstate(over="ignore"):
        two_c = c * np.uint64(2)
        first, second = uniform(seed, two_c), uniform(seed, two_c + np.uint64(1))
    log = np.fromiter(map(math.log, first), float, first.size)
    cos = np.fromiter(map(math.cos, 2.0 * np.pi * second), float, second.size)
    return np.sqrt(-2.0 * log) * cos


def draws(seed: int, k: int, n_draws: int) -> np.ndarray:
    """The standard normal draws of integration step k: normal(seed, k n_draws + i), i < n_draws."""
    with np.errstate(over="ignore"):
        counters = np.uint64(k) * np.uint64(n_draws) + np.arange(n_draws, dtype=np.uint64)
    return normal(seed, counters)


class NoisyController:
    """An agent law that measures with errors, believes `model_mass`, and feels a disturbance.

    step(q, qd, t, p, w) -> STEP_OUTPUTS, with qdd the TRUE acceleration (f + d + f_c) / m and
    f the applied force f_nav + d. p is the law's parameter vector (its System's, with the
    noise parameters); w holds the step's standard normal draws, COMPONENTS per agent.
    """

    def __init__(self, law) -> None:
        self.law = law
        self.system, self.names, self.structure = law.system, law.names, law.structure
        self.formulation = law.formulation
        self.n_draws = COMPONENTS * self.system.n // 2
        self.step = self._wrap(law.step, "kkt_step")

    @property
    def n_rows(self) -> int:
        return len(self.names)

    def _measured(self, q, qd, p, w):
        """(q~, qd~, p_law, d, m_true): what the law sees and what only the plant knows."""
        s = self.system
        sl = s.parameter_slices()
        n = s.n // 2
        spread = lambda name: ca.vec(ca.repmat(p[sl[name]].T, 2, 1))  # per agent -> per coordinate
        w = ca.reshape(w, COMPONENTS, n)
        d = spread("force_noise") * ca.vec(w[0:2, :])
        q_seen = q + spread("position_noise") * ca.vec(w[2:4, :])
        qd_seen = qd + spread("velocity_noise") * ca.vec(w[4:6, :])
        p_law = ca.vertcat(*[p[sl[name]] if name != "mass" else p[sl["model_mass"]] for name in sl])
        return q_seen, qd_seen, p_law, d, spread("mass")

    def _args(self) -> list[ca.MX]:
        s = self.system
        return [ca.MX.sym(nm, *x.shape) for nm, x in zip(STEP_INPUTS, (s.q, s.qd, s.t, s.p))]

    def _wrap(self, step: ca.Function, role: str, mode: ca.MX | None = None) -> ca.Function:
        q, qd, t, p = args = self._args()
        w = ca.MX.sym("w", self.n_draws)
        q_seen, qd_seen, p_law, d, mass = self._measured(q, qd, p, w)
        extra = [mode] if mode is not None else []
        _, lam, f_c, active, reg, g, f, dropped = step(q_seen, qd_seen, t, p_law, *extra)
        f = f + d
        qdd = (f + f_c) / mass
        names = [*STEP_INPUTS, *(["mode"] if mode is not None else []), "w"]
        return ca.Function(f"{self.system.name}_{role}", [*args, *extra, w],
                           [qdd, lam, f_c, active, reg, g, f, dropped], names, STEP_OUTPUTS)

    def latched(self) -> tuple[ca.Function, ca.Function]:
        """(step with `mode` and `w` inputs, relations of the measured state with a `w` input)."""
        step, relations = self.law.latched()
        mode = ca.MX.sym("mode", step.sparsity_in("mode").numel())
        q, qd, t, p = args = self._args()
        w = ca.MX.sym("w", self.n_draws)
        q_seen, qd_seen, p_law, _, _ = self._measured(q, qd, p, w)
        z, r = relations(q_seen, qd_seen, t, p_law)
        return (self._wrap(step, "kkt_step", mode),
                ca.Function(f"{self.system.name}_relations", [*args, w], [z, r], [*STEP_INPUTS, "w"], ["z", "r"]))

    def __call__(self, q, qd, t: float, p=None, w=None) -> StepResult:
        p = self.system.parameter_vector() if p is None else p
        return evaluate_step(self.step, q, qd, t, p, np.zeros(self.n_draws) if w is None else w)
