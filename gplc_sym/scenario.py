"""Scenario files (SPEC section 4): TOML in, a validated, immutable :class:`Scenario` out.

Every problem with the input becomes a :class:`ScenarioError` whose message starts with the
file and the key (``headon.toml: agents[1].mass: must be > 0, got -3.0``), so the command line
can print it as is and exit with status 2 before any result file exists. Agents are numbered
from 0, like the pair convention of SPEC section 2.

Two kinds of scenario come from the one entry point :func:`load_scenario`: the agents of SPEC
section 4 (:class:`Scenario`) and, when the file has a ``model`` key, a System of the user's own
written in Python (SPEC section 8, :class:`SystemScenario`). The model file is code and runs as
such: loading a scenario with a ``model`` executes it.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import itertools
import math
import sys
import tomllib
import traceback
import unicodedata
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

import tomli_w

from .formulations import NAMES, NORM_BASED, formulation_name
from .navigation import CLEARANCE_GAIN, CLEARANCE_MARGIN, DEADLOCK_RESOLUTIONS, RIGHT_HAND_ANGLE, RIGHT_HAND_RANGE
from .system import System

TOP_KEYS = ("name", "formulation", "duration", "step", "output_interval", "parameters", "agents", "obstacles")
NAVIGATION_KEYS = ("max_speed", "relax_time", "goal_tolerance", "radius", "right_hand_range", "clearance_margin")
"""Agent keys that may also stand in [parameters] as a default for every agent (SPEC 7)."""
NOISE_KEYS = ("force_noise", "position_noise", "velocity_noise")
"""Standard deviations of the disturbance and of the measurement errors (SPEC 9), >= 0."""
PARAMETER_KEYS = ("mass", "buffer", "omega", "zeta", *NAVIGATION_KEYS, "max_neighbours", "sensing_radius",
                  "deadlock_resolution", "right_hand_angle", "clearance_gain", *NOISE_KEYS, "model_mass", "seed",
                  "engine")
AGENT_KEYS = ("position", "velocity", "mass", "buffer", "goal", "leader", *NAVIGATION_KEYS, *NOISE_KEYS,
              "model_mass")
OBSTACLE_KEYS = {"circle": ("kind", "center", "radius"), "rectangle": ("kind", "center", "half_size")}
MAX_NEIGHBOURS = 8
"""Default neighbour limit K of the decentralized formulations (SPEC 7)."""
ENGINE_CHOICES = ("auto", "symbolic", "crowd")
SYMBOLIC_LIMIT = 16
"""Agents up to which engine = "auto" computes the law symbolically (every row named and recorded);
above, the crowd engine (crowd.py), whose cost and generated code do not grow with N^2."""
SYSTEM_TOP_KEYS = ("name", "model", "duration", "step", "output_interval", "initial", "parameters")
"""Top-level keys of a System scenario (SPEC 8): ``formulation`` and ``agents`` have no meaning there."""
INITIAL_KEYS = ("q", "qd")
SETTABLE_TOP_KEYS = ("name", "formulation", "model", "duration", "step", "output_interval")
"""Top-level keys ``--set`` may change; the ``[parameters]`` keys (of the agents, or the System's
parameter names) are settable as well."""

MULTIPLE_TOLERANCE = 1e-9
"""Relative tolerance for "duration is a whole multiple of step": decimal steps are inexact."""
MAX_SAMPLES = 10 ** 9
"""Most integration steps (duration / step) and output samples a scenario may ask for: more would
not fit in memory or in a result file, and beyond 2^53 the count is not even exact in a float."""

MAX_FILE_NAME_BYTES = 255
"""The limit of a file name on the usual file systems (ext4, APFS, NTFS), in bytes of UTF-8."""
BACKEND_RESERVE = 16
"""Bytes kept for the backend in NAME_FORMULATION_BACKEND.h5 (``fmu-cs`` is 6): room for new ones."""
DERIVED_RESERVE = 16
"""Bytes the result writer may add to the output's name: its temporary file ``.RUN.h5.XXXXXXXX.tmp``
adds 14, the partial file of an interrupted run ``RUN.partial.h5`` adds 8 (SPEC 5)."""
NAME_BAD_CATEGORIES = ("Cc", "Cs", "Zl", "Zp")
"""Unicode categories a name may not contain: control characters (NUL, tab, newline, DEL, ...),
lone surrogates (undecodable bytes from the shell) and the line and paragraph separators."""


class ScenarioError(ValueError):
    """Bad scenario input; the message names the file and the key."""


class _Timed:
    """Step counts shared by both kinds of scenario (needs duration, step, output_interval)."""

    duration: float
    step: float
    output_interval: float

    @property
    def n_steps(self) -> int:
        """Integration steps from 0 to duration (validated to be a whole number <= MAX_SAMPLES)."""
        return round(self.duration / self.step)

    @property
    def output_every(self) -> int:
        """Integration steps between recorded samples."""
        return round(self.output_interval / self.step)


@dataclass(frozen=True)
class Agent:
    """One planar double-integrator robot; buffer is (r_x, r_y), (r, r) for a scalar r.

    A target (SPEC 7) is a `goal` or a `leader` path of (t, x, y) knots, never both; `radius`
    (the body) and `goal_tolerance` are for metrics only. Defaults: max_speed 1 m/s, relax_time
    0.5 s, radius half and goal_tolerance 0.05 times the smaller buffer extent, right-hand
    range RIGHT_HAND_RANGE and clearance margin CLEARANCE_MARGIN times the larger one.
    """

    position: tuple[float, float]
    velocity: tuple[float, float]
    mass: float
    buffer: tuple[float, float]
    goal: tuple[float, float] | None = None
    leader: tuple[tuple[float, float, float], ...] | None = None
    max_speed: float = 1.0
    relax_time: float = 0.5
    goal_tolerance: float | None = None
    radius: float | None = None
    right_hand_range: float | None = None
    clearance_margin: float | None = None
    force_noise: float = 0.0
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    model_mass: float | None = None

    def __post_init__(self) -> None:
        small, large = min(self.buffer), max(self.buffer)
        defaults = {"goal_tolerance": 0.05 * small, "radius": 0.5 * small,
                    "right_hand_range": RIGHT_HAND_RANGE * large, "clearance_margin": CLEARANCE_MARGIN * large,
                    "model_mass": self.mass}
        for key, value in defaults.items():
            if getattr(self, key) is None:
                object.__setattr__(self, key, value)

    @property
    def has_target(self) -> bool:
        return self.goal is not None or self.leader is not None


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle (SPEC 7): kind "circle" (radius half_size[0]) or "rectangle"."""

    kind: str
    center: tuple[float, float]
    half_size: tuple[float, float]


