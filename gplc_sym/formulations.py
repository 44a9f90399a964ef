"""The four named formulations of SPEC 2, for any number of agents.

Centralized formulations instantiate a pair constraint for every pair i < j in one System and
solve one KKT step for all agents. Decentralized ones apply the generic partition of Section 3.3
to the same pair constraint and build one small per-agent KKT kernel, which is called for every
agent on its relative states (CasADi `map`, so generated C emits the kernel once and loops).
"""

from __future__ import annotations

from typing import Protocol

import casadi as ca
import numpy as np

from .agents import PairConstraint, component_pair, norm_pair, pair_constraints, pair_rows, pairs, partitioned_row
from .constraint import Row
from .kkt import STEP_INPUTS, STEP_OUTPUTS, Controller, StepResult, evaluate_step, kkt_function, latched_kkt_function
from .system import System

FORMULATIONS = {  # canonical name: (pair constraint, decentralized); index + 1 is the paper's number
    "norm-centralized": (norm_pair, False),
    "component-centralized": (component_pair, False),
    "component-decentralized": (component_pair, True),
    "norm-decentralized": (norm_pair, True),
}
NAMES = tuple(FORMULATIONS)
NORM_BASED = tuple(name for name, (pair, _) in FORMULATIONS.items() if pair is norm_pair)
"""Formulations whose buffers are circles (the rest use rectangles)."""


def formulation_name(value: str | int) -> str:
    """Canonical formulation name for a name, a digit "1".."4" or an int 1..4.

    The digits are the paper's numbering, accepted so that ``--formulation 2`` works.
    """
    if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= len(NAMES):
        return NAMES[value - 1]
    if isinstance(value, str):
        text = value.strip().lower()
        if text in NAMES:
            return text
        if text.isdigit() and 1 <= int(text) <= len(NAMES):
            return NAMES[int(text) - 1]
    accepted = ", ".join(f"{name} ({number})" for number, name in enumerate(NAMES, 1))
    raise ValueError(f"unknown formulation {value!r}; accepted: {accepted}")


PAPER_DEFAULTS = {"mass": 10.0, "buffer": 6.0, "omega": 2.0, "zeta": 0.5}
KERNEL_INPUTS = ["mass", "omega", "zeta", "dp", "dv", "r_i", "r_j", "side", "valid", "force"]


class AgentController(Protocol):
    """What simulators and code generators need of a multi-agent control law."""

    system: System
    formulation: str
    names: list[str]
    step: ca.Function

    @property
    def n_rows(self) -> int: ...


def agent_system(name: str, n_agents: int) -> System:
    """N planar double integrators (eq. 15): q = [x_0, y_0, x_1, y_1, ...], no applied forces.

    Parameters: `mass` (N), `buffer` (2N, [r_x, r_y] per agent), `omega`, `zeta`.
    """
    s = System(name, 2 * n_agents)
    mass = ca.vertcat(s.parameter("mass", [PAPER_DEFAULTS["mass"]] * n_agents))
    s.parameter("buffer", [PAPER_DEFAULTS["buffer"]] * (2 * n_agents))
    s.parameter("omega", PAPER_DEFAULTS["omega"])
    s.parameter("zeta", PAPER_DEFAULTS["zeta"])
    s.mass_matrix = ca.diag(ca.vec(ca.repmat(mass.T, 2, 1)))
    return s


def _symbols(s: System) -> dict[str, ca.SX]:
    p = s.p
    return {name: p[sl] for name, sl in s.parameter_slices().items()}


def centralized(pair: PairConstraint, name: str, n_agents: int) -> Controller:
    s = agent_system(name, n_agents)
    sym = _symbols(s)
    r = sym["buffer"]
    for i, j in pairs(n_agents):
        s.add(*pair_constraints(pair, i, j, s.q[2 * i:2 * i + 2], s.q[2 * j:2 * j + 2],
                                r[2 * i:2 * i + 2], r[2 * j:2 * j + 2], sym["omega"], sym["zeta"]))
    return Controller(s)


