"""GPLC laws as FMU models: the `<id>_model(p, t, x, u) -> (dx, y, z)` contract of model.h.

Three models come from any law (agents of a formulation, or a user's System), named by
variables.py:
- closed loop (`cs`, `me`): states [q, qd, E], the control law inside, energy as in the
  Python reference; for `me` every relation of the law is latched between events and its
  switching function is an event indicator (relations.py), so the importer's solver stops at
  every activation boundary, branch switch and overlap edge;
- `controller`: inputs q, qd; outputs the control force f_c, the applied force f the law
  assumed, the counts and the rows;
- `plant`: the System's own dynamics M(q) qdd = f(q, qd, t) + u driven by a control-force
  input u, states [q, qd, E] with E the work of u; the co-simulation partner of `controller`.
Every model takes the law's parameters and the initial state as parameters, so a sweep never
rebuilds.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..formulations import NORM_BASED as NORM_FORMULATIONS
from ..laws import Law
from .contract import MODEL_INPUTS, MODEL_OUTPUTS, ModelInfo, Variable
from .variables import NOISE_STEP, naming, row_outputs


def _model_function(identifier: str, inputs: list, outputs: list, noisy: bool = False) -> ca.Function:
    """The contract's Function: named `<id>_model`, (p, t, x, u[, m][, w]) -> (dx, y, z[, r]), dense."""
    names_in = [*MODEL_INPUTS, "m"][:len(inputs) - noisy] + (["w"] if noisy else [])
    names_out = [*MODEL_OUTPUTS, "r"][:len(outputs)]
    return ca.Function(f"{identifier}_model", inputs, [ca.densify(o) for o in outputs], names_in, names_out)


def _noise(law: Law, params: list[Variable], timed: bool) -> tuple[list[Variable], list[ca.MX], dict]:
    """A noisy law's extra parameter, model input and contract fields (contract.ModelInfo).

    The FMU draws the standard normals of each integration step itself (SPEC 9); `timed` kinds
    (me, controller) have no RK4 step of their own and take the noise step h as a parameter.
    """
    if law.seed is None:
        return [], [], {}
    step = [Variable(NOISE_STEP, "integration step over which the noise is held", "s",
                     float(law.parameters.get("step", 0.005)))] if timed else []
    seed = [v.name for v in params].index("seed")
    fields = {"n_noise": law.controller.n_draws, "noise_seed": seed, "noise_step": len(params) if timed else -1}
    return step, [ca.MX.sym("w", law.controller.n_draws)], fields


def _positive(law: Law, slices: dict[str, slice]) -> tuple[int, ...]:
    """The parameters the FMU refuses unless > 0 (variables.Naming.positive)."""
    return naming(law.is_agents).positive(slices)


def _describe(law: Law, what: str) -> str:
    who = f"{law.layout.n_agents} agents ({law.formulation})" if law.is_agents else f"system {law.formulation[7:]}"
    return f"{who} under GPLC control, {what}"


def _law_outputs(f_c, f, active, regularized, dropped, lam, g) -> ca.MX:
    """y of a closed loop or controller: forces, then the rows in variables.law_output_names' order."""
    return ca.vertcat(f_c, f, ca.sum1(active), regularized, dropped, lam, g, active)


def closed_loop(law: Law, kind: str, identifier: str, generator: str) -> tuple[ModelInfo, ca.Function]:
    """The law and its system in one model, for co-simulation or model exchange."""
    controller, n, names = law.controller, law.n, naming(law.is_agents)
    s = controller.system
    params = names.parameters(s.parameter_slices(), law.p)
    step_parameter, w, noise = _noise(law, params, timed=kind == "me")
    params += step_parameter
    initial = names.initial_state(law.q0, law.qd0)
    p_all, p_init = ca.MX.sym("p_law", len(params)), ca.MX.sym("p_init", 2 * n)
    p_law = p_all[:len(params) - len(step_parameter)]
    t, x, u = ca.MX.sym("t"), ca.MX.sym("x", 2 * n + 1), ca.MX.sym("u", 0)
    q, qd = x[:n], x[n:2 * n]
    inputs, extra_out, n_relations = [ca.vertcat(p_all, p_init), t, x, u], [], 0
    if kind == "me":   # relations latched between events: the solver sees a smooth law
        step, relations = controller.latched()
        n_relations = step.sparsity_in("mode").numel()
    if n_relations:    # (a law without any relation, e.g. one agent, has nothing to latch)
        m = ca.MX.sym("m", n_relations)
        qdd, lam, f_c, active, regularized, g, f, dropped = step(q, qd, t, p_law, m, *w)
        z, r = relations(q, qd, t, p_law, *w)
        inputs.append(m)
        extra_out = [r]
    else:
        qdd, lam, f_c, active, regularized, g, f, dropped = controller.step(q, qd, t, p_law, *w)
        z = ca.MX(0, 1)
    dx = ca.vertcat(qd, qdd, ca.dot(f_c, qd))
    y = _law_outputs(f_c, f, active, regularized, dropped, lam, g)
    function = _model_function(identifier, inputs + w, [dx, y, z, *extra_out], noisy=bool(w))
    n_law = len(params)
    info = ModelInfo(
        identifier=identifier, kind=kind, description=_describe(law, "closed loop"),
        parameters=tuple(params + initial), positive=_positive(law, s.parameter_slices()),
        states=tuple(names.states(n)), state_start=tuple(range(n_law, n_law + 2 * n)) + (-1,),
        inputs=(), outputs=tuple(names.forces(n) + row_outputs(law.names)),
        n_event_indicators=int(z.numel()), generator=generator, n_relations=n_relations, **noise)
    return info, function


