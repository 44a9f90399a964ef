"""The four named formulations of SPEC 2, for any number of agents.

Centralized formulations instantiate a pair constraint for every pair i < j in one System and
solve one KKT step for all agents. Decentralized ones apply the generic partition of Section 3.3
to the same pair constraint and build one small per-agent KKT kernel, which is called for every
agent on its relative states (CasADi `map`, so generated C emits the kernel once and loops).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from .agents import (PairConstraint, component_pair, norm_pair, obstacle_constraints, pair_constraints, pair_rows,
                     pairs, partitioned_row)
from .constraint import Row
from .kkt import STEP_INPUTS, STEP_OUTPUTS, Controller, StepResult, evaluate_step, kkt_function, latched_kkt_function
from .navigation import (CLEARANCE_GAIN, CLEARANCE_MARGIN, DEADLOCK_RESOLUTIONS, RIGHT_HAND_ANGLE, RIGHT_HAND_RANGE,
                         clearance_push, kept_clear, navigation_force, path_state, preferred_velocity, right_hand_turn)
from .noise import NoisyController
from .relations import find_relations, replace_relations, switching_function
from .system import System

FORMULATIONS = {  # canonical name: (pair constraint, decentralized); index + 1 is the paper's number
    "norm-centralized": (norm_pair, False),
    "component-centralized": (component_pair, False),
    "component-decentralized": (component_pair, True),
    "norm-decentralized": (norm_pair, True),
}
NAMES = tuple(FORMULATIONS)
ENGINES = ("symbolic", "crowd")
"""How a law of N agents is computed: one symbolic Function of all agents (the paper's small
systems: every row named and recorded), or the crowd engine (crowd.py: per-agent and per-pair
Functions driven by a runtime neighbour search, O(N) for bounded density)."""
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
KERNEL_INPUTS = ["mass", "omega", "zeta", "dp", "dv", "r_i", "r_j", "side", "valid", "force",
                 "do", "vo", "r_own", "ho"]
"""Inputs of the decentralized per-agent kernel: its own mass, the oscillator, per neighbour slot
the pair's relative state, buffers, side and validity, the agent's applied force, and per
obstacle the agent's offset from it, its own velocity and buffer and the obstacle's half-size."""


@dataclass(frozen=True)
class Structure:
    """What the symbolic law of N agents depends on (everything else is a parameter value).

    n_knots: knots of every agent's target path (0: no agent has a target, no applied force:
    the paper's case). max_neighbours / sensing: the decentralized neighbour limit (SPEC 7;
    None / False: every other agent). One Structure is one generated law and one FMU.
    """

    formulation: str
    n_agents: int
    n_obstacles: int = 0
    n_knots: int = 0
    max_neighbours: int | None = None
    sensing: bool = False
    deadlock_resolution: str = "none"
    noise: bool = False
    engine: str = "symbolic"

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"unknown engine {self.engine!r}; expected one of {ENGINES}")
        if self.engine == "crowd" and self.noise:
            raise ValueError("the crowd engine does not take noise or model errors (SPEC 9) yet; "
                             "use engine = \"symbolic\" for a noisy run")
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"unknown formulation {self.formulation!r}; expected one of {list(FORMULATIONS)}")
        if self.n_agents < 1:
            raise ValueError(f"need at least one agent, got {self.n_agents}")
        if self.deadlock_resolution not in DEADLOCK_RESOLUTIONS:
            raise ValueError(f"unknown deadlock_resolution {self.deadlock_resolution!r}; "
                             f"expected one of {DEADLOCK_RESOLUTIONS}")

    @property
    def pair(self) -> PairConstraint:
        return FORMULATIONS[self.formulation][0]

    @property
    def decentralized(self) -> bool:
        return FORMULATIONS[self.formulation][1]

    @property
    def limited(self) -> bool:
        """Whether a decentralized agent may leave out some other agents (SPEC 7 neighbours)."""
        k = self.max_neighbours
        return self.decentralized and (self.sensing or (k is not None and k < self.n_agents - 1))

    @property
    def right_hand(self) -> bool:
        """Whether the preferred velocity turns right (both right-hand mechanisms, SPEC 7)."""
        return self.deadlock_resolution in ("right-hand", "right-hand-clear")

    @property
    def keeps_clear(self) -> bool:
        """Whether it is also pushed clear of the neighbours ("right-hand-clear")."""
        return self.deadlock_resolution == "right-hand-clear"

    @property
    def slots(self) -> int:
        """Neighbour slots of a decentralized agent: K, or every other agent."""
        k = self.max_neighbours
        return max(min(self.n_agents - 1 if k is None else k, self.n_agents - 1), 0)

    def normalized(self) -> "Structure":
        """The same law with the settings it ignores cleared, so equal laws compare equal."""
        if self.limited or (self.engine == "crowd" and self.decentralized):
            return self
        return Structure(self.formulation, self.n_agents, self.n_obstacles, self.n_knots,
                         deadlock_resolution=self.deadlock_resolution if self.n_knots else "none", noise=self.noise,
                         engine=self.engine)

    @property
    def name(self) -> str:
        """The C-safe system name, e.g. component_centralized_n2 or norm_decentralized_n16_l1_k8_rh:
        it prefixes every generated symbol and depends only on what the generated code depends on."""
        s = self.normalized()
        name = ("crowd_" if s.engine == "crowd" else "") + f"{s.formulation.replace('-', '_')}_n{s.n_agents}"
        name += f"_o{s.n_obstacles}" if s.n_obstacles else ""
        name += f"_l{s.n_knots}" if s.n_knots else ""
        if s.limited or (s.engine == "crowd" and s.decentralized):
            name += (f"_k{s.max_neighbours}" if s.max_neighbours is not None else "") + ("_s" if s.sensing else "")
        rule = {"right-hand": "_rh", "right-hand-clear": "_rhc"}.get(s.deadlock_resolution, "")
        return name + rule + ("_nz" if s.noise else "")


class AgentController(Protocol):
    """What simulators and code generators need of a multi-agent control law."""

    system: System
    formulation: str
    structure: Structure
    names: list[str]
    step: ca.Function

    @property
    def n_rows(self) -> int: ...


def agent_system(structure: Structure) -> System:
    """The agents' System (parameters_system) with the navigation force f_nav of every agent."""
    s = parameters_system(structure)
    if structure.n_knots:
        sym = _symbols(s)
        s.forces = _navigation(s, structure, sym["mass"], sym["buffer"])
    return s