def agent_kernel(pair: PairConstraint, name: str, slots: int, latched: bool = False):
    """One agent's KKT step from its neighbours' relative states (KERNEL_INPUTS).

    Slot k holds the pair's dp = p_i - p_j and dv = v_i - v_j (i < j, so both agents decide the
    same branches), both buffers, which side of the pair the agent is (0: i, 1: j) and whether
    the slot holds a neighbour at all. With `latched`, returns (kernel with a `mode` input,
    its relations Function) as kkt.latched_kkt_function does.
    """
    mass, omega, zeta = ca.SX.sym("mass"), ca.SX.sym("omega"), ca.SX.sym("zeta")
    dp, dv = ca.SX.sym("dp", 2 * slots), ca.SX.sym("dv", 2 * slots)
    r_i, r_j = ca.SX.sym("r_i", 2 * slots), ca.SX.sym("r_j", 2 * slots)
    side, valid = ca.SX.sym("side", slots), ca.SX.sym("valid", slots)
    f = ca.SX.sym("force", 2)  # the agent's applied force (its System's f, evaluated by the caller)
    q, qd, ri, rj, t, rows = pair_rows(pair, omega, zeta)
    kernel_rows: list[Row] = []
    for k in range(slots):
        sk = slice(2 * k, 2 * k + 2)
        relative = [q, qd, ri, rj, t], [ca.vertcat(dp[sk], 0, 0), ca.vertcat(dv[sk], 0, 0), r_i[sk], r_j[sk], 0]
        for row in rows:
            own_i, own_j = partitioned_row(row, 0), partitioned_row(row, 1)
            A = ca.if_else(side[k] < 0.5, own_i.A, own_j.A)
            g, c, A, b, active = ca.substitute([row.g, row.c, A, row.b_hat, row.active], *relative)
            kernel_rows.append(Row(f"{row.name}#{k}", g, c, A, b, ca.logic_and(active, valid[k] > 0.5)))
    inputs = [mass, omega, zeta, dp, dv, r_i, r_j, side, valid, f]
    build = latched_kkt_function if latched else kkt_function
    return build(f"{name}_agent_step", inputs, KERNEL_INPUTS, mass * ca.SX.eye(2), f, kernel_rows)