@dataclass(frozen=True)
class Scenario(_Timed):
    """A validated scenario of agents (SPEC 4).

    ``omega`` and ``zeta`` are global: every pair constraint uses the same stabilization, which
    is why they live only in ``[parameters]`` and not per agent. ``source`` is the scenario as
    TOML after ``--formulation``/``--set``, the text a result file records.
    """

    name: str
    formulation: str
    duration: float
    step: float
    output_interval: float
    omega: float
    zeta: float
    agents: tuple[Agent, ...]
    rectangular: bool
    source: str
    path: str
    obstacles: tuple[Obstacle, ...] = ()
    max_neighbours: int = MAX_NEIGHBOURS
    sensing_radius: float | None = None
    deadlock_resolution: str = "none"
    right_hand_angle: float = RIGHT_HAND_ANGLE
    clearance_gain: float = CLEARANCE_GAIN
    seed: int = 0
    engine: str = "auto"

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def law_engine(self) -> str:
        """The engine that computes the law: "symbolic" or "crowd" (engine = "auto": by N)."""
        if self.engine != "auto":
            return self.engine
        return "symbolic" if self.n_agents <= SYMBOLIC_LIMIT else "crowd"


@dataclass(frozen=True)
class SystemScenario(_Timed):
    """A validated scenario of a System of the user's own (SPEC 8).

    ``model`` is the text of the ``model`` key as written (``"pendulum.py:build"``) and
    ``model_file`` the Python file it named, resolved; ``system`` is what the function
    returned. ``parameters`` holds every parameter of the System in declaration order, the
    scenario's value where it gives one and the System's default otherwise, so that
    ``parameter_vector()`` is the full ``p`` input of the law. ``source`` is the scenario as
    TOML after ``--set``, the text a result file records.
    """

    name: str
    model: str
    system: System
    duration: float
    step: float
    output_interval: float
    q0: tuple[float, ...]
    qd0: tuple[float, ...]
    parameters: dict[str, tuple[float, ...]] = field(hash=False)  # a dict: left out so the scenario hashes
    source: str
    path: str
    model_file: str = field(default="", compare=False)

    @property
    def formulation(self) -> str:
        """What result files record as ``formulation`` (SPEC 5): ``system:NAME``."""
        return f"system:{self.system.name}"

    @property
    def n(self) -> int:
        """Number of coordinates of the System."""
        return self.system.n

    def parameter_vector(self):
        """The stacked parameter vector ``p`` (numpy) for the System's Functions."""
        return self.system.parameter_vector(self.parameters)


