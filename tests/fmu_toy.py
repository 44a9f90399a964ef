"""Toy models of the FMU contract for tests/test_fmu_wrapper.py and tests/test_noise_draws.py.

A damped oscillator m x'' = -k x - c x' + F with an energy-like extra state (the work done by
the damper, e' = c v^2), outputs the position and the quality factor Q = sqrt(k m) / c (which
is infinite for c = 0: the model's way to produce a non-finite result), and one event
indicator z = x. The controller toy is y = -k u, plus a structurally zero output that
exercises the densification of sparse outputs. Two Model Exchange toys latch relations
(model.h): a bang-bang mass x'' = -a sign(x), and a chain of relays, each the latched value
of the one before, that exercises the NM + 1 bound of the relation iterations. The noisy
toys (tests/test_noise_draws.py) output the draws w of their step (model.h, "Noise").
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from gplc_sym.fmu import ModelInfo, Variable

GENERATOR = f"gplc-sym tests / CasADi {ca.__version__}"
PARAMETERS = (
    Variable("k", "spring stiffness", "N/m", 4.0),
    Variable("c", "damping coefficient", "N.s/m", 0.4),
    Variable("m", "mass", "kg", 1.0),
    Variable("x0", "initial position", "m", 1.0),
    Variable("v0", "initial velocity", "m/s", 0.0),
)
STATES = (
    Variable("x", "position", "m"),
    Variable("v", "velocity", "m/s"),
    Variable("e", "work done by the damper", "J"),
)


def oscillator_info(identifier: str, kind: str) -> ModelInfo:
    return ModelInfo(
        identifier=identifier,
        description="damped oscillator driven by a force",
        kind=kind,
        parameters=PARAMETERS,
        positive=(0, 2),
        states=STATES,
        state_start=(3, 4, -1),
        inputs=(Variable("F", "applied force", "N", 0.0),),
        outputs=(Variable("position", "x again, as an output", "m"), Variable("Q", "quality factor")),
        n_event_indicators=1,
        generator=GENERATOR,
    )


def oscillator(identifier: str, kind: str) -> tuple[ModelInfo, ca.Function]:
    p, t = ca.SX.sym("p", 5), ca.SX.sym("t")
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 1)
    k, c, m = p[0], p[1], p[2]
    position, velocity = x[0], x[1]
    dx = ca.vertcat(velocity, (-k * position - c * velocity + u[0]) / m, c * velocity**2)
    y = ca.vertcat(position, ca.sqrt(k * m) / c)
    function = ca.Function(f"{identifier}_model", [p, t, x, u], [dx, y, position],
                           ["p", "t", "x", "u"], ["dx", "y", "z"])
    return oscillator_info(identifier, kind), function


def oscillator_rhs(state: np.ndarray, k: float, c: float, m: float, force: float) -> np.ndarray:
    """The same ODE in numpy, written independently of the CasADi expression."""
    x, v, _ = state
    return np.array([v, (-k * x - c * v + force) / m, c * v * v])


def controller(identifier: str) -> tuple[ModelInfo, ca.Function]:
    p, t = ca.MX.sym("p", 1), ca.MX.sym("t")
    x, u = ca.MX.sym("x", 0, 1), ca.MX.sym("u", 1)
    y = ca.vertcat(-p[0] * u[0], ca.MX(1, 1))
    function = ca.Function(f"{identifier}_model", [p, t, x, u], [ca.MX(0, 1), y, ca.MX(0, 1)],
                           ["p", "t", "x", "u"], ["dx", "y", "z"])
    info = ModelInfo(
        identifier=identifier,
        description="proportional controller",
        kind="controller",
        parameters=(Variable("k", "gain", "N/m", 3.0),),
        positive=(0,),
        states=(),
        state_start=(),
        inputs=(Variable("u", "error", "m", 0.5),),
        outputs=(Variable("y", "command", "N"), Variable("zero", "structurally zero output")),
        n_event_indicators=0,
        generator=GENERATOR,
    )
    return info, function


def stateless(identifier: str, kind: str) -> tuple[ModelInfo, ca.Function]:
    """No parameters, states or inputs: every C table is empty but one.

    y = (t, sqrt(t - 1)) with a name that needs escaping in C ('?' trigraphs) and in FMI
    log messages ('%'); non-finite before t = 1. Model Exchange adds the event indicator t - 2.
    """
    t = ca.SX.sym("t")
    empty = [ca.SX.sym(name, 0, 1) for name in ("p", "x", "u")]
    z = ca.vertcat(t - 2) if kind == "me" else ca.SX(0, 1)
    function = ca.Function(f"{identifier}_model", [empty[0], t, empty[1], empty[2]],
                           [ca.SX(0, 1), ca.vertcat(t, ca.sqrt(t - 1)), z],
                           ["p", "t", "x", "u"], ["dx", "y", "z"])
    info = ModelInfo(
        identifier=identifier,
        description="outputs from time alone",
        kind=kind,
        parameters=(),
        positive=(),
        states=(),
        state_start=(),
        inputs=(),
        outputs=(Variable("clock", "time", "s"), Variable('root%??="', "sqrt(t - 1)")),
        n_event_indicators=z.numel(),
        generator=GENERATOR,
    )
    return info, function


def bang_bang(identifier: str) -> tuple[ModelInfo, ca.Function]:
    """x'' = -a while the latched relation x >= 0 holds, +a while it does not; z = x.

    From x0 > 0, v0 = 0 it swings between two parabolas (bang_bang_motion); from x0 = v0 = 0
    the relation starts true and the mass falls, x = -a t^2 / 2, forever: z leaves the
    switching surface without crossing it, so the relation is never re-evaluated.
    """
    p, t = ca.SX.sym("p", 3), ca.SX.sym("t")
    x, u, m = ca.SX.sym("x", 2), ca.SX.sym("u", 0, 1), ca.SX.sym("m", 1)
    force = ca.if_else(m[0] > 0.5, -p[0], p[0])
    function = ca.Function(f"{identifier}_model", [p, t, x, u, m],
                           [ca.vertcat(x[1], force), force, x[0], x[0] >= 0],
                           ["p", "t", "x", "u", "m"], ["dx", "y", "z", "r"])
    info = ModelInfo(
        identifier=identifier,
        description="unit mass pushed towards x = 0 by a force of constant magnitude",
        kind="me",
        parameters=(Variable("a", "force magnitude", "N", 1.0),
                    Variable("x0", "initial position", "m", 0.5),
                    Variable("v0", "initial velocity", "m/s", 0.0)),
        positive=(0,),
        states=(Variable("x", "position", "m"), Variable("v", "velocity", "m/s")),
        state_start=(1, 2),
        inputs=(),
        outputs=(Variable("force", "the force of the latched relation", "N"),),
        n_event_indicators=1,
        generator=GENERATOR,
        n_relations=1,
    )
    return info, function


def bang_bang_motion(t: np.ndarray, amplitude: float, a: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact (x, v) of bang_bang from x0 = amplitude > 0, v0 = 0: x crosses 0 at odd
    multiples of T = sqrt(2 amplitude / a) and the period is 4 T."""
    quarter = np.sqrt(2 * amplitude / a)
    phase = np.mod(t + quarter, 4 * quarter) - quarter  # in [-T, 3T); 0 at a maximum
    falling = phase < quarter
    x = np.where(falling, amplitude - a * phase**2 / 2, -amplitude + a * (phase - 2 * quarter)**2 / 2)
    v = np.where(falling, -a * phase, a * (phase - 2 * quarter))
    return x, v


