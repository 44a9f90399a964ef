"""Property-based bad input for `gplc simulate` (SPEC 4, 6): whatever is wrong with a scenario
file or a --set, the command exits 2 with one message on stderr naming the file and the key,
no traceback, and writes nothing.

Each case starts from a valid scenario and breaks one thing, so the key that must be named is
known. The command runs in-process (gplc_sym.cli.main); it fails during validation, before any
simulation, so a few hundred examples take a few seconds.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from dataclasses import dataclass
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gplc_sym.cli import main
from gplc_sym.formulations import formulation_name
from gplc_sym.scenario import AGENT_KEYS, PARAMETER_KEYS, TOP_KEYS

FUZZ = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
"""60 examples per property, 9 properties: a few seconds. No example database in the checkout."""


def base() -> dict:
    """A valid two-robot scenario (fresh each time: cases mutate it)."""
    return {
        "name": "fuzz",
        "formulation": "component-centralized",
        "duration": 1.0,
        "step": 0.01,
        "parameters": {"mass": 10.0, "buffer": 6.0, "omega": 2.0, "zeta": 0.5},
        "agents": [
            {"position": [-10.0, 0.0], "velocity": [10.0, 0.0]},
            {"position": [10.0, 0.0], "velocity": [-10.0, 0.0]},
        ],
    }


@dataclass
class Case:
    """A scenario file's bytes, the --set texts, and the key the message must name."""

    text: bytes
    key: str
    overrides: tuple[str, ...] = ()


def case_of(data: dict, key: str, overrides: tuple[str, ...] = ()) -> Case:
    return Case(tomli_w.dumps(data).encode(), key, overrides)