def parameters_system(structure: Structure) -> System:
    """N planar double integrators (eq. 15): q = [x_0, y_0, x_1, y_1, ...], navigation as f.

    Parameters: `mass` (N), `buffer` (2N, [r_x, r_y] per agent), `omega`, `zeta`; with targets
    `has_target` (N), `path` (3 L N: per agent L knots t, x, y), `max_speed` (N), `relax_time`
    (N), and for the right-hand rule `right_hand_angle` (degrees), `right_hand_range` (N), with
    "right-hand-clear" also `clearance_gain` (1/s), `clearance_margin` (N);
    with obstacles `obstacle_center` (2M), `obstacle_half_size` (2M); with a sensing radius
    `sensing_radius`.
    """
    n, L, M = structure.n_agents, structure.n_knots, structure.n_obstacles
    s = System(structure.name, 2 * n)
    mass = ca.vertcat(s.parameter("mass", [PAPER_DEFAULTS["mass"]] * n))
    buffer = s.parameter("buffer", [PAPER_DEFAULTS["buffer"]] * (2 * n))
    s.parameter("omega", PAPER_DEFAULTS["omega"])
    s.parameter("zeta", PAPER_DEFAULTS["zeta"])
    s.mass_matrix = ca.diag(ca.vec(ca.repmat(mass.T, 2, 1)))
    if L:
        _navigation_parameters(s, structure)
    if M:
        s.parameter("obstacle_center", [0.0] * (2 * M))
        s.parameter("obstacle_half_size", [1.0] * (2 * M))
    if structure.sensing and structure.decentralized:
        s.parameter("sensing_radius", 1e3)
    if structure.noise:  # read by noise.NoisyController, around the law
        s.parameter("model_mass", [PAPER_DEFAULTS["mass"]] * n)
        for name in ("force_noise", "position_noise", "velocity_noise"):
            s.parameter(name, [0.0] * n)
        s.parameter("seed", 0.0)
    return s