RELAYS = 4


def relays(identifier: str) -> tuple[ModelInfo, ca.Function]:
    """A chain of RELAYS relations, r[i] = (m[i-1] > 0.5), outputs y = m, z = t - 1.

    Relay 0 switches on at t >= 1 and then holds itself on (r0 = t >= 1 or m0), so only a
    restart from m = 0 turns it off again. Each evaluation moves a change one relay down the
    chain: from m = 0 at t >= 1 it settles in exactly RELAYS + 1 evaluations, the bound of
    model.h. With the parameter `flip` set, the last relay negates itself once it is reached
    and the chain never settles.
    """
    p, t = ca.SX.sym("p", 1), ca.SX.sym("t")
    x, u, m = ca.SX.sym("x", 0, 1), ca.SX.sym("u", 0, 1), ca.SX.sym("m", RELAYS)
    first = ca.logic_or(t >= 1, m[0] > 0.5)
    last = ca.logic_and(m[RELAYS - 2] > 0.5, ca.logic_or(p[0] < 0.5, m[RELAYS - 1] < 0.5))
    r = ca.vertcat(first, *[m[i] > 0.5 for i in range(RELAYS - 2)], last)
    # relation i's switching function is z[i]; the relays that follow another one never cross
    z = ca.vertcat(t - 1, *[ca.SX(1.0)] * (RELAYS - 1))
    function = ca.Function(f"{identifier}_model", [p, t, x, u, m], [ca.SX(0, 1), m, z, r],
                           ["p", "t", "x", "u", "m"], ["dx", "y", "z", "r"])
    info = ModelInfo(
        identifier=identifier,
        description="a chain of latched relations",
        kind="me",
        parameters=(Variable("flip", "1: the last relay negates itself", start=0.0),),
        positive=(),
        states=(),
        state_start=(),
        inputs=(),
        outputs=tuple(Variable(f"relay{i}", f"latched relation {i}") for i in range(RELAYS)),
        n_event_indicators=RELAYS,
        generator=GENERATOR,
        n_relations=RELAYS,
    )
    return info, function