class DecentralizedController:
    """Every agent runs `kernel` on its N - 1 neighbours; one Function with the centralized signature."""

    def __init__(self, pair: PairConstraint, name: str, n_agents: int) -> None:
        self.system = agent_system(name, n_agents)
        self.pair = pair
        slots = max(n_agents - 1, 1)
        self.kernel = agent_kernel(pair, name, slots)
        axes = [row.axis for row in pair(ca.SX.sym("dp", 2), ca.SX.sym("r", 2), ca.SX.sym("r", 2))]
        # Row k of agent a's slot for neighbour b; a lone agent keeps one empty slot ("-").
        self.names = [f"{axis}[{min(a, b)},{max(a, b)}]@{a}" if b is not None else f"{axis}[-]@{a}"
                      for a in range(n_agents) for b in (_neighbours(a, n_agents) or [None]) for axis in axes]
        self.step = self._step_function(n_agents, slots)

    @property
    def n_rows(self) -> int:
        return len(self.names)

    def _gather(self, n_agents: int, slots: int) -> ca.Function:
        """(q, qd, t, p) -> kernel inputs, one column per agent."""
        s = self.system
        sym = _symbols(s)
        cols = {k: [] for k in KERNEL_INPUTS}
        pos = lambda v, a: v[2 * a:2 * a + 2]
        for a in range(n_agents):
            nb = _neighbours(a, n_agents)
            ij = [(min(a, b), max(a, b)) for b in nb]
            fill = slots - len(nb)
            cols["mass"].append(sym["mass"][a])
            cols["omega"].append(sym["omega"])
            cols["zeta"].append(sym["zeta"])
            cols["dp"].append(ca.vertcat(*[pos(s.q, i) - pos(s.q, j) for i, j in ij], ca.SX.zeros(2 * fill)))
            cols["dv"].append(ca.vertcat(*[pos(s.qd, i) - pos(s.qd, j) for i, j in ij], ca.SX.zeros(2 * fill)))
            cols["r_i"].append(ca.vertcat(*[pos(sym["buffer"], i) for i, _ in ij], ca.SX.ones(2 * fill)))
            cols["r_j"].append(ca.vertcat(*[pos(sym["buffer"], j) for _, j in ij], ca.SX.ones(2 * fill)))
            cols["side"].append(ca.vertcat(*[float(a != i) for i, _ in ij], ca.SX.zeros(fill)))
            cols["valid"].append(ca.vertcat(ca.SX.ones(len(nb)), ca.SX.zeros(fill)))
            cols["force"].append(pos(s.forces, a))
        outs = [ca.horzcat(*cols[k]) for k in KERNEL_INPUTS]
        return ca.Function(f"{s.name}_gather", [s.q, s.qd, s.t, s.p], outs, STEP_INPUTS, KERNEL_INPUTS)

    def _args(self) -> list[ca.MX]:
        s = self.system
        return [ca.MX.sym(nm, *x.shape) for nm, x in zip(STEP_INPUTS, (s.q, s.qd, s.t, s.p))]

    def _step_function(self, n_agents: int, slots: int) -> ca.Function:
        args = self._args()
        gathered = self._gather(n_agents, slots)(*args)
        return self._stepped(self.kernel.map(n_agents, "serial")(*gathered), args)

    def _stepped(self, outs, args, extra=()) -> ca.Function:
        qdd, lam, f_c, active, reg, g, f = outs
        outs = [ca.densify(ca.vec(x)) for x in (qdd, lam, f_c, active, ca.mmax(reg), g, f)]
        names = [*STEP_INPUTS, *(nm for nm, _ in extra)]
        return ca.Function(f"{self.system.name}_kkt_step", [*args, *(x for _, x in extra)], outs, names, STEP_OUTPUTS)

    def latched(self) -> tuple[ca.Function, ca.Function]:
        """(step with a `mode` input, relations), every agent's kernel latched on its own copy
        of its pairs' relations (both agents of a pair see the same values, so they agree)."""
        n = self.system.n // 2
        slots = max(n - 1, 1)
        kernel, relations = agent_kernel(self.pair, self.system.name, slots, latched=True)
        n_rel = kernel.sparsity_in("mode").numel()
        args = self._args()
        gathered = self._gather(n, slots)(*args)
        mode = ca.MX.sym("mode", n_rel * n)
        step = self._stepped(kernel.map(n, "serial")(*gathered, ca.reshape(mode, n_rel, n)), args, [("mode", mode)])
        z, r = relations.map(n, "serial")(*gathered)
        return step, ca.Function(f"{self.system.name}_relations", args, [ca.vec(z), ca.vec(r)], STEP_INPUTS, ["z", "r"])

    def __call__(self, q, qd, t: float, p=None) -> StepResult:
        return evaluate_step(self.step, q, qd, t, self.system.parameter_vector() if p is None else p)


def _neighbours(a: int, n_agents: int) -> list[int]:
    return [b for b in range(n_agents) if b != a]


def system_name(formulation: str, n_agents: int) -> str:
    """The C-safe name of a multi-agent system, e.g. component_centralized_n2: it prefixes every
    generated symbol, and depends only on what the generated code depends on."""
    return f"{formulation.replace('-', '_')}_n{n_agents}"


def build_controller(formulation: str, n_agents: int, name: str | None = None) -> AgentController:
    """The control law of `formulation` (a canonical name) for `n_agents` agents."""
    if formulation not in FORMULATIONS:
        raise ValueError(f"unknown formulation {formulation!r}; expected one of {list(FORMULATIONS)}")
    if n_agents < 1:
        raise ValueError(f"need at least one agent, got {n_agents}")
    pair, decentral = FORMULATIONS[formulation]
    name = name or system_name(formulation, n_agents)
    controller = DecentralizedController(pair, name, n_agents) if decentral else centralized(pair, name, n_agents)
    controller.formulation = formulation
    return controller


def agent_parameters(system: System, mass, buffer, omega: float, zeta: float) -> np.ndarray:
    """The agents' parameter vector from per-agent masses (N) and buffers (N x 2)."""
    return system.parameter_vector({
        "mass": np.asarray(mass, float).ravel(),
        "buffer": np.asarray(buffer, float).reshape(-1),
        "omega": omega, "zeta": zeta})