def _navigation_parameters(s: System, structure: Structure) -> None:
    n, L = structure.n_agents, structure.n_knots
    s.parameter("has_target", [0.0] * n)
    s.parameter("path", [0.0] * (3 * L * n))
    s.parameter("max_speed", [1.0] * n)
    s.parameter("relax_time", [0.5] * n)
    if structure.right_hand:
        s.parameter("right_hand_angle", RIGHT_HAND_ANGLE)
        s.parameter("right_hand_range", [RIGHT_HAND_RANGE * PAPER_DEFAULTS["buffer"]] * n)
    if structure.keeps_clear:
        s.parameter("clearance_gain", CLEARANCE_GAIN)
        s.parameter("clearance_margin", [CLEARANCE_MARGIN * PAPER_DEFAULTS["buffer"]] * n)


def _navigation(s: System, structure: Structure, mass: ca.SX, buffer: ca.SX) -> ca.SX:
    """The agents' applied forces f_nav (navigation.py), stacked like q."""
    n, L = structure.n_agents, structure.n_knots
    sym = _symbols(s)
    has_target, path, max_speed, relax_time = (sym[k] for k in ("has_target", "path", "max_speed", "relax_time"))
    if structure.right_hand:
        angle = sym["right_hand_angle"] * (ca.pi / 180)
        reach = sym["right_hand_range"]
    pos = lambda v, a: v[2 * a:2 * a + 2]
    extent = [ca.fmax(buffer[2 * a], buffer[2 * a + 1]) for a in range(n)]
    forces = []
    for a in range(n):
        knots = ca.reshape(path[3 * L * a:3 * L * (a + 1)], 3, L).T
        v_pref = preferred_velocity(pos(s.q, a), s.t, knots, max_speed[a], relax_time[a])
        others = [b for b in range(n) if b != a]
        if structure.right_hand:
            v_pref = right_hand_turn(v_pref, pos(s.q, a), [pos(s.q, b) for b in others], angle, reach[a],
                                     path_state(knots, s.t)[0], 2 * extent[a], [pos(s.qd, b) for b in others])
        if structure.keeps_clear:
            push = ca.SX.zeros(2)
            for b in others:
                push += clearance_push(v_pref, pos(s.q, a), pos(s.q, b), pos(s.qd, b), extent[a] + extent[b],
                                       sym["clearance_margin"][a], sym["clearance_gain"])
            v_pref = kept_clear(v_pref, push, max_speed[a])
        forces.append(navigation_force(mass[a], pos(s.qd, a), v_pref, relax_time[a], has_target[a]))
    return ca.vertcat(*forces)


def _symbols(s: System) -> dict[str, ca.SX]:
    p = s.p
    return {name: p[sl] for name, sl in s.parameter_slices().items()}


def centralized(structure: Structure) -> Controller:
    """One System, one KKT step: a row set for every pair i < j and every (agent, obstacle)."""
    s = agent_system(structure)
    sym = _symbols(s)
    r, pair, n = sym["buffer"], structure.pair, structure.n_agents
    pos = lambda v, a: v[2 * a:2 * a + 2]
    for i, j in pairs(n):
        s.add(*pair_constraints(pair, i, j, pos(s.q, i), pos(s.q, j), pos(r, i), pos(r, j), sym["omega"], sym["zeta"]))
    for i in range(n):
        for m in range(structure.n_obstacles):
            s.add(*obstacle_constraints(pair, i, m, pos(s.q, i), pos(sym["obstacle_center"], m), pos(r, i),
                                        pos(sym["obstacle_half_size"], m), sym["omega"], sym["zeta"]))
    return Controller(s)


