"""Toy models of the FMU contract for tests/test_fmu_wrapper.py.

A damped oscillator m x'' = -k x - c x' + F with an energy-like extra state (the work done by
the damper, e' = c v^2), outputs the position and the quality factor Q = sqrt(k m) / c (which
is infinite for c = 0: the model's way to produce a non-finite result), and one event
indicator z = x. The controller toy is y = -k u, plus a structurally zero output that
exercises the densification of sparse outputs.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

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
