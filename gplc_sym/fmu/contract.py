"""The model contract on the Python side (its C side is model.h).

A model is ONE CasADi Function `<identifier>_model(p, t, x, u) -> (dx, y, z)` or, for a
Model Exchange model with latched relations, `<identifier>_model(p, t, x, u, m) -> (dx, y,
z, r)` (model.h gives the semantics); `ModelInfo` names and describes its variables.
Everything here is checked before any C is written, so a bad model fails in Python with a
message that names the culprit, not in the C compiler or, worse, inside an importer.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import casadi as ca

KINDS = ("cs", "me", "controller")
MODEL_INPUTS = ("p", "t", "x", "u")
MODEL_OUTPUTS = ("dx", "y", "z")
# The extra input and output of a model with latched relations (model.h).
RELATION_INPUT, RELATION_OUTPUT = "m", "r"
STEP_NAME = "step"

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class Variable:
    """One scalar variable; for a parameter `start` is its default value."""

    name: str
    description: str = ""
    unit: str | None = None
    start: float = 0.0


@dataclass(frozen=True)
class ModelInfo:
    """What an FMU needs to know about a model besides its CasADi Function.

    kind: "cs" (Co-Simulation; the FMU integrates the states with RK4), "me" (Model Exchange)
    or "controller" (Co-Simulation without states: outputs follow parameters and inputs).
    positive: indices of the parameters that must be > 0. state_start: per state, the index of
    the parameter holding its initial value, or -1 for 0.0. n_relations: how many latched
    relations the model function takes as `m` and returns as `r` (kind "me" only; model.h).
    """

    identifier: str
    description: str
    kind: str
    parameters: tuple[Variable, ...]
    positive: tuple[int, ...]
    states: tuple[Variable, ...]
    state_start: tuple[int, ...]
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    n_event_indicators: int
    generator: str
    n_relations: int = 0


def model_name(info: ModelInfo) -> str:
    """The CasADi Function name the contract requires; it prefixes every C entry point."""
    return f"{info.identifier}_model"


def model_signature(info: ModelInfo) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The names of the model function's inputs and outputs; relations add m and r."""
    if info.n_relations > 0:
        return (*MODEL_INPUTS, RELATION_INPUT), (*MODEL_OUTPUTS, RELATION_OUTPUT)
    return MODEL_INPUTS, MODEL_OUTPUTS


def derivative_name(state: Variable) -> str:
    return f"der({state.name})"


def variable_names(info: ModelInfo) -> list[str]:
    """All variable names in value-reference order (model.h)."""
    step = [STEP_NAME] if info.kind == "cs" else []
    return (
        [v.name for v in info.parameters]
        + step
        + [v.name for v in info.states]
        + [derivative_name(v) for v in info.states]
        + [v.name for v in info.inputs]
        + [v.name for v in info.outputs]
    )


def check_info(info: ModelInfo, step: float) -> None:
    """Raise ValueError unless `info` (and, for kind "cs", the default `step`) is usable."""
    where = f"model {info.identifier!r}"
    if not _IDENTIFIER.match(info.identifier):
        raise ValueError(f"{where}: identifier must match [A-Za-z_][A-Za-z0-9_]*")
    if info.kind not in KINDS:
        raise ValueError(f"{where}: kind {info.kind!r} is not one of {', '.join(KINDS)}")
    if info.kind == "controller" and info.states:
        raise ValueError(f"{where}: a controller has no states (it has {len(info.states)})")
    if info.kind == "cs" and not info.states:
        raise ValueError(f"{where}: kind 'cs' integrates states but there are none; use 'controller'")
    if info.kind == "cs" and not (math.isfinite(step) and step > 0):
        raise ValueError(f"{where}: step = {step!r} must be finite and > 0")
    if info.n_event_indicators < 0:
        raise ValueError(f"{where}: n_event_indicators = {info.n_event_indicators} is negative")
    if info.n_relations < 0:
        raise ValueError(f"{where}: n_relations = {info.n_relations} is negative")
    if info.n_relations > 0 and info.kind != "me":
        raise ValueError(f"{where}: only kind 'me' can latch relations (n_relations = "
                         f"{info.n_relations}, kind {info.kind!r})")
    if info.n_event_indicators < info.n_relations:
        raise ValueError(f"{where}: the first n_relations = {info.n_relations} event indicators are the "
                         f"relations' switching functions, but there are only {info.n_event_indicators}")
    if not info.outputs and not info.states:
        raise ValueError(f"{where}: a model needs at least one output or state")
    n_p = len(info.parameters)
    if len(info.state_start) != len(info.states):
        raise ValueError(f"{where}: {len(info.state_start)} state_start entries for {len(info.states)} states")
    for state, index in zip(info.states, info.state_start):
        if not -1 <= index < n_p:
            raise ValueError(f"{where}: state {state.name!r} starts from parameter index {index}, "
                             f"not -1 or in [0, {n_p})")
    if len(set(info.positive)) != len(info.positive) or any(not 0 <= i < n_p for i in info.positive):
        raise ValueError(f"{where}: positive = {info.positive} must be distinct indices in [0, {n_p})")
    for index in info.positive:
        parameter = info.parameters[index]
        if not parameter.start > 0:
            raise ValueError(f"{where}: parameter {parameter.name!r} must be > 0 but defaults to {parameter.start!r}")
    _check_variables(info, where)