def agent_kernel(structure: Structure, slots: int, latched: bool = False, name: str | None = None):
    """One agent's KKT step from its neighbours' relative states (KERNEL_INPUTS).

    Slot k holds the pair's dp = p_i - p_j and dv = v_i - v_j (i < j, so both agents decide the
    same branches), both buffers, which side of the pair the agent is (0: i, 1: j) and whether
    the slot holds a neighbour at all. Obstacle m gives the rows of the pair (agent, obstacle)
    on the agent's own block, unpartitioned: the obstacle neither moves nor mirrors. With
    `latched`, returns (kernel with a `mode` input, its relations Function) as
    kkt.latched_kkt_function does.
    """
    M = structure.n_obstacles
    mass, omega, zeta = ca.SX.sym("mass"), ca.SX.sym("omega"), ca.SX.sym("zeta")
    dp, dv = ca.SX.sym("dp", 2 * slots), ca.SX.sym("dv", 2 * slots)
    r_i, r_j = ca.SX.sym("r_i", 2 * slots), ca.SX.sym("r_j", 2 * slots)
    side, valid = ca.SX.sym("side", slots), ca.SX.sym("valid", slots)
    f = ca.SX.sym("force", 2)  # the agent's applied force (its System's f, evaluated by the caller)
    do, vo, r_own, ho = ca.SX.sym("do", 2 * M), ca.SX.sym("vo", 2), ca.SX.sym("r_own", 2), ca.SX.sym("ho", 2 * M)
    q, qd, ri, rj, t, rows = pair_rows(structure.pair, omega, zeta)
    kernel_rows: list[Row] = []
    for k in range(slots):
        sk = slice(2 * k, 2 * k + 2)
        relative = [q, qd, ri, rj, t], [ca.vertcat(dp[sk], 0, 0), ca.vertcat(dv[sk], 0, 0), r_i[sk], r_j[sk], 0]
        for row in rows:
            own_i, own_j = partitioned_row(row, 0), partitioned_row(row, 1)
            A = ca.if_else(side[k] < 0.5, own_i.A, own_j.A)
            g, c, A, b, active = ca.substitute([row.g, row.c, A, row.b_hat, row.active], *relative)
            kernel_rows.append(Row(f"{row.name}#{k}", g, c, A, b, ca.logic_and(active, valid[k] > 0.5)))
    for m in range(M):
        sm = slice(2 * m, 2 * m + 2)
        relative = [q, qd, ri, rj, t], [ca.vertcat(do[sm], 0, 0), ca.vertcat(vo, 0, 0), r_own, ho[sm], 0]
        for row in rows:
            g, c, A, b, active = ca.substitute([row.g, row.c, row.A[:, 0:2], row.b_hat, row.active], *relative)
            kernel_rows.append(Row(f"{row.name}#o{m}", g, c, A, b, active))
    inputs = [mass, omega, zeta, dp, dv, r_i, r_j, side, valid, f, do, vo, r_own, ho]
    build = latched_kkt_function if latched else kkt_function
    return build(name or f"{structure.name}_agent_step", inputs, KERNEL_INPUTS, mass * ca.SX.eye(2), f, kernel_rows)


