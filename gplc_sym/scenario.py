"""Scenario files (SPEC section 4): TOML in, a validated, immutable :class:`Scenario` out.

Every problem with the input becomes a :class:`ScenarioError` whose message starts with the
file and the key (``headon.toml: agents[1].mass: must be > 0, got -3.0``), so the command line
can print it as is and exit with status 2 before any result file exists. Agents are numbered
from 0, like the pair convention of SPEC section 2.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import tomli_w

from .formulations import NAMES, NORM_BASED, formulation_name

TOP_KEYS = ("name", "formulation", "duration", "step", "output_interval", "parameters", "agents")
PARAMETER_KEYS = ("mass", "buffer", "omega", "zeta")
AGENT_KEYS = ("position", "velocity", "mass", "buffer")
SETTABLE_TOP_KEYS = ("name", "formulation", "duration", "step", "output_interval")
"""Top-level keys ``--set`` may change; the ``[parameters]`` keys are settable as well."""

MULTIPLE_TOLERANCE = 1e-9
"""Relative tolerance for "duration is a whole multiple of step": decimal steps are inexact."""


class ScenarioError(ValueError):
    """Bad scenario input; the message names the file and the key."""


@dataclass(frozen=True)
class Agent:
    """One planar double-integrator robot; buffer is (r_x, r_y), (r, r) for a scalar r."""

    position: tuple[float, float]
    velocity: tuple[float, float]
    mass: float
    buffer: tuple[float, float]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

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

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def n_steps(self) -> int:
        """Integration steps from 0 to duration (validated to be a whole number)."""
        return round(self.duration / self.step)

    @property
    def output_every(self) -> int:
        """Integration steps between recorded samples."""
        return round(self.output_interval / self.step)


def load_scenario(
    path: str | Path,
    formulation: str | int | None = None,
    overrides: Sequence[str] = (),
) -> Scenario:
    """Read and validate a scenario file; ``name`` defaults to the file's stem."""
    origin = str(path)
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ScenarioError(f"{origin}: file not found") from None
    except OSError as exc:
        raise ScenarioError(f"{origin}: cannot read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{origin}: invalid TOML: {exc}") from None
    scenario = scenario_from_dict(data, origin, formulation, overrides)
    return dataclasses.replace(scenario, path=origin)