def output_file_name(name: str, formulation: str, backend: str) -> str:
    """The default result file of a run, ``NAME_FORMULATION_BACKEND.h5``.

    ``system:NAME`` becomes ``system-NAME``: a colon is legal on Linux but not on every file
    system a result file may be copied to.
    """
    return f"{name}_{formulation.replace(':', '-')}_{backend}.h5"


def name_problem(name: str, formulation: str) -> str | None:
    """Why ``name`` cannot name the default output file of ``formulation``, or None if it can.

    A plain file name: not empty, no surrounding white space, no path separator, no control
    character, not hidden (no leading '.', which also rules out '.' and '..'), and short enough
    that ``NAME_FORMULATION_BACKEND.h5`` fits in 255 bytes with any backend of up to
    BACKEND_RESERVE bytes and DERIVED_RESERVE bytes to spare for the writer's temporary file.
    """
    if not name.strip():
        return "must be a non-empty string"
    if name != name.strip():
        return "must not begin or end with white space"
    if "/" in name or "\\" in name:
        return "must be a plain file name, without '/' or '\\'"
    if any(unicodedata.category(char) in NAME_BAD_CATEGORIES for char in name):
        return "must not contain control characters (NUL, tab, newline, ...)"
    if name.startswith("."):
        return "must not begin with '.' (not '.', '..' or a hidden file)"
    longest = len(output_file_name(name, formulation, "b" * BACKEND_RESERVE).encode()) + DERIVED_RESERVE
    if longest > MAX_FILE_NAME_BYTES:
        room = MAX_FILE_NAME_BYTES - (longest - len(name.encode()))
        return (f"too long: {len(name.encode())} bytes of UTF-8, at most {room} so that the output file "
                f"name {output_file_name('NAME', formulation, 'BACKEND')} fits in {MAX_FILE_NAME_BYTES} bytes")
    return None