class DecentralizedController:
    """Every agent runs `kernel` on its N - 1 neighbours; one Function with the centralized signature.

    With a neighbour limit (SPEC 7), agent a takes the other agents within `sensing_radius`
    ordered by (centre distance, index), the first `max_neighbours` of them; the slots of the
    others are invalid, and the overlapping ones left out are counted in `dropped`. The choice
    is symbolic (ranks from pairwise comparisons), so every backend makes it the same way and
    model exchange latches it like any other relation.
    """

    def __init__(self, structure: Structure) -> None:
        self.structure = structure
        self.system = agent_system(structure)
        n = structure.n_agents
        self.slots = max(n - 1, 1)
        self.kernel = agent_kernel(structure, self.slots)
        axes = [row.axis for row in structure.pair(ca.SX.sym("dp", 2), ca.SX.sym("r", 2), ca.SX.sym("r", 2))]
        # Row k of agent a's slot for neighbour b; a lone agent keeps one empty slot ("-").
        self.names = [name for a in range(n) for name in
                      [f"{axis}[{min(a, b)},{max(a, b)}]@{a}" if b is not None else f"{axis}[-]@{a}"
                       for b in (_neighbours(a, n) or [None]) for axis in axes]
                      + [f"{axis}[{a},o{m}]@{a}" for m in range(structure.n_obstacles) for axis in axes]]
        self.step = self._step_function()

    @property
    def n_rows(self) -> int:
        return len(self.names)

    def _gather(self) -> tuple[list[ca.SX], ca.SX]:
        """Symbolic kernel inputs (one column per agent) and the dropped count, from (q, qd, t, p)."""
        s, st, slots = self.system, self.structure, self.slots
        sym = _symbols(s)
        n, M = st.n_agents, st.n_obstacles
        cols = {k: [] for k in KERNEL_INPUTS}
        pos = lambda v, a: v[2 * a:2 * a + 2]
        dropped = ca.SX(0)
        for a in range(n):
            nb = _neighbours(a, n)
            ij = [(min(a, b), max(a, b)) for b in nb]
            fill = slots - len(nb)
            valid, left_out = self._choice(a, nb) if st.limited else (ca.SX.ones(len(nb)), ca.SX(0))
            dropped += left_out
            cols["mass"].append(sym["mass"][a])
            cols["omega"].append(sym["omega"])
            cols["zeta"].append(sym["zeta"])
            cols["dp"].append(ca.vertcat(*[pos(s.q, i) - pos(s.q, j) for i, j in ij], ca.SX.zeros(2 * fill)))
            cols["dv"].append(ca.vertcat(*[pos(s.qd, i) - pos(s.qd, j) for i, j in ij], ca.SX.zeros(2 * fill)))
            cols["r_i"].append(ca.vertcat(*[pos(sym["buffer"], i) for i, _ in ij], ca.SX.ones(2 * fill)))
            cols["r_j"].append(ca.vertcat(*[pos(sym["buffer"], j) for _, j in ij], ca.SX.ones(2 * fill)))
            cols["side"].append(ca.vertcat(*[float(a != i) for i, _ in ij], ca.SX.zeros(fill)))
            cols["valid"].append(ca.vertcat(valid, ca.SX.zeros(fill)))
            cols["force"].append(pos(s.forces, a))
            centers = sym.get("obstacle_center", ca.SX(0, 1))
            cols["do"].append(ca.vertcat(*[pos(s.q, a) - pos(centers, m) for m in range(M)]) if M else ca.SX(0, 1))
            cols["vo"].append(pos(s.qd, a))
            cols["r_own"].append(pos(sym["buffer"], a))
            cols["ho"].append(sym.get("obstacle_half_size", ca.SX(0, 1)))
        return [ca.horzcat(*cols[k]) for k in KERNEL_INPUTS], dropped

    def _choice(self, a: int, others: list[int]) -> tuple[ca.SX, ca.SX]:
        """(valid per other agent, overlapping others left out) for agent a (SPEC 7 neighbours)."""
        s, st = self.system, self.structure
        sym = _symbols(s)
        pos = lambda v, b: v[2 * b:2 * b + 2]
        d2 = {b: ca.sumsqr(pos(s.q, a) - pos(s.q, b)) for b in others}
        within = {b: (d2[b] <= sym["sensing_radius"] ** 2) if st.sensing else ca.SX(1) for b in others}
        limit = st.max_neighbours if st.max_neighbours is not None else len(others)
        valid, left_out = [], ca.SX(0)
        for b in others:
            closer = [ca.logic_and(within[c], ca.logic_or(d2[c] < d2[b], ca.logic_and(d2[c] == d2[b], c < b)))
                      for c in others if c != b]
            rank = sum(closer, ca.SX(0))
            taken = ca.logic_and(within[b], rank < limit)
            valid.append(taken)
            overlap = _overlap(st.pair, pos(s.q, a) - pos(s.q, b), pos(sym["buffer"], a), pos(sym["buffer"], b))
            left_out += ca.logic_and(ca.logic_and(within[b], overlap), ca.logic_not(taken))
        return ca.vertcat(*valid), left_out

    def _args(self) -> list[ca.MX]:
        s = self.system
        return [ca.MX.sym(nm, *x.shape) for nm, x in zip(STEP_INPUTS, (s.q, s.qd, s.t, s.p))]

    def _gather_function(self, latched: bool = False):
        """(q, qd, t, p[, mode]) -> kernel inputs and dropped; latched: also its relations Function."""
        s = self.system
        outs, dropped = self._gather()
        outs = outs + [dropped]
        args, names = [s.q, s.qd, s.t, s.p], STEP_INPUTS
        relations = None
        if latched:
            found = find_relations(outs)
            mode = ca.SX.sym("mode", len(found))
            z = ca.vertcat(*(switching_function(r) for r in found)) if found else ca.SX(0, 1)
            relations = ca.Function(f"{s.name}_gather_relations", args, [z, ca.vertcat(*found) if found else ca.SX(0, 1)])
            outs = replace_relations(outs, found, mode)
            args, names = [*args, mode], [*STEP_INPUTS, "mode"]
        gather = ca.Function(f"{s.name}_gather", args, outs, names, [*KERNEL_INPUTS, "dropped"])
        return gather, relations

    def _step_function(self) -> ca.Function:
        args = self._args()
        *gathered, dropped = self._gather_function()[0](*args)
        return self._stepped(self.kernel.map(self.structure.n_agents, "serial")(*gathered), dropped, args)

    def _stepped(self, outs, dropped, args, extra=()) -> ca.Function:
        qdd, lam, f_c, active, reg, g, f, _ = outs
        outs = [ca.densify(ca.vec(x)) for x in (qdd, lam, f_c, active, ca.mmax(reg), g, f, dropped)]
        names = [*STEP_INPUTS, *(nm for nm, _ in extra)]
        return ca.Function(f"{self.system.name}_kkt_step", [*args, *(x for _, x in extra)], outs, names, STEP_OUTPUTS)

    def latched(self) -> tuple[ca.Function, ca.Function]:
        """(step with a `mode` input, relations): the gather's relations (neighbour choice,
        navigation force) and every agent's kernel latched on its own copy of its pairs'
        relations (both agents of a pair see the same values, so they agree)."""
        n = self.structure.n_agents
        kernel, kernel_relations = agent_kernel(self.structure, self.slots, latched=True)
        gather, gather_relations = self._gather_function(latched=True)
        n_gather = gather.sparsity_in("mode").numel()
        n_kernel = kernel.sparsity_in("mode").numel()
        args = self._args()
        mode = ca.MX.sym("mode", n_gather + n_kernel * n)
        *gathered, dropped = gather(*args, mode[:n_gather])
        outs = kernel.map(n, "serial")(*gathered, ca.reshape(mode[n_gather:], n_kernel, n))
        step = self._stepped(outs, dropped, args, [("mode", mode)])
        # the kernel's relations are those of its inputs as the live (unlatched) gather gives them
        *live, _ = self._gather_function()[0](*args)
        z_k, r_k = kernel_relations.map(n, "serial")(*live)
        z_g, r_g = gather_relations(*args)
        relations = ca.Function(f"{self.system.name}_relations", args,
                                [ca.vertcat(z_g, ca.vec(z_k)), ca.vertcat(r_g, ca.vec(r_k))], STEP_INPUTS, ["z", "r"])
        return step, relations

    def __call__(self, q, qd, t: float, p=None) -> StepResult:
        return evaluate_step(self.step, q, qd, t, self.system.parameter_vector() if p is None else p)