NOISE = 3
"""Draws per step of the noisy toys."""


def noisy(identifier: str, kind: str, n_noise: int = NOISE, relation: bool = False) -> tuple[ModelInfo, ca.Function]:
    """A model with noise (model.h, "Noise"): outputs y = w, the draws of the step.

    cs and me integrate x' = w[0] from x = 0, so x is the sum of h w_k[0] over the steps; a
    controller has the input u and outputs w[0] + u and the rest of w. `relation` (me only)
    adds the latched relation x >= 0 (z = x) and the output `sign`, its latched value. me and
    controller take the noise step h as their parameter `h`; cs holds its noise over `step`.
    """
    sx = ca.SX.sym
    t, w = sx("t"), sx("w", n_noise)
    timed = kind != "cs"
    p = sx("p", 2 if timed else 1)
    parameters = (Variable("seed", "seed of the draws"),) + (
        (Variable("h", "step the noise is held over", "s", 0.1),) if timed else ())
    if kind == "controller":
        x, u = sx("x", 0, 1), sx("u", 1)
        y = ca.vertcat(w[0] + u[0], w[1:])
        inputs_in, dx = [p, t, x, u], ca.SX(0, 1)
        states, inputs = (), (Variable("u", "added to the first draw", start=0.0),)
    else:
        x, u = sx("x", 1), sx("u", 0, 1)
        y, inputs_in, dx = w, [p, t, x, u], w[0]
        states, inputs = (Variable("x", "the integral of w[0]"),), ()
    outputs = tuple(Variable(f"w{i}", f"draw {i} of the step") for i in range(n_noise))
    names_in, z, extra = ["p", "t", "x", "u"], ca.SX(0, 1), []
    if relation:
        m = sx("m", 1)
        inputs_in, names_in = inputs_in + [m], names_in + ["m"]
        y, z, extra = ca.vertcat(y, m[0]), x[0], [x[0] >= 0]
        outputs += (Variable("sign", "the latched relation x >= 0"),)
    function = ca.Function(f"{identifier}_model", inputs_in + [w], [dx, y, z, *extra],
                           names_in + ["w"], ["dx", "y", "z", *(["r"] if relation else [])])
    info = ModelInfo(
        identifier=identifier,
        description="the draws of the noise, integrated",
        kind=kind,
        parameters=parameters,
        positive=(),
        states=states,
        state_start=(-1,) * len(states),
        inputs=inputs,
        outputs=outputs,
        n_event_indicators=int(z.numel()),
        generator=GENERATOR,
        n_relations=int(relation),
        n_noise=n_noise,
        noise_seed=0,
        noise_step=1 if timed else -1,
    )
    return info, function


def wide_controller(identifier: str, n_noise: int) -> tuple[ModelInfo, ca.Function]:
    """A controller with many draws per step and two outputs: w[0] + u and the last draw."""
    info, _ = noisy(identifier, "controller", n_noise=2)
    p, t, x, u, w = (ca.SX.sym("p", 2), ca.SX.sym("t"), ca.SX.sym("x", 0, 1), ca.SX.sym("u", 1),
                     ca.SX.sym("w", n_noise))
    function = ca.Function(f"{identifier}_model", [p, t, x, u, w],
                           [ca.SX(0, 1), ca.vertcat(w[0] + u[0], w[n_noise - 1]), ca.SX(0, 1)],
                           ["p", "t", "x", "u", "w"], ["dx", "y", "z"])
    outputs = (Variable("first", "w[0] + u"), Variable("last", f"w[{n_noise - 1}]"))
    return dataclasses.replace(info, n_noise=n_noise, outputs=outputs), function


FMI_ERROR = 3


def start(fmu, parameters: dict[int, float] | None = None, start_time: float = 0.0, reset: bool = False) -> None:
    """(reset() and) initialize an FMU instance with the given parameter values by reference."""
    if reset:
        fmu.reset()
    fmu.setupExperiment(startTime=start_time)
    if parameters:
        fmu.setReal(list(parameters), list(parameters.values()))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def fails(call, capsys, message: str) -> None:
    """`call` must fail with fmi2Error and log `message` (fmpy prints the FMU's log)."""
    capsys.readouterr()
    with pytest.raises(FMICallException) as failure:
        call()
    assert failure.value.status == FMI_ERROR
    logged = capsys.readouterr().out
    assert message in logged, logged