def load_scenario(
    path: str | Path,
    formulation: str | int | None = None,
    overrides: Sequence[str] = (),
) -> Scenario | SystemScenario:
    """Read and validate a scenario file; ``name`` defaults to the file's stem.

    A file with a ``model`` key is a System scenario (SPEC 8): its model file, relative to the
    scenario file, is executed and its function called. ``formulation`` must then be None.
    """
    origin = str(path)
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ScenarioError(f"{origin}: file not found") from None
    except IsADirectoryError:
        raise ScenarioError(f"{origin}: is a folder, not a scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{origin}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError) as exc:  # TOMLDecodeError, or an integer of > 4300 digits
        raise ScenarioError(f"{origin}: invalid TOML: {exc}") from None
    scenario = scenario_from_dict(data, origin, formulation, overrides)
    return dataclasses.replace(scenario, path=origin)


def scenario_from_dict(
    data: dict,
    origin: str = "<scenario>",
    formulation: str | int | None = None,
    overrides: Sequence[str] = (),
    base: str | Path | None = None,
) -> Scenario | SystemScenario:
    """Validate a scenario given as a dict (parsed TOML); ``origin`` names it in errors.

    ``overrides`` are ``--set KEY=VALUE`` texts, merged before validation so that a bad value
    there gets the same check as in the file. A parameters key sets the default, so
    ``--set mass=12`` leaves agents that give their own mass alone. ``formulation`` (the
    ``--formulation`` option) wins over the file and over ``--set``. ``base`` is the folder a
    relative ``model`` path starts from; by default the folder of ``origin``.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{origin}: must be a table of keys, got {type(data).__name__}")
    merged = copy.deepcopy(data)
    given, deferred = _apply_top_overrides(merged, origin, overrides)
    if formulation is not None:
        merged["formulation"] = formulation
        given["formulation"] = f"--formulation {formulation!r}"
    check = _Checker(origin, given)
    if "model" in merged:
        folder = Path(origin).parent if base is None else Path(base)
        return _build_system(merged, check, deferred, folder)
    _apply_parameter_overrides(merged, check, deferred, PARAMETER_KEYS)
    return _build(merged, check)


def parse_override(text: str) -> tuple[str, object]:
    """Split a ``--set KEY=VALUE`` text; VALUE is a TOML value, or else a bare string.

    The bare-string fallback lets ``name=foo`` and ``formulation=component-centralized`` work
    without shell-escaped quotes, while ``buffer=[6,3]`` still becomes a list.
    """
    return _split_override(text, None)


def _split_override(text: str, origin: str | None) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        where = f"{origin}: " if origin else ""
        raise ScenarioError(f"{where}--set {text!r}: expected KEY=VALUE, e.g. zeta=1.1")
    try:
        parsed = tomllib.loads(f"v = {value}")
    except ValueError:  # TOMLDecodeError, or an integer of > 4300 digits
        return key, value.strip()
    if set(parsed) != {"v"}:  # "1\nfoo = 2" must not smuggle in a second key
        return key, value.strip()
    return key, parsed["v"]


_Deferred = list[tuple[str, object, str]]
"""``--set`` overrides of ``[parameters]`` keys: (key, value, where), applied once the kind is known."""


def _apply_top_overrides(data: dict, origin: str, overrides: Sequence[str]) -> tuple[dict[str, str], _Deferred]:
    """Merge top-level ``--set`` texts into ``data``; defer the rest (parameter keys).

    Returns {key path: where it came from} and the deferred overrides: which parameter names
    are valid depends on the kind of scenario, known only once ``model`` is settled.
    """
    given, deferred = {}, []
    for text in overrides:
        key, value = _split_override(text, origin)
        where = f"--set {_shown(text)}"
        if key in SETTABLE_TOP_KEYS:
            data[key] = value
            given[key] = where
        else:
            deferred.append((key, value, where))
    return given, deferred


def _apply_parameter_overrides(data: dict, check: _Checker, deferred: _Deferred, allowed: Sequence[str],
                               allowed_text: str = "") -> None:
    """Merge the deferred ``--set`` overrides into ``[parameters]``; other keys are not settable."""
    for key, value, where in deferred:
        if key not in allowed:
            names = allowed_text or ", ".join((*SETTABLE_TOP_KEYS, *allowed))
            raise ScenarioError(f"{check.origin}: {key} (from {where}): not settable; allowed: {names}")
        parameters = data.setdefault("parameters", {})
        if not isinstance(parameters, dict):
            check.fail("parameters", f"must be a table, got {type(parameters).__name__}")
        parameters[key] = value
        check.given[f"parameters.{key}"] = where


def _timing(data: dict, check: _Checker) -> tuple[float, float, float]:
    """duration, step and output_interval: positive, whole multiples, at most MAX_SAMPLES steps."""
    step = check.positive(data, "step", "")
    duration = check.positive(data, "duration", "")
    check.multiple_of(duration, step, "duration", "step")
    output_interval = check.optional_positive(data, "output_interval", "") or step
    if output_interval > duration:
        check.fail("output_interval", f"must be at most duration = {duration!r}, got {output_interval!r}")
    check.multiple_of(output_interval, step, "output_interval", "step")
    check.multiple_of(duration, output_interval, "duration", "output_interval")
    return duration, step, output_interval


def _build(data: dict, check: _Checker) -> Scenario:
    """Check every value of the merged dict and turn it into a Scenario."""
    check.known_keys(data, TOP_KEYS, "")
    data["formulation"] = check.formulation(data)
    # the name must fit with every formulation, so that --formulation never makes it too long
    data["name"] = check.name(data, max(NAMES, key=len))
    norm_based = data["formulation"] in NORM_BASED
    duration, step, output_interval = _timing(data, check)
    parameters = check.table(data, "parameters")
    check.known_keys(parameters, PARAMETER_KEYS, "parameters.")
    omega = check.positive(parameters, "omega", "parameters.")
    zeta = check.positive(parameters, "zeta", "parameters.")
    default_mass = check.optional_positive(parameters, "mass", "parameters.")
    default_buffer = check.buffer(parameters, "parameters.", norm_based)
    defaults = {key: check.optional_positive(parameters, key, "parameters.") for key in (*NAVIGATION_KEYS, "model_mass")}
    defaults.update({key: check.non_negative(parameters, key, "parameters.") for key in NOISE_KEYS})
    agents = tuple(
        check.agent(entry, f"agents[{index}].", norm_based, default_mass, default_buffer, defaults)
        for index, entry in enumerate(check.agent_tables(data))
    )
    neighbours = check.neighbours(parameters)
    tables = [parameters, *data["agents"]]
    return Scenario(
        **_common(data, duration, step, output_interval), formulation=data["formulation"], omega=omega, zeta=zeta,
        agents=agents, rectangular=any(isinstance(table.get("buffer"), (list, tuple)) for table in tables),
        obstacles=check.obstacles(data, norm_based), **neighbours)


def _common(data: dict, duration: float, step: float, output_interval: float) -> dict:
    """The fields every kind of scenario has; `source` is the scenario as TOML, as merged."""
    return dict(name=data["name"], duration=duration, step=step, output_interval=output_interval,
                source=tomli_w.dumps(data), path="")


def _build_system(data: dict, check: _Checker, deferred: _Deferred, folder: Path) -> SystemScenario:
    """Check a System scenario (SPEC 8): load the model, then check the rest against it."""
    if "formulation" in data:
        check.fail("formulation", "not allowed with model: a System scenario's law is its own constraints")
    check.known_keys(data, SYSTEM_TOP_KEYS, "")
    system, model_file = _load_model(data["model"], folder, check)
    names = system.parameter_names
    listed = ", ".join(SETTABLE_TOP_KEYS[:1] + SETTABLE_TOP_KEYS[2:])
    _apply_parameter_overrides(data, check, deferred, names,
                               f"{listed} and the System's parameters ({', '.join(names) or 'it has none'})")
    data["name"] = check.name(data, f"system:{system.name}")
    duration, step, output_interval = _timing(data, check)
    initial = check.table(data, "initial")
    check.known_keys(initial, INITIAL_KEYS, "initial.")
    if "q" not in initial:
        check.fail("initial.q", f"missing (required): the initial coordinates, {system.n} numbers")
    q0 = check.vector(initial["q"], "initial.q", system.n, "coordinates")
    qd0 = check.vector(initial.get("qd", [0.0] * system.n), "initial.qd", system.n, "coordinates")
    parameters = check.system_parameters(check.table(data, "parameters"), system)
    return SystemScenario(**_common(data, duration, step, output_interval), model=data["model"], system=system,
                          q0=q0, qd0=qd0, parameters=parameters, model_file=str(model_file))


_MODULE_NUMBERS = itertools.count()
"""Every model file is executed as a module of its own name: two scenarios never share state."""


def _load_model(text: object, folder: Path, check: _Checker) -> tuple[System, Path]:
    """Execute the model file named by ``FILE.py:FUNCTION``, call the function, check its System."""
    file_text, sep, function = text.rpartition(":") if isinstance(text, str) else ("", "", "")
    if not sep or not file_text.strip() or not function.isidentifier():
        check.fail("model", f"must be a string 'FILE.py:FUNCTION' (a Python file relative to the scenario "
                            f"and a function in it), got {text!r}")
    path = folder / file_text
    if not path.is_file():
        check.fail("model", f"{text!r}: no such Python file {path}")
    module = _execute(path, text, check)
    build = getattr(module, function, None)
    if not callable(build):
        check.fail("model", f"{text!r}: {path} has no function {function!r}")
    try:
        system = build()
    except (Exception, SystemExit) as exc:  # the model's own error is bad input, told without a traceback
        check.fail("model", f"{text!r}: {function}() raised {_describe_exception(exc, path)}")
    if not isinstance(system, System):
        check.fail("model", f"{text!r}: {function}() must return a gplc_sym.System, got {type(system).__name__}")
    return system, path.resolve()


def _execute(path: Path, text: str, check: _Checker):
    """Run ``path`` as a fresh module under a unique name (registered, so its classes pickle)."""
    stem = "".join(char if char.isalnum() else "_" for char in path.stem)
    name = f"gplc_model_{next(_MODULE_NUMBERS)}_{stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        check.fail("model", f"{text!r}: {path} cannot be loaded as Python (it must end in .py)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:
        del sys.modules[name]
        check.fail("model", f"{text!r}: running {path} raised {_describe_exception(exc, path)}")
    return module


def _describe_exception(exc: BaseException, path: Path) -> str:
    """``Type: message (at FILE:LINE)``, the line being the last one in the model file."""
    where = ""
    if not isinstance(exc, SyntaxError):  # a SyntaxError's message already has file and line
        own = [frame for frame in traceback.extract_tb(exc.__traceback__)
               if Path(frame.filename).resolve() == path.resolve()]
        where = f" (at {path.name}:{own[-1].lineno})" if own else ""
    return f"{type(exc).__name__}: {exc}{where}"


def _shown(value: object) -> str:
    """``repr(value)`` for a message, shortened when long: a 200-byte name need not be quoted whole."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:40]}... ({len(text)} characters)"


class _Checker:
    """Value checks raising ScenarioError with the file, the key and where an override came from."""

    def __init__(self, origin: str, given: dict[str, str]):
        self.origin = origin
        self.given = given

    def fail(self, key: str, problem: str) -> NoReturn:
        where = f"{key} (from {self.given[key]})" if key in self.given else key
        raise ScenarioError(f"{self.origin}: {where}: {problem}")

    def known_keys(self, table: dict, allowed: Sequence[str], prefix: str) -> None:
        for key in table:
            if key not in allowed:
                self.fail(f"{prefix}{key}", f"unknown key; allowed: {', '.join(allowed)}")

    def formulation(self, data: dict) -> str:
        if "formulation" not in data:
            names = ", ".join(NAMES)
            self.fail("formulation", f"missing; give it in the file or with --formulation ({names})")
        try:
            return formulation_name(data["formulation"])
        except ValueError as exc:
            self.fail("formulation", str(exc))

    def name(self, data: dict, formulation: str) -> str:
        """The scenario name; by default the file's stem, so that results get a useful label.

        It names the default output file, so it must be a plain file name (:func:`name_problem`).
        """
        name = data.get("name", Path(self.origin).stem)
        if not isinstance(name, str):
            self.fail("name", f"must be a non-empty string, got {type(name).__name__} {name!r}")
        problem = name_problem(name, formulation)
        if problem:
            self.fail("name", f"{problem}, got {_shown(name)}")
        return name

    def number(self, value: object, key: str) -> float:
        """A finite int or float; bool is rejected although Python counts it as an int."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {type(value).__name__} {value!r}")
        try:
            number = float(value)
        except OverflowError:  # a TOML integer beyond the range of a float
            self.fail(key, f"must be finite, got an integer of {len(str(abs(value)))} digits")
        if not math.isfinite(number):
            self.fail(key, f"must be finite, got {value!r}")
        return number

    def positive_value(self, value: object, key: str) -> float:
        number = self.number(value, key)
        if number <= 0:
            self.fail(key, f"must be > 0, got {value!r}")
        return number

    def positive(self, table: dict, key: str, prefix: str) -> float:
        if key not in table:
            hint = "; omega and zeta are global for every pair constraint" if prefix == "parameters." else ""
            self.fail(f"{prefix}{key}", f"missing (required){hint}")
        return self.positive_value(table[key], f"{prefix}{key}")

    def optional_positive(self, table: dict, key: str, prefix: str) -> float | None:
        return self.positive(table, key, prefix) if key in table else None

    def multiple_of(self, value: float, unit: float, key: str, unit_key: str) -> None:
        """``value`` is a whole multiple of ``unit``, at least 1 and at most MAX_SAMPLES times."""
        ratio = value / unit  # inf when it overflows
        if not ratio <= MAX_SAMPLES:
            what = "integration steps" if unit_key == "step" else "output samples"
            self.fail(key, f"{key} / {unit_key} = {value!r} / {unit!r} = {ratio:.3g} {what}; "
                           f"a run may have at most {MAX_SAMPLES:.0e}")
        count = round(ratio)
        if count < 1 or abs(count * unit - value) > MULTIPLE_TOLERANCE * value:
            self.fail(key, f"must be a whole multiple of {unit_key} = {unit!r}, "
                           f"got {value!r} = {ratio:.12g} x {unit_key}")

    def pair(self, table: dict, name: str, prefix: str) -> tuple[float, float]:
        """A required [x, y] array of two finite numbers."""
        key = f"{prefix}{name}"
        if name not in table:
            self.fail(key, "missing (required): [x, y]")
        value = table[name]
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(key, f"must be an array of 2 numbers [x, y], got {value!r}")
        return (self.number(value[0], f"{key}[0]"), self.number(value[1], f"{key}[1]"))

    def vector(self, value: object, key: str, length: int, what: str) -> tuple[float, ...]:
        """An array of exactly ``length`` finite numbers."""
        if not isinstance(value, (list, tuple)) or len(value) != length:
            self.fail(key, f"must be an array of {length} numbers (the System's {what}), got {value!r}")
        return tuple(self.number(item, f"{key}[{index}]") for index, item in enumerate(value))

    def system_parameters(self, table: dict, system: System) -> dict[str, tuple[float, ...]]:
        """Every parameter of ``system``: the table's value where given, else the default.

        A parameter of one value is a number (``[x]`` is accepted too); a vector parameter is an
        array of its length. Keys the System does not declare are unknown.
        """
        names = system.parameter_names
        for key in table:
            if key not in names:
                declared = ", ".join(names) if names else "none"
                self.fail(f"parameters.{key}", f"unknown parameter of System {system.name!r}; it has {declared}")
        defaults, slices = system.parameter_vector(), system.parameter_slices()
        values = {}
        for name in names:
            size = slices[name].stop - slices[name].start
            if name not in table:
                values[name] = tuple(float(x) for x in defaults[slices[name]])
            elif size == 1 and not isinstance(table[name], (list, tuple)):
                values[name] = (self.number(table[name], f"parameters.{name}"),)
            else:
                values[name] = self.vector(table[name], f"parameters.{name}", size, f"parameter {name!r}")
        return values

    def buffer(self, table: dict, prefix: str, norm_based: bool) -> tuple[float, float] | None:
        """A scalar r is (r, r): a circle for norm-based, a square for component-based formulations."""
        if "buffer" not in table:
            return None
        key, value = f"{prefix}buffer", table["buffer"]
        if not isinstance(value, (list, tuple)):
            radius = self.positive_value(value, key)
            return (radius, radius)
        if len(value) != 2:
            self.fail(key, f"must be a number r or an array [r_x, r_y], got {value!r}")
        if norm_based:
            self.fail(key, f"rectangular buffer {value!r} with a norm-based formulation, "
                           "which uses circles; give a radius")
        return (self.positive_value(value[0], f"{key}[0]"), self.positive_value(value[1], f"{key}[1]"))

    def agent(self, entry: dict, prefix: str, norm_based: bool, default_mass: float | None,
              default_buffer: tuple[float, float] | None, defaults: dict[str, float | None]) -> Agent:
        """One [[agents]] table; mass, buffer and the navigation keys fall back to [parameters]."""
        self.known_keys(entry, AGENT_KEYS, prefix)
        position = self.pair(entry, "position", prefix)
        velocity = self.pair(entry, "velocity", prefix)
        mass = self.optional_positive(entry, "mass", prefix) or default_mass
        buffer = self.buffer(entry, prefix, norm_based) or default_buffer
        for key, value in (("mass", mass), ("buffer", buffer)):
            if value is None:
                self.fail(f"{prefix}{key}", "missing; set it on the agent or in [parameters]")
        if "goal" in entry and "leader" in entry:
            self.fail(f"{prefix}leader", "an agent has at most one target: give goal or leader, not both")
        goal = self.pair(entry, "goal", prefix) if "goal" in entry else None
        leader = self.leader(entry["leader"], f"{prefix}leader") if "leader" in entry else None
        given = {key: self.optional_positive(entry, key, prefix) or defaults[key]
                 for key in (*NAVIGATION_KEYS, "model_mass")}
        for key in NOISE_KEYS:
            own = self.non_negative(entry, key, prefix)
            given[key] = own if own is not None else defaults[key]
        agent = Agent(position, velocity, mass, buffer, goal, leader,
                      **{k: v for k, v in given.items() if v is not None})
        if agent.radius > min(buffer):
            key = f"{prefix}radius" if "radius" in entry else "parameters.radius"
            self.fail(key, f"the body radius {agent.radius!r} must not exceed the buffer's smaller extent "
                           f"{min(buffer)!r}")
        return agent

    def leader(self, value: object, key: str) -> tuple[tuple[float, float, float], ...]:
        """A virtual leader's path: [[t, x, y], ...], at least one knot, t strictly increasing."""
        if not isinstance(value, (list, tuple)) or not value:
            self.fail(key, f"must be an array of knots [[t, x, y], ...], got {_shown(value)}")
        knots = []
        for index, knot in enumerate(value):
            if not isinstance(knot, (list, tuple)) or len(knot) != 3:
                self.fail(f"{key}[{index}]", f"must be a knot [t, x, y], got {_shown(knot)}")
            knots.append(tuple(self.number(x, f"{key}[{index}][{k}]") for k, x in enumerate(knot)))
            if index and not knots[-1][0] > knots[-2][0]:
                self.fail(f"{key}[{index}][0]", f"knot times must increase strictly, got {knots[-2][0]!r} "
                                                f"then {knots[-1][0]!r}")
        return tuple(knots)

    def obstacles(self, data: dict, norm_based: bool) -> tuple[Obstacle, ...]:
        """The [[obstacles]] tables (SPEC 7); a rectangle needs a component-based formulation."""
        tables = data.get("obstacles", [])
        if not isinstance(tables, (list, tuple)) or not all(isinstance(t, dict) for t in tables):
            self.fail("obstacles", f"must be an array of tables ([[obstacles]]), got {_shown(tables)}")
        out = []
        for index, table in enumerate(tables):
            prefix = f"obstacles[{index}]."
            kind = table.get("kind")
            if kind not in OBSTACLE_KEYS:
                self.fail(f"{prefix}kind", f"must be \"circle\" or \"rectangle\", got {_shown(kind)}")
            self.known_keys(table, OBSTACLE_KEYS[kind], prefix)
            center = self.pair(table, "center", prefix)
            if kind == "circle":
                radius = self.positive(table, "radius", prefix)
                out.append(Obstacle(kind, center, (radius, radius)))
                continue
            if norm_based:
                self.fail(f"{prefix}kind", "a rectangle obstacle needs a component-based formulation; "
                                           "the norm-based ones use circles")
            half = self.pair(table, "half_size", prefix)
            for k in range(2):
                self.positive_value(half[k], f"{prefix}half_size[{k}]")
            out.append(Obstacle(kind, center, half))
        return tuple(out)

    def non_negative(self, table: dict, key: str, prefix: str) -> float | None:
        if key not in table:
            return None
        value = self.number(table[key], f"{prefix}{key}")
        if value < 0:
            self.fail(f"{prefix}{key}", f"must be >= 0, got {table[key]!r}")
        return value

    def neighbours(self, parameters: dict) -> dict:
        """max_neighbours, sensing_radius, deadlock_resolution, right_hand_angle, clearance_gain, seed,
        engine of [parameters]."""
        out = {}
        if "engine" in parameters:
            value = parameters["engine"]
            if value not in ENGINE_CHOICES:
                accepted = ", ".join(f'"{v}"' for v in ENGINE_CHOICES)
                self.fail("parameters.engine", f"must be one of {accepted}, got {_shown(value)}")
            out["engine"] = value
        if "seed" in parameters:
            value = parameters["seed"]
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2 ** 53:
                # FMUs take the seed as a parameter, a double: integers below 2^53 are exact
                self.fail("parameters.seed", f"must be an integer in [0, 2^53), got {_shown(value)}")
            out["seed"] = value
        if "max_neighbours" in parameters:
            value = parameters["max_neighbours"]
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                self.fail("parameters.max_neighbours", f"must be an integer >= 1, got {_shown(value)}")
            out["max_neighbours"] = value
        if "sensing_radius" in parameters:
            out["sensing_radius"] = self.positive(parameters, "sensing_radius", "parameters.")
        if "deadlock_resolution" in parameters:
            value = parameters["deadlock_resolution"]
            if value not in DEADLOCK_RESOLUTIONS:
                accepted = ", ".join(f'"{v}"' for v in DEADLOCK_RESOLUTIONS)
                self.fail("parameters.deadlock_resolution", f"must be one of {accepted}, got {_shown(value)}")
            out["deadlock_resolution"] = value
        if "right_hand_angle" in parameters:
            angle = self.positive(parameters, "right_hand_angle", "parameters.")
            if angle >= 180:
                self.fail("parameters.right_hand_angle", f"must be below 180 degrees, got {angle!r}")
            out["right_hand_angle"] = angle
        if "clearance_gain" in parameters:
            out["clearance_gain"] = self.non_negative(parameters, "clearance_gain", "parameters.")
        return out

    def table(self, data: dict, key: str) -> dict:
        table = data.get(key, {})
        if not isinstance(table, dict):
            self.fail(key, f"must be a table ([{key}]), got {type(table).__name__}")
        return table

    def agent_tables(self, data: dict) -> list[dict]:
        agents = data.get("agents")
        if agents is None:
            self.fail("agents", "missing; give at least one [[agents]] table")
        if not isinstance(agents, (list, tuple)) or not all(isinstance(entry, dict) for entry in agents):
            self.fail("agents", f"must be an array of tables ([[agents]]), got {agents!r}")
        if not agents:
            self.fail("agents", "empty; give at least one [[agents]] table")
        return list(agents)