def _overlap(pair: PairConstraint, dp: ca.SX, r_a: ca.SX, r_b: ca.SX) -> ca.SX:
    """Whether two buffers overlap: circles |dp| < r_a + r_b, rectangles on both axes."""
    if pair is norm_pair:
        return ca.sumsqr(dp) < (r_a[0] + r_b[0]) ** 2
    r = r_a + r_b
    return ca.logic_and(ca.fabs(dp[0]) < r[0], ca.fabs(dp[1]) < r[1])


def _neighbours(a: int, n_agents: int) -> list[int]:
    return [b for b in range(n_agents) if b != a]


def system_name(formulation: str, n_agents: int) -> str:
    """The C-safe name of the plain N-agent system of a formulation, e.g. component_centralized_n2."""
    return Structure(formulation, n_agents).name


def build_controller(formulation: str | Structure, n_agents: int | None = None) -> AgentController:
    """The control law of a Structure, or of a formulation (a canonical name) for n_agents agents."""
    structure = formulation if isinstance(formulation, Structure) else Structure(formulation, n_agents)
    structure = structure.normalized()
    if structure.engine == "crowd":
        from .crowd import CrowdController  # crowd.py builds on this module
        return CrowdController(structure)
    controller = DecentralizedController(structure) if structure.decentralized else centralized(structure)
    controller.formulation = structure.formulation
    controller.structure = structure
    return NoisyController(controller) if structure.noise else controller


def agent_parameters(system: System, mass, buffer, omega: float, zeta: float, **more) -> np.ndarray:
    """The agents' parameter vector from per-agent masses (N), buffers (N x 2) and any other
    parameters of the agent system by name (navigation, obstacles, sensing)."""
    values = {"mass": np.asarray(mass, float).ravel(), "buffer": np.asarray(buffer, float).reshape(-1),
              "omega": omega, "zeta": zeta}
    values.update({k: np.asarray(v, float).ravel() for k, v in more.items() if k in system.parameter_names})
    return system.parameter_vector(values)
