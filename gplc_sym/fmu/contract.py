"""The model contract on the Python side (its C side is model.h).

A model is ONE CasADi Function `<identifier>_model(p, t, x, u) -> (dx, y, z)`; a Model
Exchange model with latched relations takes `m` and returns `r` as well, `(p, t, x, u, m) ->
(dx, y, z, r)`, and a model with noise takes its standard-normal draws `w` last, `(p, t, x,
u[, m], w) -> (dx, y, z[, r])` (model.h gives the semantics); `ModelInfo` names and describes
its variables.
Everything here is checked before any C is written, so a bad model fails in Python with a
message that names the culprit, not in the C compiler or, worse, inside an importer.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass

import casadi as ca

KINDS = ("cs", "me", "controller")
MODEL_INPUTS = ("p", "t", "x", "u")
MODEL_OUTPUTS = ("dx", "y", "z")
# The extra input and output of a model with latched relations (model.h).
RELATION_INPUT, RELATION_OUTPUT = "m", "r"
# The last input of a model with noise: its n_noise draws of the current step (model.h).
NOISE_INPUT = "w"
# Seeds are doubles in FMI: every integer below 2^53 is one exactly, and nothing above is safe.
SEED_LIMIT = 2**53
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

    Noise (model.h, "Noise"; SPEC section 9's generator): n_noise standard-normal draws per
    integration step, fed to the model as its last input `w`: w[i] = normal(seed, k * n_noise
    + i) in step k. noise_seed: index of the parameter holding the seed (an integer in
    [0, 2^53)); noise_step: index of the parameter holding the step length h of kinds "me"
    and "controller" (> 0; the FMU refuses anything else), -1 for kind "cs", whose step is
    the FMU's own RK4 `step`. Both are -1 or ignored when n_noise == 0.

    driver: "" when the model is the bundle's `<identifier>_model`; "crowd" when the model's
    entry points are the crowd engine's hand-written C (crowd.c), which calls the bundle's
    per-agent and per-pair Functions as `driver_config` (its crowd_config.h) says.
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
    n_noise: int = 0
    noise_seed: int = -1
    noise_step: int = -1
    driver: str = ""
    driver_config: str = ""


def model_name(info: ModelInfo) -> str:
    """The CasADi Function name the contract requires; it prefixes every C entry point."""
    return f"{info.identifier}_model"


def model_signature(info: ModelInfo) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The names of the model function's inputs and outputs; relations add m and r, noise w."""
    relations = info.n_relations > 0
    names_in = (*MODEL_INPUTS, *((RELATION_INPUT,) if relations else ()),
                *((NOISE_INPUT,) if info.n_noise > 0 else ()))
    names_out = (*MODEL_OUTPUTS, *((RELATION_OUTPUT,) if relations else ()))
    return names_in, names_out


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
    _check_noise(info, where)
    _check_variables(info, where)


def _check_noise(info: ModelInfo, where: str) -> None:
    """n_noise, and the seed and step parameters it needs (model.h, "Noise")."""
    n_p = len(info.parameters)
    if info.n_noise < 0:
        raise ValueError(f"{where}: n_noise = {info.n_noise} is negative")
    for field in ("noise_seed", "noise_step"):
        index = getattr(info, field)
        if not -1 <= index < n_p:
            raise ValueError(f"{where}: {field} = {index} is not -1 or a parameter index in [0, {n_p})")
    if info.kind == "cs" and info.noise_step != -1:
        raise ValueError(f"{where}: kind 'cs' draws noise per RK4 substep of its own `step`: noise_step "
                         f"must be -1, not {info.noise_step}")
    if info.n_noise == 0:
        return
    if info.noise_seed < 0:
        raise ValueError(f"{where}: n_noise = {info.n_noise} needs noise_seed, the index of the seed parameter")
    seed = info.parameters[info.noise_seed]
    if not (0 <= seed.start < SEED_LIMIT and float(seed.start).is_integer()):
        raise ValueError(f"{where}: the seed parameter {seed.name!r} must be an integer in [0, 2^53) "
                         f"but defaults to {seed.start!r}")
    if info.kind != "cs":
        if info.noise_step < 0:
            raise ValueError(f"{where}: n_noise = {info.n_noise} of kind {info.kind!r} needs noise_step, "
                             f"the index of the parameter holding the noise step")
        if info.noise_step == info.noise_seed:
            raise ValueError(f"{where}: noise_seed and noise_step are the same parameter "
                             f"{seed.name!r}")
        step = info.parameters[info.noise_step]
        if not step.start > 0:
            raise ValueError(f"{where}: the noise step parameter {step.name!r} must be > 0 but defaults "
                             f"to {step.start!r}")


def _check_variables(info: ModelInfo, where: str) -> None:
    """Names unique and printable, starts finite: on all variables at once first (0.07 s for
    the 260 000 of 10 000 agents, 0.1 s one by one), variable by variable only to name the
    culprit."""
    names = variable_names(info)
    if len(set(names)) != len(names):
        duplicates = sorted(name for name, count in Counter(names).items() if count > 1)
        raise ValueError(f"{where}: variable names used twice: {', '.join(duplicates)}")
    variables = (*info.parameters, *info.states, *info.inputs, *info.outputs)
    if all(names) and "".join(names).isprintable() and all(map(math.isfinite, [v.start for v in variables])):
        return
    for variable in variables:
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
                         f"({', '.join(names_out)}) for n_relations = {info.n_relations}, n_noise = "
                         f"{info.n_noise}, got ({', '.join(function.name_in())}) -> "
                         f"({', '.join(function.name_out())})")
    sizes = {"p": len(info.parameters), "t": 1, "x": len(info.states), "u": len(info.inputs),
             RELATION_INPUT: info.n_relations, NOISE_INPUT: info.n_noise, "dx": len(info.states),
             "y": len(info.outputs), "z": info.n_event_indicators, RELATION_OUTPUT: info.n_relations}
    for label, sparsities, names in (
            ("input", [function.sparsity_in(i) for i in range(len(names_in))], names_in),
            ("output", [function.sparsity_out(i) for i in range(len(names_out))], names_out)):
        for name, sparsity in zip(names, sparsities):
            size = sizes[name]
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