def controller_only(law: Law, identifier: str, generator: str) -> tuple[ModelInfo, ca.Function]:
    """The law alone: measured coordinates and velocities in; forces and rows out.

    The FMU's time is the law's t, so time-dependent constraints follow the importer's clock.
    """
    controller, n, names = law.controller, law.n, naming(law.is_agents)
    params = names.parameters(controller.system.parameter_slices(), law.p)
    step_parameter, w, noise = _noise(law, params, timed=True)
    p, t, x, u = ca.MX.sym("p", len(params) + len(step_parameter)), ca.MX.sym("t"), ca.MX.sym("x", 0), ca.MX.sym("u", 2 * n)
    _, lam, f_c, active, regularized, g, f, dropped = controller.step(u[:n], u[n:], t, p[:len(params)], *w)
    y = _law_outputs(f_c, f, active, regularized, dropped, lam, g)
    function = _model_function(identifier, [p, t, x, u, *w], [ca.MX(0, 1), y, ca.MX(0, 1)], noisy=bool(w))
    params += step_parameter
    measured = names.coordinates(range(n)) + names.velocities(range(n))
    info = ModelInfo(
        identifier=identifier, kind="controller",
        description=_describe(law, "the controller alone: measured states in, forces out"),
        parameters=tuple(params), positive=_positive(law, controller.system.parameter_slices()),
        states=(), state_start=(),
        inputs=tuple(measured), outputs=tuple(names.forces(n) + row_outputs(law.names)),
        n_event_indicators=0, generator=generator, **noise)
    return info, function


def plant(law: Law, identifier: str, generator: str) -> tuple[ModelInfo, ca.Function]:
    """The system's dynamics under the controller's forces, states [q, qd, E], E the work of u_c.

    A user's System: M(q) qdd = f(q, qd, t) + u_c; its applied force is physics (gravity), so
    the plant computes it from its own, true state. Agents: M qdd = u_f + u_c; their applied
    force is the navigation command, computed by the controller from what it measures (SPEC 9),
    so it is an input like the control force and cannot be dropped on the way.
    Only the parameters that M (or a System's f) depends on are the plant's (an agent plant
    takes the masses, not the buffers or the oscillator's omega and zeta).
    """
    s, n, names = law.controller.system, law.n, naming(law.is_agents)
    physics = s.mass_matrix if law.is_agents else ca.vertcat(ca.vec(s.mass_matrix), s.forces)
    slices = {name: sl for name, sl in s.parameter_slices().items() if ca.depends_on(physics, s.p[sl])}
    own, k = {}, 0  # the plant's parameters, renumbered in its own vector
    for name, sl in slices.items():
        own[name] = slice(k, k + sl.stop - sl.start)
        k += sl.stop - sl.start
    values = np.concatenate([law.p[sl] for sl in slices.values()]) if slices else np.zeros(0)
    params = names.parameters(own, values)
    p_own = ca.SX.sym("p", len(params))
    p_full = ca.SX(ca.DM(law.p))  # the law's values where the plant has no parameter of its own
    for name, sl in slices.items():
        p_full[sl] = p_own[own[name]]
    p_init, t = ca.SX.sym("p_init", 2 * n), ca.SX.sym("t")
    x, u = ca.SX.sym("x", 2 * n + 1), ca.SX.sym("u", 2 * n if law.is_agents else n)
    q, qd, u_c = x[:n], x[n:2 * n], u[:n]
    M, f = ca.substitute([s.mass_matrix, s.forces], [s.q, s.qd, s.t, s.p], [q, qd, t, p_full])
    if law.is_agents:
        f = u[n:]
    dx = ca.vertcat(qd, ca.solve(M, f + u_c), ca.dot(u_c, qd))
    function = _model_function(identifier, [ca.vertcat(p_own, p_init), t, x, u], [dx, ca.SX(0, 1), ca.SX(0, 1)])
    initial = names.initial_state(law.q0, law.qd0)
    info = ModelInfo(
        identifier=identifier, kind="cs", description=_describe(law, "the plant alone: control forces in"),
        parameters=tuple(params + initial), positive=_positive(law, own),
        states=tuple(names.states(n)), state_start=tuple(range(len(params), len(params) + 2 * n)) + (-1,),
        inputs=tuple(names.forces(n) if law.is_agents else names.control_forces(range(n))), outputs=(),
        n_event_indicators=0, generator=generator)
    return info, function


