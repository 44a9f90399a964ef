"""GPLC controllers as FMU models: the `<id>_model(p, t, x, u) -> (dx, y, z)` contract of model.h.

Three models come from one multi-agent control law:
- closed loop (`cs`, `me`): states [q, qd, E], the control law inside, energy as in the
  Python reference; for `me` every relation of the law is latched between events and its
  switching function is an event indicator (relations.py), so the importer's solver stops at
  every activation boundary, branch switch and overlap edge;
- `controller`: inputs q, qd; outputs the control forces, the active count and the multipliers;
- `plant`: planar double integrators driven by force inputs, to co-simulate with `controller`.
Every model takes mass, buffer, omega, zeta and the initial state as parameters, so a sweep
never rebuilds.
"""

from __future__ import annotations

import casadi as ca

from ..formulations import AgentController
from ..kkt import Controller
from .contract import MODEL_INPUTS, MODEL_OUTPUTS, ModelInfo, Variable


def _agent_variables(n_agents: int, fields: list[tuple[str, str, str | None]], start=None) -> list[Variable]:
    return [Variable(f"agent[{i}].{name}", f"{desc} of agent {i}", unit, start(i, k) if start else 0.0)
            for i in range(n_agents) for k, (name, desc, unit) in enumerate(fields)]


POSITION = [("x", "x position", "m"), ("y", "y position", "m")]
VELOCITY = [("vx", "x velocity", "m/s"), ("vy", "y velocity", "m/s")]
FORCE = [("fx", "x control force", "N"), ("fy", "y control force", "N")]


def _law_parameters(controller: AgentController, p=None) -> list[Variable]:
    """The control law's own parameters (mass, buffer, omega, zeta); defaults `p` or the system's."""
    s = controller.system
    n = s.n // 2
    p = s.parameter_vector() if p is None else p
    sl = s.parameter_slices()
    mass = [Variable(f"agent[{i}].mass", f"mass of agent {i}", "kg", float(p[sl['mass']][i])) for i in range(n)]
    buf = p[sl["buffer"]]
    buffer = [Variable(f"agent[{i}].buffer_{ax}", f"buffer half-size along {ax} (radius for norm-based) of agent {i}",
                       "m", float(buf[2 * i + k])) for i in range(n) for k, ax in enumerate("xy")]
    return mass + buffer + [Variable("omega", "natural frequency of the constraint oscillator", "rad/s", float(p[sl["omega"]][0])),
                            Variable("zeta", "damping ratio of the constraint oscillator", None, float(p[sl["zeta"]][0]))]


def _initial_parameters(n_agents: int, q0=None, qd0=None) -> list[Variable]:
    q0 = q0 if q0 is not None else [0.0] * (2 * n_agents)
    qd0 = qd0 if qd0 is not None else [0.0] * (2 * n_agents)
    start = _agent_variables(n_agents, [("x0", "initial x position", "m"), ("y0", "initial y position", "m")],
                             lambda i, k: float(q0[2 * i + k]))
    speed = _agent_variables(n_agents, [("vx0", "initial x velocity", "m/s"), ("vy0", "initial y velocity", "m/s")],
                             lambda i, k: float(qd0[2 * i + k]))
    return start + speed


def _row_outputs(controller: AgentController) -> list[Variable]:
    """Outputs after the forces: counts, then per candidate row its multiplier, value, activity."""
    rows = [Variable(f"constraint[{k}].{what}", f"{desc} of row {name}", None)
            for what, desc in (("lambda", "multiplier"), ("value", "constraint value g"), ("active", "1 when active"))
            for k, name in enumerate(controller.names)]
    return ([Variable("active_count", "number of active constraint rows", None),
             Variable("regularized", "1 when the KKT step depended on its regularization", None)] + rows)


def _state_variables(n_agents: int) -> list[Variable]:
    return (_agent_variables(n_agents, POSITION) + _agent_variables(n_agents, VELOCITY)
            + [Variable("energy", "work done by the control forces since t = 0", "J")])


def closed_loop(controller: AgentController, kind: str, identifier: str, generator: str,
                p=None, q0=None, qd0=None) -> tuple[ModelInfo, ca.Function]:
    """Agents and their control law in one model, for co-simulation or model exchange."""
    s = controller.system
    n = s.n // 2
    law = _law_parameters(controller, p)
    params = law + _initial_parameters(n, q0, qd0)
    p_law, p_init = ca.MX.sym("p_law", len(law)), ca.MX.sym("p_init", 4 * n)
    t, x, u = ca.MX.sym("t"), ca.MX.sym("x", 4 * n + 1), ca.MX.sym("u", 0)
    q, qd = x[:2 * n], x[2 * n:4 * n]
    inputs, extra_out, n_relations = [ca.vertcat(p_law, p_init), t, x, u], [], 0
    if kind == "me":   # relations latched between events: the solver sees a smooth law
        step, relations = controller.latched()
        n_relations = step.sparsity_in("mode").numel()
    if n_relations:    # (a law without any relation, e.g. one agent, has nothing to latch)
        m = ca.MX.sym("m", n_relations)
        qdd, lam, f_c, active, regularized, g = step(q, qd, t, p_law, m)
        z, r = relations(q, qd, t, p_law)
        inputs.append(m)
        extra_out = [r]
    else:
        qdd, lam, f_c, active, regularized, g = controller.step(q, qd, t, p_law)
        z = ca.MX(0, 1)
    dx = ca.vertcat(qd, qdd, ca.dot(f_c, qd))
    y = ca.vertcat(f_c, ca.sum1(active), regularized, lam, g, active)
    function = _model_function(identifier, inputs, [dx, y, z, *extra_out])
    n_law = len(law)
    info = ModelInfo(
        identifier=identifier, kind=kind,
        description=f"{n} agents under GPLC control ({controller.formulation}), closed loop",
        parameters=tuple(params), positive=tuple(range(n_law)),
        states=tuple(_state_variables(n)), state_start=tuple(range(n_law, n_law + 4 * n)) + (-1,),
        inputs=(), outputs=tuple(_agent_variables(n, FORCE) + _row_outputs(controller)),
        n_event_indicators=int(z.numel()), generator=generator, n_relations=n_relations)
    return info, function