def scenario_from_dict(
    data: dict,
    origin: str = "<scenario>",
    formulation: str | int | None = None,
    overrides: Sequence[str] = (),
) -> Scenario:
    """Validate a scenario given as a dict (parsed TOML); ``origin`` names it in errors.

    ``overrides`` are ``--set KEY=VALUE`` texts, merged before validation so that a bad value
    there gets the same check as in the file. A parameters key sets the default, so
    ``--set mass=12`` leaves agents that give their own mass alone. ``formulation`` (the
    ``--formulation`` option) wins over the file and over ``--set``.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{origin}: must be a table of keys, got {type(data).__name__}")
    merged = copy.deepcopy(data)
    given = _apply_overrides(merged, origin, overrides)
    if formulation is not None:
        merged["formulation"] = formulation
        given["formulation"] = f"--formulation {formulation!r}"
    return _build(merged, _Checker(origin, given))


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
    except tomllib.TOMLDecodeError:
        return key, value.strip()
    if set(parsed) != {"v"}:  # "1\nfoo = 2" must not smuggle in a second key
        return key, value.strip()
    return key, parsed["v"]


def _apply_overrides(data: dict, origin: str, overrides: Sequence[str]) -> dict[str, str]:
    """Merge ``--set`` texts into ``data``; return {key path: where it came from}."""
    given = {}
    for text in overrides:
        key, value = _split_override(text, origin)
        where = f"--set {text!r}"
        if key in SETTABLE_TOP_KEYS:
            data[key] = value
            given[key] = where
        elif key in PARAMETER_KEYS:
            parameters = data.setdefault("parameters", {})
            if not isinstance(parameters, dict):
                raise ScenarioError(f"{origin}: parameters: must be a table, got {type(parameters).__name__}")
            parameters[key] = value
            given[f"parameters.{key}"] = where
        else:
            allowed = ", ".join(SETTABLE_TOP_KEYS + PARAMETER_KEYS)
            raise ScenarioError(f"{origin}: {key} (from {where}): not settable; allowed: {allowed}")
    return given


def _build(data: dict, check: _Checker) -> Scenario:
    """Check every value of the merged dict and turn it into a Scenario."""
    check.known_keys(data, TOP_KEYS, "")
    data["formulation"] = check.formulation(data)
    data["name"] = check.name(data)
    norm_based = data["formulation"].startswith("norm")
    step = check.positive(data, "step", "")
    duration = check.positive(data, "duration", "")
    check.multiple_of(duration, step, "duration", "step")
    output_interval = check.optional_positive(data, "output_interval", "") or step
    check.multiple_of(output_interval, step, "output_interval", "step")
    check.multiple_of(duration, output_interval, "duration", "output_interval")
    parameters = check.table(data, "parameters")
    check.known_keys(parameters, PARAMETER_KEYS, "parameters.")
    omega = check.positive(parameters, "omega", "parameters.")
    zeta = check.positive(parameters, "zeta", "parameters.")
    default_mass = check.optional_positive(parameters, "mass", "parameters.")
    default_buffer = check.buffer(parameters, "parameters.", norm_based)
    agents = tuple(
        check.agent(entry, f"agents[{index}].", norm_based, default_mass, default_buffer)
        for index, entry in enumerate(check.agent_tables(data))
    )
    tables = [parameters, *data["agents"]]
    return Scenario(
        name=data["name"],
        formulation=data["formulation"],
        duration=duration,
        step=step,
        output_interval=output_interval,
        omega=omega,
        zeta=zeta,
        agents=agents,
        rectangular=any(isinstance(table.get("buffer"), (list, tuple)) for table in tables),
        source=tomli_w.dumps(data),
        path="",
    )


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

    def name(self, data: dict) -> str:
        """The scenario name; by default the file's stem, so that results get a useful label."""
        name = data.get("name", Path(self.origin).stem)
        if not isinstance(name, str) or not name.strip():
            self.fail("name", f"must be a non-empty string, got {name!r}")
        return name

    def number(self, value: object, key: str) -> float:
        """A finite int or float; bool is rejected although Python counts it as an int."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {value!r}")
        return float(value)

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
        count = round(value / unit)
        if count < 1 or abs(count * unit - value) > MULTIPLE_TOLERANCE * value:
            ratio = f"{value / unit:.12g} x {unit_key}"
            self.fail(key, f"must be a whole multiple of {unit_key} = {unit!r}, got {value!r} = {ratio}")

    def pair(self, table: dict, name: str, prefix: str) -> tuple[float, float]:
        """A required [x, y] array of two finite numbers."""
        key = f"{prefix}{name}"
        if name not in table:
            self.fail(key, "missing (required): [x, y]")
        value = table[name]
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(key, f"must be an array of 2 numbers [x, y], got {value!r}")
        return (self.number(value[0], f"{key}[0]"), self.number(value[1], f"{key}[1]"))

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

    def agent(self, entry: dict, prefix: str, norm_based: bool,
              default_mass: float | None, default_buffer: tuple[float, float] | None) -> Agent:
        """One [[agents]] table; mass and buffer fall back to the [parameters] defaults."""
        self.known_keys(entry, AGENT_KEYS, prefix)
        position = self.pair(entry, "position", prefix)
        velocity = self.pair(entry, "velocity", prefix)
        mass = self.optional_positive(entry, "mass", prefix) or default_mass
        buffer = self.buffer(entry, prefix, norm_based) or default_buffer
        for key, value in (("mass", mass), ("buffer", buffer)):
            if value is None:
                self.fail(f"{prefix}{key}", "missing; set it on the agent or in [parameters]")
        return Agent(position, velocity, mass, buffer)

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
