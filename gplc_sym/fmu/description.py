"""modelDescription.xml (FMI 2.0) for a model of the contract (contract.py, model.h).

Variables appear in value-reference order, so a variable's 1-based index in ModelVariables,
which ModelStructure refers to, is its value reference + 1.

Choices that importers and checkers insist on:
- States are `causality="output"`, derivatives `local`, both `continuous initial="calculated"`
  without start: a state's start comes from a parameter (state_start), so the FMU computes it
  during initialization. States are outputs (FMI 2.0 allows a continuous state to be one) so
  that importers record them by default and can connect them; they are listed under
  ModelStructure/Outputs with the other outputs. States, derivatives and outputs are
  InitialUnknowns (each once); fmpy's validation and fmutool -check reject the file when one
  is missing.
- Inputs carry a start value and no `initial` attribute (FMI 2.0 forbids it for inputs).
- Parameters are `fixed` with `initial="exact"`: the FMU checks them once, at the end of
  initialization, and refuses to change them afterwards.
- Every kind has a DefaultExperiment: startTime 0, stopTime when the caller knows one (a
  scenario's duration), and for kind "cs" stepSize, the default RK4 substep.
- Latched relations (ModelInfo.n_relations, model.h) are internal discrete states, which
  FMI 2.0 Model Exchange allows: they have no variables here, and their switching functions
  are among the model's own event indicators.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass

from .contract import STEP_NAME, ModelInfo, Variable, check_info, derivative_name

# The hand-written C compiled into every FMU: the version-neutral core and the FMI 2.0 front end.
SOURCE_FILES = ("engine.c", "fmi2.c")
DRIVER_SOURCES = {"": (), "crowd": ("crowd.c", "neighbours.c", "groups.c")}
"""The hand-written C of a model's driver (contract.ModelInfo.driver), after SOURCE_FILES."""


def source_files(info: ModelInfo) -> tuple[str, ...]:
    """The hand-written C files an FMU of `info` compiles, its generated bundle aside."""
    return (*SOURCE_FILES, *DRIVER_SOURCES[info.driver])


START_TIME = 0.0
"""The FMU's default start time (DefaultExperiment startTime)."""


def model_description(info: ModelInfo, guid: str, *, step: float = 0.005, stop_time: float | None = None) -> str:
    """Return modelDescription.xml; `step` is the default RK4 substep of a "cs" model.

    stop_time: DefaultExperiment's stopTime, finite and after START_TIME; None leaves it out.
    """
    check_info(info, step)
    check_stop_time(info, stop_time)
    return checked_description(info, guid, step, stop_time)


def checked_description(info: ModelInfo, guid: str, step: float, stop_time: float | None) -> str:
    """model_description of an `info` already checked (package.fmu_files checks it once: the
    check walks every variable, 0.1 s at 10 000 agents)."""
    return "".join(description_chunks(info, guid, step, stop_time))


CHUNK_LINES = 8192
"""Elements per piece of description_chunks (about 1 MB of a crowd's description)."""


def description_chunks(info: ModelInfo, guid: str, step: float, stop_time: float | None) -> Iterator[str]:
    """checked_description in consecutive pieces: a 10 000-agent description (70 MB) is
    encoded and deflated into the archive piece by piece, never as one string, in half the
    time (the pieces stay in the processor's cache)."""
    lines = _lines(info, guid, step, stop_time)
    for first in range(0, len(lines), CHUNK_LINES):
        yield "\n".join(lines[first:first + CHUNK_LINES]) + "\n"


def _lines(info: ModelInfo, guid: str, step: float, stop_time: float | None) -> list[str]:
    """The description's lines (a ScalarVariable's three as one)."""
    units = sorted({v.unit for v in _all_variables(info)} - {None} | _step_unit(info))
    return [
        '<?xml version="1.0" encoding="UTF-8"?>',
        _open(0, "fmiModelDescription", {
            "fmiVersion": "2.0",
            "modelName": info.identifier,
            "guid": guid,
            "description": info.description,
            "generationTool": info.generator,
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": str(info.n_event_indicators),
        }),
        *_interface(info),
        *(_block(1, "UnitDefinitions", [_leaf(2, "Unit", {"name": unit}) for unit in units]) if units else ()),
        *_block(1, "LogCategories", [_leaf(2, "Category", {"name": "logStatusError", "description": "errors"})]),
        _default_experiment(info, step, stop_time),
        *_block(1, "ModelVariables", _model_variables(info, step)),
        *_model_structure(info),
        "</fmiModelDescription>",
    ]


_ESCAPES = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "\r": "&#13;", "\n": "&#10;",
                          "\t": "&#09;"})