def _model_function(identifier: str, inputs: list, outputs: list) -> ca.Function:
    """The contract's Function: named `<id>_model`, (p, t, x, u[, m]) -> (dx, y, z[, r]), dense."""
    names_in = [*MODEL_INPUTS, "m"][:len(inputs)]
    names_out = [*MODEL_OUTPUTS, "r"][:len(outputs)]
    return ca.Function(f"{identifier}_model", inputs, [ca.densify(o) for o in outputs], names_in, names_out)


def controller_only(controller: AgentController, identifier: str, generator: str,
                    p=None) -> tuple[ModelInfo, ca.Function]:
    """The agents' control law alone: positions and velocities in, forces and multipliers out."""
    n = controller.system.n // 2
    law = _law_parameters(controller, p)
    return _controller_model(
        controller, identifier, generator, law, tuple(range(len(law))),
        _agent_variables(n, POSITION) + _agent_variables(n, VELOCITY), _agent_variables(n, FORCE),
        f"GPLC controller for {n} agents ({controller.formulation}): measured states in, control forces out")


def system_controller(controller: Controller, identifier: str, generator: str) -> tuple[ModelInfo, ca.Function]:
    """Any System's control law alone, for a user's own plant: q, qd in; f_c and rows out.

    Parameters keep the system's names (`L`, or `w[0]`, `w[1]` for a vector) and defaults; the
    FMU's time is the law's t, so time-dependent constraints follow the importer's clock.
    """
    s = controller.system
    defaults = s.parameter_vector()
    params = []
    for name, sl in s.parameter_slices().items():
        size = sl.stop - sl.start
        params += [Variable(name if size == 1 else f"{name}[{k}]", f"parameter {name}", None, float(defaults[sl.start + k]))
                   for k in range(size)]
    coordinates = [Variable(f"q[{i}]", f"coordinate {i}") for i in range(s.n)]
    velocities = [Variable(f"qd[{i}]", f"velocity of coordinate {i}") for i in range(s.n)]
    forces = [Variable(f"f_c[{i}]", f"control force on coordinate {i}") for i in range(s.n)]
    return _controller_model(controller, identifier, generator, params, (), coordinates + velocities, forces,
                             f"GPLC controller of system {s.name}: coordinates and velocities in, control forces out")


def _controller_model(controller, identifier: str, generator: str, params: list[Variable], positive: tuple,
                      measured: list[Variable], forces: list[Variable], description: str) -> tuple[ModelInfo, ca.Function]:
    n = controller.system.n
    p, t, x, u = ca.MX.sym("p", len(params)), ca.MX.sym("t"), ca.MX.sym("x", 0), ca.MX.sym("u", 2 * n)
    _, lam, f_c, active, regularized, g = controller.step(u[:n], u[n:], t, p)
    function = _model_function(identifier, [p, t, x, u],
                               [ca.MX(0, 1), ca.vertcat(f_c, ca.sum1(active), regularized, lam, g, active), ca.MX(0, 1)])
    info = ModelInfo(
        identifier=identifier, kind="controller", description=description,
        parameters=tuple(params), positive=positive, states=(), state_start=(),
        inputs=tuple(measured), outputs=tuple(forces + _row_outputs(controller)),
        n_event_indicators=0, generator=generator)
    return info, function


def plant(n_agents: int, identifier: str, generator: str, masses=None, q0=None, qd0=None) -> tuple[ModelInfo, ca.Function]:
    """Planar double integrators driven by force inputs (eq. 15), co-simulation partner of a controller."""
    n = n_agents
    masses = masses if masses is not None else [10.0] * n
    mass = [Variable(f"agent[{i}].mass", f"mass of agent {i}", "kg", float(masses[i])) for i in range(n)]
    params = mass + _initial_parameters(n, q0, qd0)
    p, t = ca.SX.sym("p", len(params)), ca.SX.sym("t")
    x, u = ca.SX.sym("x", 4 * n + 1), ca.SX.sym("u", 2 * n)
    qd = x[2 * n:4 * n]
    m2 = ca.vec(ca.repmat(p[:n].T, 2, 1))
    dx = ca.vertcat(qd, u / m2, ca.dot(u, qd))
    function = _model_function(identifier, [p, t, x, u], [dx, x, ca.SX(0, 1)])
    states = _state_variables(n)
    info = ModelInfo(
        identifier=identifier, kind="cs",
        description=f"{n} planar double-integrator agents with force inputs",
        parameters=tuple(params), positive=tuple(range(n)),
        states=tuple(Variable(v.name + "_state", v.description, v.unit) for v in states),
        state_start=tuple(range(n, 5 * n)) + (-1,),
        inputs=tuple(_agent_variables(n, [("fx", "x force", "N"), ("fy", "y force", "N")])),
        outputs=tuple(states), n_event_indicators=0, generator=generator)
    return info, function