def _check_variables(info: ModelInfo, where: str) -> None:
    """Names unique and printable, starts finite."""
    names = variable_names(info)
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"{where}: variable names used twice: {', '.join(duplicates)}")
    for variable in (*info.parameters, *info.states, *info.inputs, *info.outputs):
        if not variable.name or not variable.name.isprintable():
            raise ValueError(f"{where}: variable name {variable.name!r} must be non-empty printable text")
        if not math.isfinite(variable.start):
            raise ValueError(f"{where}: variable {variable.name!r} has a non-finite start {variable.start!r}")


def check_function(info: ModelInfo, function: ca.Function) -> None:
    """Raise ValueError unless `function` has the contract's name, signature and dense shapes.

    Dense matters: CasADi's C writes only structural nonzeros into an output array, so a
    sparse `dx` would land compressed in memory that the wrapper reads element by element.
    """
    where = f"function {function.name()!r}"
    if function.name() != model_name(info):
        raise ValueError(f"{where}: the model function must be named {model_name(info)!r}")
    names_in, names_out = model_signature(info)
    if tuple(function.name_in()) != names_in or tuple(function.name_out()) != names_out:
        raise ValueError(f"{where}: signature must be ({', '.join(names_in)}) -> "
                         f"({', '.join(names_out)}) for n_relations = {info.n_relations}, got "
                         f"({', '.join(function.name_in())}) -> ({', '.join(function.name_out())})")
    # m and r, when the signature has them, are the last input and output, both NM long.
    sizes_in = (len(info.parameters), 1, len(info.states), len(info.inputs), info.n_relations)
    sizes_out = (len(info.states), len(info.outputs), info.n_event_indicators, info.n_relations)
    for label, sparsities, names, sizes in (
            ("input", [function.sparsity_in(i) for i in range(len(names_in))], names_in, sizes_in),
            ("output", [function.sparsity_out(i) for i in range(len(names_out))], names_out, sizes_out)):
        for name, sparsity, size in zip(names, sparsities, sizes):
            if sparsity.shape != (size, 1) and not (size == 0 and sparsity.numel() == 0):
                raise ValueError(f"{where}: {label} {name} has shape {sparsity.shape}, expected ({size}, 1)")
            if not sparsity.is_dense():
                raise ValueError(f"{where}: {label} {name} is sparse; use densify() (see check_function)")


def densified(function: ca.Function) -> ca.Function:
    """Return `function` with every output dense (structural zeros stored as 0.0)."""
    if all(function.sparsity_out(i).is_dense() for i in range(function.n_out())):
        return function
    symbols = [ca.MX.sym(function.name_in(i), function.sparsity_in(i)) for i in range(function.n_in())]
    outputs = [ca.densify(out) for out in function.call(symbols)]
    return ca.Function(function.name(), symbols, outputs, function.name_in(), function.name_out())