_SPECIALS = '&<>"\r\n\t'
_SPECIAL = re.compile(f"[{_SPECIALS}]")
_INDENT = "  "


# The file is written as text lines, one element or closing tag each, indented two spaces per
# level, attributes in the order given: the text of ElementTree after ET.indent(space="  "),
# without building the tree (ET took 14 s for the 500 000 elements of a 10 000-agent model).

def _escaped(text: str) -> str:
    return text.translate(_ESCAPES) if _SPECIAL.search(text) else text


def _attributes(attributes: dict[str, str]) -> str:
    return "".join(f' {key}="{_escaped(value)}"' for key, value in attributes.items())


def _leaf(depth: int, tag: str, attributes: dict[str, str]) -> str:
    return f"{_INDENT * depth}<{tag}{_attributes(attributes)} />"


def _open(depth: int, tag: str, attributes: dict[str, str]) -> str:
    return f"{_INDENT * depth}<{tag}{_attributes(attributes)}>"


def _block(depth: int, tag: str, children: list[str], attributes: dict[str, str] | None = None) -> list[str]:
    """An element with children (lines already indented one level deeper); a leaf without."""
    if not children:
        return [_leaf(depth, tag, attributes or {})]
    return [_open(depth, tag, attributes or {}), *children, f"{_INDENT * depth}</{tag}>"]


def check_stop_time(info: ModelInfo, stop_time: float | None) -> None:
    """Raise ValueError unless `stop_time` is None or a finite time after START_TIME."""
    if stop_time is not None and not (math.isfinite(stop_time) and stop_time > START_TIME):
        raise ValueError(f"model {info.identifier!r}: stop_time = {stop_time!r} must be finite and > {START_TIME}")


def _default_experiment(info: ModelInfo, step: float, stop_time: float | None) -> str:
    """startTime always, stopTime when known, stepSize (the RK4 substep) for kind "cs"."""
    attributes = {"startTime": _real(START_TIME)}
    if stop_time is not None:
        attributes["stopTime"] = _real(stop_time)
    if info.kind == "cs":
        attributes["stepSize"] = _real(step)
    return _leaf(1, "DefaultExperiment", attributes)


def _interface(info: ModelInfo) -> list[str]:
    """The ModelExchange or CoSimulation element, with the source files to rebuild it."""
    common = {
        "modelIdentifier": info.identifier,
        "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false",
        "providesDirectionalDerivative": "false",
    }
    if info.kind == "me":
        tag, attributes = "ModelExchange", common
    else:
        tag, attributes = "CoSimulation", {
            **common,
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
        }
    files = [_leaf(3, "File", {"name": name}) for name in (*source_files(info), f"{info.identifier}.c")]
    return _block(1, tag, _block(2, "SourceFiles", files), attributes)


def _all_variables(info: ModelInfo) -> tuple[Variable, ...]:
    return (*info.parameters, *info.states, *info.inputs, *info.outputs)


def _step_unit(info: ModelInfo) -> set[str]:
    return {"s"} if info.kind == "cs" else set()


def _real(value: float) -> str:
    """Shortest text that reads back as the same double."""
    return repr(float(value))


def _model_variables(info: ModelInfo, step: float) -> list[str]:
    """Every ScalarVariable in value-reference order, one text of three lines each, written
    block by block from the variables' columns (a 10 000-agent model has 260 000 of them)."""
    parameter = _attributes({"causality": "parameter", "variability": "fixed", "initial": "exact"})
    output = _attributes({"causality": "output", "variability": "continuous", "initial": "calculated"})
    local = _attributes({"causality": "local", "variability": "continuous", "initial": "calculated"})
    inputs = _attributes({"causality": "input", "variability": "continuous"})
    step_variable = (Variable(STEP_NAME, "fixed RK4 substep of the FMU's integration", "s", step),) \
        if info.kind == "cs" else ()
    parameters, states = info.parameters + step_variable, info.states
    derivatives = ([derivative_name(x) for x in states], [f"time derivative of {x.name}" for x in states],
                   [None] * len(states))
    blocks = ((_columns(parameters), parameter, _starts(parameters)),
              (_columns(states), output, None),
              (derivatives, local, [f' derivative="{index}"' for index in _indices(info)["states"]]),
              (_columns(info.inputs), inputs, _starts(info.inputs)),
              (_columns(info.outputs), output, None))
    lines: list[str] = []
    for (names, descriptions, units), attributes, reals in blocks:
        lines += _scalars(len(lines), names, descriptions, units, attributes, reals)
    return lines


def _columns(variables: tuple[Variable, ...]) -> tuple[list[str], list[str], list[str | None]]:
    return [v.name for v in variables], [v.description for v in variables], [v.unit for v in variables]