def crowd(law: Law, kind: str, identifier: str, generator: str) -> tuple[ModelInfo, list[ca.Function]]:
    """A crowd law's model (kinds cs, me, controller): crowd.c over the law's generated Functions.

    The variables are those of closed_loop and controller_only, without rows (a crowd names
    none). Model exchange sees the law unlatched: its relations (which pairs overlap, who is a
    neighbour) change with the state and are not event indicators, so the importer's step
    control alone resolves the switches.
    """
    controller, n, names = law.controller, law.n, naming(True)
    slices = controller.system.parameter_slices()
    params = names.parameters(slices, law.p)
    functions = list(controller.functions.values())
    outputs = tuple(names.forces(n) + row_outputs([]))
    common = dict(identifier=identifier, kind=kind, parameters=tuple(params), positive=_positive(law, slices),
                  outputs=outputs, n_event_indicators=0, generator=generator, driver="crowd",
                  driver_config=_crowd_config(law, kind, identifier, functions))
    if kind == "controller":
        measured = names.coordinates(range(n)) + names.velocities(range(n))
        info = ModelInfo(description=_describe(law, "the controller alone: measured states in, forces out"),
                         states=(), state_start=(), inputs=tuple(measured), **common)
    else:
        initial = names.initial_state(law.q0, law.qd0)
        info = ModelInfo(description=_describe(law, "closed loop"), states=tuple(names.states(n)),
                         state_start=tuple(range(len(params), len(params) + 2 * n)) + (-1,), inputs=(),
                         **{**common, "parameters": tuple(params + initial)})
    return info, functions


def _crowd_config(law: Law, kind: str, identifier: str, functions: list[ca.Function]) -> str:
    """crowd_config.h: what crowd.c needs to know of one crowd law (crowd.c's header)."""
    st, controller = law.controller.structure, law.controller
    slices = controller.system.parameter_slices()
    role = {role: f"{controller.prefix}_{role}" for role in ("preferred", "right_hand", "turned", "clearance",
                                                            "navigation", "pair_rows", "obstacle_rows")}
    macros = {
        "CROWD_N": st.n_agents, "CROWD_K": st.slots if st.decentralized else 0, "CROWD_M": st.n_obstacles,
        "CROWD_L": st.n_knots, "CROWD_NORM": int(st.formulation in NORM_FORMULATIONS),
        "CROWD_DECENTRALIZED": int(st.decentralized), "CROWD_RIGHT_HAND": int(st.right_hand),
        "CROWD_CLEAR": int(st.keeps_clear),
        "CROWD_SENSING": int(st.sensing and st.decentralized), "CROWD_CONTROLLER": int(kind == "controller"),
        "CROWD_RPP": 1 if st.formulation in NORM_FORMULATIONS else 2,
    }
    macros.update({f"CROWD_P_{name.upper()}": sl.start for name, sl in slices.items()})
    present = {f.name() for f in functions}
    macros.update({f"CROWD_FN_{r.upper()}": name for r, name in role.items() if name in present})
    kernels = [f"{controller.prefix}_kernel{m}" for m in range(st.slots + 1)] if st.decentralized else []
    macros["CROWD_KERNELS"] = "{" + ", ".join(kernels) + "}" if kernels else "{0}"
    macros["CROWD_WORKS"] = "{" + ", ".join(f"{f.name()}_work" for f in functions) + "}"
    return ("/* crowd_config.h - one crowd law for crowd.c, written by gplc_sym/fmu/models.py. */\n"
            "#ifndef GPLC_CROWD_CONFIG_H\n#define GPLC_CROWD_CONFIG_H\n\n"
            f'#include "{identifier}.h"\n\n'
            + "".join(f"#define {k} {v}\n" for k, v in macros.items()) + "\n#endif\n")


def crowd_plant(law: Law, identifier: str, generator: str) -> tuple[ModelInfo, list[ca.Function]]:
    """plant() for a crowd: M qdd = u_f + u_c written on whole vectors, so its C loops over the
    agents and does not grow with N (the symbolic plant unrolls every agent)."""
    n, names, n_agents = law.n, naming(True), law.layout.n_agents
    slices = {"mass": slice(0, n_agents)}
    values = law.p[law.controller.system.parameter_slices()["mass"]]
    params = names.parameters(slices, values)
    p, t = ca.MX.sym("p", n_agents + 2 * n), ca.MX.sym("t")
    x, u = ca.MX.sym("x", 2 * n + 1), ca.MX.sym("u", 2 * n)
    mass = ca.vec(ca.repmat(ca.transpose(p[:n_agents]), 2, 1))
    qd, u_c = x[n:2 * n], u[:n]
    dx = ca.vertcat(qd, (u_c + u[n:]) / mass, ca.dot(u_c, qd))
    function = _model_function(identifier, [p, t, x, u], [dx, ca.MX(0, 1), ca.MX(0, 1)])
    initial = names.initial_state(law.q0, law.qd0)
    info = ModelInfo(
        identifier=identifier, kind="cs", description=_describe(law, "the plant alone: control forces in"),
        parameters=tuple(params + initial), positive=_positive(law, slices),
        states=tuple(names.states(n)), state_start=tuple(range(len(params), len(params) + 2 * n)) + (-1,),
        inputs=tuple(names.forces(n)), outputs=(), n_event_indicators=0, generator=generator)
    return info, [function]