def key_text(path: tuple) -> str:
    """("agents", 1, "mass") -> "agents[1].mass", as messages spell keys."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


def put(data: dict, path: tuple, value: object) -> dict:
    target = data
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = value
    return data


AGENT = st.integers(0, 1)
POSITIVE_KEYS = st.one_of(
    st.sampled_from([("duration",), ("step",), ("output_interval",)]),
    st.sampled_from(["mass", "buffer", "omega", "zeta"]).map(lambda k: ("parameters", k)),
    st.tuples(st.just("agents"), AGENT, st.sampled_from(["mass", "buffer"])),
)
PAIR_KEYS = st.tuples(st.just("agents"), AGENT, st.sampled_from(["position", "velocity"]))
NOT_A_NUMBER = st.one_of(
    st.text(max_size=5), st.booleans(),
    st.lists(st.integers(0, 5), max_size=3).filter(lambda v: len(v) != 2),  # [r_x, r_y] could be a buffer
    st.dictionaries(st.sampled_from("ab"), st.integers(0, 3), max_size=2),
)
NON_FINITE = st.one_of(st.sampled_from([float("nan"), float("inf"), float("-inf")]),
                       st.integers(min_value=10 ** 309, max_value=10 ** 400))
NON_POSITIVE = st.one_of(st.floats(max_value=0.0, allow_nan=False, allow_infinity=False), st.integers(max_value=0))
IDENTIFIER = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_-0123456789", min_size=1, max_size=12)


def is_formulation(value: object) -> bool:
    try:
        formulation_name(value)  # type: ignore[arg-type]
    except ValueError:
        return False
    return True


@st.composite
def wrong_types(draw) -> Case:
    kind = draw(st.sampled_from(["number", "pair", "pair element", "name", "formulation"]))
    data = base()
    if kind == "number":
        path = draw(POSITIVE_KEYS)
        return case_of(put(data, path, draw(NOT_A_NUMBER)), key_text(path))
    if kind == "pair":
        path = draw(PAIR_KEYS)
        value = draw(st.one_of(st.floats(allow_nan=False), st.text(max_size=3), st.booleans(),
                               st.lists(st.floats(-5, 5), max_size=4).filter(lambda v: len(v) != 2)))
        return case_of(put(data, path, value), key_text(path))
    if kind == "pair element":
        path = draw(PAIR_KEYS)
        index = draw(st.integers(0, 1))
        value = [0.0, 0.0]
        value[index] = draw(st.one_of(st.text(max_size=3), st.booleans(), st.lists(st.integers(), max_size=2)))
        return case_of(put(data, path, value), key_text(path) + f"[{index}]")
    if kind == "name":
        return case_of(put(data, ("name",), draw(st.one_of(st.integers(), st.floats(allow_nan=False), st.booleans(),
                                                           st.lists(st.text(max_size=2), max_size=2)))), "name")
    value = draw(st.one_of(st.integers(), st.booleans(), st.floats(allow_nan=False), st.text(max_size=12))
                 .filter(lambda v: not is_formulation(v)))
    return case_of(put(data, ("formulation",), value), "formulation")


@st.composite
def unknown_keys(draw) -> Case:
    where = draw(st.sampled_from(["top", "parameters", "agent"]))
    data = base()
    if where == "top":
        key = draw(IDENTIFIER.filter(lambda k: k not in (*TOP_KEYS, "model", "initial")))
        return case_of(put(data, (key,), 1), key)
    if where == "parameters":
        key = draw(IDENTIFIER.filter(lambda k: k not in PARAMETER_KEYS))
        return case_of(put(data, ("parameters", key), 1), f"parameters.{key}")
    index = draw(AGENT)
    key = draw(IDENTIFIER.filter(lambda k: k not in AGENT_KEYS))
    return case_of(put(data, ("agents", index, key), 1), f"agents[{index}].{key}")


@st.composite
def bad_numbers(draw) -> Case:
    """Non-finite anywhere a number goes; non-positive where it must be > 0."""
    data = base()
    if draw(st.booleans()):
        path = draw(POSITIVE_KEYS)
        return case_of(put(data, path, draw(st.one_of(NON_FINITE, NON_POSITIVE))), key_text(path))
    path, index = draw(PAIR_KEYS), draw(st.integers(0, 1))
    value = [1.0, 1.0]
    value[index] = draw(NON_FINITE)
    return case_of(put(data, path, value), key_text(path) + f"[{index}]")


BAD_CHARACTERS = st.sampled_from(["/", "\\", "\x00", "\x01", "\n", "\t", "\x1b", "\x7f", "\u2028"])
BAD_NAMES = st.one_of(
    st.tuples(st.text(max_size=5), BAD_CHARACTERS, st.text(max_size=5)).map("".join),
    st.sampled_from([".", "..", "", " ", "\t"]),
    st.text(max_size=8).map(lambda t: "." + t),
    st.text(min_size=1, max_size=5).map(lambda t: f" {t}"),
    st.integers(196, 400).map(lambda n: "n" * n),
    st.integers(98, 200).map(lambda n: "é" * n),  # two bytes each in UTF-8
)
SET_SAFE_BAD_NAMES = st.one_of(  # --set strips the value, so no surrounding white space here
    st.tuples(st.text("abc", min_size=1, max_size=3), st.sampled_from(["/", "\\", "\x00", "\x1b"]),
              st.text("abc", min_size=1, max_size=3)).map("".join),
    st.sampled_from([".", "..", ".hidden"]),
    st.integers(196, 400).map(lambda n: "n" * n),
)


@st.composite
def bad_names(draw) -> Case:
    if draw(st.booleans()):
        return case_of(put(base(), ("name",), draw(BAD_NAMES)), "name")
    return case_of(base(), "name", (f"name={draw(SET_SAFE_BAD_NAMES)}",))


BROKEN_FRAGMENTS = st.sampled_from(["x = ", "[[", "= 1", 'a = "unterminated', "[parameters]",  # a second one
                                    "step = 0.01 0.02", "[agents", "}", "name = 'a' = 'b'"])


@st.composite
def broken_toml(draw) -> Case:
    """Not TOML at all: a broken line anywhere, or bytes that are not UTF-8. The file is named."""
    lines = tomli_w.dumps(base()).splitlines()
    if draw(st.booleans()):
        at = draw(st.integers(0, len(lines)))
        text = "\n".join([*lines[:at], draw(BROKEN_FRAGMENTS), *lines[at:]]).encode()
    else:
        text = "\n".join(lines).encode() + b"\nname2 = \"" + draw(st.sampled_from([b"\xff", b"\xc3\x28", b"\x80"])) + b"\"\n"
    return Case(text, "invalid TOML")


@st.composite
def huge_sample_counts(draw) -> Case:
    """duration / step beyond 10^9 or overflowing to inf, in the file or by --set."""
    step = draw(st.floats(min_value=5e-324, max_value=1e-3, allow_subnormal=True))
    factor = draw(st.floats(min_value=2e9, max_value=1e300))
    duration = min(step * factor, 1e308)
    if draw(st.booleans()):
        data = put(put(base(), ("step",), step), ("duration",), duration)
        return case_of(data, "duration")
    return case_of(base(), "duration", (f"step={step!r}", f"duration={duration!r}"))


@st.composite
def bad_agent_tables(draw) -> Case:
    data = base()
    kind = draw(st.sampled_from(["value", "missing", "no agents key", "mixed"]))
    if kind == "value":
        value = draw(st.one_of(st.just([]), st.integers(), st.text(max_size=3), st.booleans(),
                               st.lists(st.integers(), min_size=1, max_size=3),
                               st.just({"position": [0.0, 0.0], "velocity": [0.0, 0.0]})))
        return case_of(put(data, ("agents",), value), "agents")
    if kind == "missing":
        index, key = draw(AGENT), draw(st.sampled_from(["position", "velocity"]))
        del data["agents"][index][key]
        return case_of(data, f"agents[{index}].{key}")
    if kind == "no agents key":
        del data["agents"]
        return case_of(data, "agents")
    data["agents"].append(draw(st.one_of(st.integers(), st.text(max_size=3))))
    return case_of(data, "agents")


@st.composite
def bad_overrides(draw) -> Case:
    kind = draw(st.sampled_from(["unknown", "non-positive", "non-finite", "not a number"]))
    if kind == "unknown":
        key = draw(IDENTIFIER.filter(lambda k: k not in ("name", "formulation", "model", "duration", "step",
                                                         "output_interval", "mass", "buffer", "omega", "zeta")))
        return case_of(base(), key, (f"{key}={draw(st.integers())}",))
    key = draw(st.sampled_from(["duration", "step", "mass", "buffer", "omega", "zeta"]))
    shown = key if key in ("duration", "step") else f"parameters.{key}"
    value = {"non-positive": draw(st.sampled_from(["0", "-1", "-0.0", "-1e308"])),
             "non-finite": draw(st.sampled_from(["inf", "-inf", "nan", "+inf"])),
             "not a number": draw(st.sampled_from(["abc", "true", "'1'", "{a=1}", ""]))}[kind]
    return case_of(base(), shown, (f"{key}={value}",))


@st.composite
def bad_models(draw) -> Case:
    """A System scenario whose model key cannot name a Python file and a function."""
    data = {"model": None, "duration": 1.0, "step": 0.1, "initial": {"q": [0.0]}}
    data["model"] = draw(st.one_of(
        st.integers(), st.booleans(), st.lists(st.integers(), max_size=2),
        st.text(max_size=12).filter(lambda t: ":" not in t),
        st.text(alphabet="abc_/.", max_size=6).map(lambda t: f"missing_{t}.py:build"),
        st.text(alphabet="abc_", min_size=1, max_size=6).map(lambda t: f"{t}.py:"),
    ))
    return case_of(data, "model")


def run(case: Case) -> None:
    """Write the case, run `gplc simulate`, and check exit 2, the message and that nothing was written."""
    with tempfile.TemporaryDirectory() as folder:
        scenario = Path(folder) / "fuzzed.toml"
        scenario.write_bytes(case.text)
        args = ["simulate", str(scenario), "--out", str(Path(folder) / "run.h5")]
        args += [f"--set={text}" for text in case.overrides]  # = form: a text may start with '-'
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(args)
        message = err.getvalue()
        assert code == 2, (code, message)
        assert "Traceback" not in message and out.getvalue() == "", message
        assert "fuzzed.toml" in message, message
        assert names(message, case.key), (case.key, message)
        assert sorted(p.name for p in Path(folder).iterdir()) == ["fuzzed.toml"], message


def names(message: str, key: str) -> bool:
    """The message names ``key`` as a key: ``: key:``, ``: key (from --set ...)`` or ``: key[i]``."""
    if key == "invalid TOML":
        return ": invalid TOML" in message
    return any(f": {key}{end}" in message for end in (":", " (from", "["))


@FUZZ
@given(wrong_types())
def test_wrong_types(case):
    run(case)


@FUZZ
@given(unknown_keys())
def test_unknown_keys(case):
    run(case)


@FUZZ
@given(bad_numbers())
def test_non_finite_and_non_positive_numbers(case):
    run(case)


@FUZZ
@given(bad_names())
def test_bad_names(case):
    run(case)


@FUZZ
@given(broken_toml())
def test_broken_toml(case):
    run(case)


@FUZZ
@given(huge_sample_counts())
def test_huge_sample_counts(case):
    run(case)


@FUZZ
@given(bad_agent_tables())
def test_bad_agent_tables(case):
    run(case)


@FUZZ
@given(bad_overrides())
def test_bad_overrides(case):
    run(case)


@FUZZ
@given(bad_models())
def test_bad_models(case):
    run(case)


def test_the_base_scenario_is_valid():
    """The cases break one thing each: the scenario they start from must be good."""
    from gplc_sym.scenario import scenario_from_dict
    assert scenario_from_dict(base()).n_agents == 2