def _starts(variables: tuple[Variable, ...]) -> list[str]:
    return [f' start="{_real(v.start)}"' for v in variables]


def _scalars(first: int, names: list[str], descriptions: list[str], units: list[str | None], attributes: str,
             reals: list[str] | None) -> list[str]:
    """ScalarVariables of value references first, first + 1, ...: the element, its Real
    (with `reals`, e.g. its start, and its unit), the closing tag."""
    names, descriptions = _all_escaped(names), _all_escaped(descriptions)
    described = [f' description="{d}"' if d else "" for d in descriptions]
    unit = {u: "" if u is None else f' unit="{_escaped(u)}"' for u in set(units)}
    head, real, close = f"{_INDENT * 2}<ScalarVariable name=", f"{_INDENT * 3}<Real", f"{_INDENT * 2}</ScalarVariable>"
    reals = reals or itertools.repeat("")
    return [f'{head}"{name}" valueReference="{vr}"{d}{attributes}>\n{real}{r}{unit[u]} />\n{close}'
            for vr, name, d, u, r in zip(itertools.count(first), names, described, units, reals)]


def _all_escaped(texts: list[str]) -> list[str]:
    """_escaped of each text; one scan per special character over them all when none needs it
    (the usual case; str's find is several times faster than the regular expression)."""
    joined = "".join(filter(None, texts))
    if not any(character in joined for character in _SPECIALS):
        return texts
    return [_escaped(text) if text else text for text in texts]


def _indices(info: ModelInfo) -> dict[str, list[int]]:
    """1-based ModelVariables indices of each block (= value reference + 1, model.h)."""
    blocks = (("parameters", len(info.parameters)), ("step", int(info.kind == "cs")),
              ("states", len(info.states)), ("derivatives", len(info.states)),
              ("inputs", len(info.inputs)), ("outputs", len(info.outputs)))
    indices, first = {}, 1
    for name, size in blocks:
        indices[name] = list(range(first, first + size))
        first += size
    return indices


def _model_structure(info: ModelInfo) -> list[str]:
    """Outputs (the states among them), Derivatives and InitialUnknowns, each in ascending
    index order. No dependencies given = depends on all knowns, except for a state output:
    it is its own known, so it depends on itself alone, and an importer that connects it to
    another FMU's input sees no direct feedthrough (no false algebraic loop)."""
    indices = _indices(info)
    states, derivatives, outputs = indices["states"], indices["derivatives"], indices["outputs"]
    unknown, groups = f"{_INDENT * 3}<Unknown index=", []
    own = [f'{unknown}"{index}" dependencies="{index}" />' for index in states]  # states come before outputs
    for tag, lines, unknowns in (("Outputs", own, outputs), ("Derivatives", [], derivatives),
                                 ("InitialUnknowns", [], sorted(states + derivatives + outputs))):
        lines = lines + [f'{unknown}"{index}" />' for index in unknowns]
        if lines:
            groups += _block(2, tag, lines)
    return _block(1, "ModelStructure", groups)


_HEAD = re.compile(r'<fmiModelDescription [^>]*?guid="([^"]*)"[^>]*>\s*<(?:ModelExchange|CoSimulation) '
                   r'modelIdentifier="([^"]*)"')
_VARIABLE = re.compile(r'<ScalarVariable name="([^"]*)" valueReference="([0-9]+)"')
_UNESCAPES = {escaped: raw for raw, escaped in
              {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "\r": "&#13;", "\n": "&#10;",
               "\t": "&#09;"}.items()}
_ENTITY = re.compile("|".join(map(re.escape, _UNESCAPES)))


@dataclass(frozen=True)
class Written:
    """What an importer needs of a modelDescription.xml this module wrote."""

    guid: str
    identifier: str
    value_reference: dict[str, int]


def read_written(text: str) -> Written:
    """The GUID, model identifier and value references of a modelDescription.xml that
    model_description wrote, read back from its fixed layout (the root's attributes, then the
    interface element; one ScalarVariable per line, name and valueReference first) in a
    fraction of a second: fmpy's parser builds an object per variable, 6 s and 1 GB for the
    260 000 variables of 10 000 agents. Not a reader of FMI files in general."""
    head = _HEAD.search(text[:1 << 16])
    if head is None:
        raise ValueError("not a modelDescription.xml written by gplc_sym.fmu.description")
    refs = {_unescaped(name) if "&" in name else name: int(vr) for name, vr in _VARIABLE.findall(text)}
    return Written(_unescaped(head[1]), _unescaped(head[2]), refs)


def _unescaped(text: str) -> str:
    return _ENTITY.sub(lambda m: _UNESCAPES[m[0]], text)
