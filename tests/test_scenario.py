"""Scenario files (SPEC 4): the paper case, every validation rule, overrides and round trip."""

import dataclasses
import tomllib
from pathlib import Path

import pytest

from gplc_sym.formulations import NAMES as FORMULATIONS, formulation_name
from gplc_sym.scenario import (
    Agent,
    ScenarioError,
    load_scenario,
    parse_override,
    scenario_from_dict,
)

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper" / "headon.toml"

BASE = """\
formulation = "component-centralized"
duration = 4.0
step = 0.005

[parameters]
mass = 10.0
buffer = 6.0
omega = 2.0
zeta = 0.5

[[agents]]
position = [-10.0, 0.0]
velocity = [10.0, 0.0]

[[agents]]
position = [10.0, 0.0]
velocity = [-10.0, 0.0]
"""


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def edited(old: str, new: str) -> str:
    """BASE with one fragment replaced; fails loudly if the fragment is not there."""
    assert old in BASE
    return BASE.replace(old, new, 1)


def error_of(path: Path, **kwargs) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kwargs)
    return str(info.value)


def assert_error(tmp_path: Path, text: str, key: str, *words: str, **kwargs) -> str:
    """Loading ``text`` fails with a message that names the file, the key and ``words``."""
    path = write(tmp_path, text)
    message = error_of(path, **kwargs)
    assert message.startswith(f"{path}: "), message
    assert f" {key}" in message or f": {key}" in message, message
    for word in words:
        assert word in message, message
    return message


def test_paper_case_loads_to_table_3_values():
    scenario = load_scenario(PAPER)
    assert scenario.name == "headon"
    assert scenario.formulation == "component-centralized"
    assert (scenario.duration, scenario.step, scenario.output_interval) == (4.0, 0.005, 0.005)
    assert (scenario.omega, scenario.zeta) == (2.0, 0.5)
    assert scenario.agents == (
        Agent(position=(-10.0, 0.0), velocity=(10.0, 0.0), mass=10.0, buffer=(6.0, 6.0)),
        Agent(position=(10.0, 0.0), velocity=(-10.0, 0.0), mass=10.0, buffer=(6.0, 6.0)),
    )
    assert not scenario.rectangular
    assert (scenario.n_agents, scenario.n_steps, scenario.output_every) == (2, 800, 1)
    assert scenario.path == str(PAPER)


def test_paper_file_says_it_is_section_4():
    assert "Section 4" in PAPER.read_text()


def test_defaults_name_from_stem_and_output_interval_from_step(tmp_path):
    scenario = load_scenario(write(tmp_path, BASE, "my-case.toml"))
    assert scenario.name == "my-case"
    assert scenario.output_interval == scenario.step
    assert scenario.output_every == 1


def test_per_agent_values_override_parameters(tmp_path):
    text = edited("velocity = [10.0, 0.0]\n", "velocity = [10.0, 0.0]\nmass = 12\nbuffer = [6.0, 3.0]\n")
    scenario = load_scenario(write(tmp_path, text))
    assert scenario.agents[0].mass == 12.0 and isinstance(scenario.agents[0].mass, float)
    assert scenario.agents[0].buffer == (6.0, 3.0)
    assert scenario.agents[1].mass == 10.0 and scenario.agents[1].buffer == (6.0, 6.0)
    assert scenario.rectangular


def test_output_interval_sets_output_every(tmp_path):
    scenario = load_scenario(write(tmp_path, edited("step = 0.005\n", "step = 0.005\noutput_interval = 0.05\n")))
    assert scenario.output_every == 10


@pytest.mark.parametrize("value, name", [
    ("norm-centralized", "norm-centralized"),
    ("Component-Decentralized", "component-decentralized"),
    ("1", "norm-centralized"), ("2", "component-centralized"),
    ("3", "component-decentralized"), ("4", "norm-decentralized"),
    (1, "norm-centralized"), (4, "norm-decentralized"),
])
def test_formulation_name_accepts_names_and_digits(value, name):
    assert formulation_name(value) == name


@pytest.mark.parametrize("value", ["5", 0, 5, True, "norm", "", None, 2.0])
def test_formulation_name_rejects_with_the_accepted_names(value):
    with pytest.raises(ValueError) as info:
        formulation_name(value)
    assert repr(value) in str(info.value)
    assert all(name in str(info.value) for name in FORMULATIONS)


def test_formulation_argument_overrides_file(tmp_path):
    path = write(tmp_path, BASE)
    assert load_scenario(path, formulation=3).formulation == "component-decentralized"
    scenario = load_scenario(path, formulation="1")
    assert scenario.formulation == "norm-centralized"
    assert tomllib.loads(scenario.source)["formulation"] == "norm-centralized"


def test_digit_formulation_in_file_is_canonicalized(tmp_path):
    scenario = load_scenario(write(tmp_path, edited('"component-centralized"', "4")))
    assert scenario.formulation == "norm-decentralized"


def test_bad_formulation_in_file(tmp_path):
    assert_error(tmp_path, edited('"component-centralized"', '"sideways"'), "formulation", "sideways",
                 "norm-centralized")


def test_bad_formulation_argument(tmp_path):
    assert_error(tmp_path, BASE, "formulation", "--formulation", "7", formulation="7")


def test_missing_formulation(tmp_path):
    assert_error(tmp_path, edited('formulation = "component-centralized"\n', ""), "formulation", "missing")


def test_missing_formulation_given_by_argument(tmp_path):
    path = write(tmp_path, edited('formulation = "component-centralized"\n', ""))
    assert load_scenario(path, formulation=2).formulation == "component-centralized"


@pytest.mark.parametrize("old, new, key", [
    ("step = 0.005\n", "step = 0.005\nspeed = 3\n", "speed"),
    ("zeta = 0.5\n", "zeta = 0.5\nomgea = 2\n", "parameters.omgea"),
    ("velocity = [10.0, 0.0]\n", "velocity = [10.0, 0.0]\nbody = 3\n", "agents[0].body"),
    ("velocity = [-10.0, 0.0]\n", "velocity = [-10.0, 0.0]\nzeta = 3\n", "agents[1].zeta"),
])
def test_unknown_keys_at_each_level(tmp_path, old, new, key):
    message = assert_error(tmp_path, edited(old, new), key, "unknown key")
    allowed = {"speed": "parameters, agents", "parameters.omgea": "mass, buffer, omega, zeta"}
    assert allowed.get(key, "position, velocity, mass, buffer") in message


@pytest.mark.parametrize("old, new, key", [
    ("duration = 4.0", 'duration = "4"', "duration"),
    ("step = 0.005", "step = [0.005]", "step"),
    ("omega = 2.0", "omega = true", "parameters.omega"),
    ("mass = 10.0", "mass = false", "parameters.mass"),
    ("buffer = 6.0", 'buffer = "6"', "parameters.buffer"),
    ("position = [-10.0, 0.0]", "position = [-10.0, true]", "agents[0].position[1]"),
    ("position = [-10.0, 0.0]", 'position = ["a", 0.0]', "agents[0].position[0]"),
    ("position = [-10.0, 0.0]", "position = [-10.0, 0.0, 1.0]", "agents[0].position"),
    ("velocity = [10.0, 0.0]", "velocity = 10.0", "agents[0].velocity"),
    ('formulation = "component-centralized"',
     'formulation = "component-centralized"\nname = 3', "name"),
])
def test_wrong_types(tmp_path, old, new, key):
    assert_error(tmp_path, edited(old, new), key, "must be")


def test_bool_is_not_a_number(tmp_path):
    assert_error(tmp_path, edited("zeta = 0.5", "zeta = true"), "parameters.zeta", "must be a number", "bool")


@pytest.mark.parametrize("literal", ["nan", "inf", "-inf", "+nan"])
@pytest.mark.parametrize("old, key", [
    ("duration = 4.0", "duration"),
    ("zeta = 0.5", "parameters.zeta"),
    ("position = [-10.0, 0.0]", "agents[0].position[0]"),
    ("velocity = [10.0, 0.0]", "agents[0].velocity[0]"),
])
def test_non_finite_numbers(tmp_path, literal, old, key):
    name, _, value = old.partition(" = ")
    new = f"{name} = [{literal}, 0.0]" if value.startswith("[") else f"{name} = {literal}"
    assert_error(tmp_path, edited(old, new), key, "finite")


@pytest.mark.parametrize("old, key", [
    ("mass = 10.0", "parameters.mass"),
    ("omega = 2.0", "parameters.omega"),
    ("zeta = 0.5", "parameters.zeta"),
    ("step = 0.005", "step"),
    ("buffer = 6.0", "parameters.buffer"),
    ("duration = 4.0", "duration"),
])
@pytest.mark.parametrize("bad", ["0", "-3.0"])
def test_non_positive_values(tmp_path, old, key, bad):
    name = old.partition(" = ")[0]
    assert_error(tmp_path, edited(old, f"{name} = {bad}"), key, "must be > 0", bad)


def test_non_positive_agent_mass_names_the_agent(tmp_path):
    text = edited("velocity = [-10.0, 0.0]\n", "velocity = [-10.0, 0.0]\nmass = -3.0\n")
    message = assert_error(tmp_path, text, "agents[1].mass")
    assert message.endswith("agents[1].mass: must be > 0, got -3.0")


def test_non_positive_output_interval(tmp_path):
    assert_error(tmp_path, edited("step = 0.005\n", "step = 0.005\noutput_interval = -0.005\n"),
                 "output_interval", "must be > 0")


@pytest.mark.parametrize("buffer, key", [
    ("[6.0, 0.0]", "parameters.buffer[1]"),
    ("[-1, 3]", "parameters.buffer[0]"),
    ("[6.0]", "parameters.buffer"),
    ("[6.0, 3.0, 1.0]", "parameters.buffer"),
])
def test_bad_rectangular_buffers(tmp_path, buffer, key):
    assert_error(tmp_path, edited("buffer = 6.0", f"buffer = {buffer}"), key, "must be")


def test_missing_agents(tmp_path):
    assert_error(tmp_path, BASE.split("[[agents]]")[0], "agents", "at least one")


def test_empty_agents(tmp_path):
    text = BASE.split("[parameters]")[0] + "agents = []\n[parameters]" + BASE.split("[parameters]")[1].split("[[agents]]")[0]
    assert_error(tmp_path, text, "agents", "at least one")


def test_agents_as_a_table(tmp_path):
    text = BASE.split("[[agents]]")[0] + "[agents]\nposition = [0.0, 0.0]\n"
    assert_error(tmp_path, text, "agents", "[[agents]]")


def test_missing_position(tmp_path):
    assert_error(tmp_path, edited("position = [10.0, 0.0]\n", ""), "agents[1].position", "missing")


def test_mass_missing_from_agent_and_parameters(tmp_path):
    assert_error(tmp_path, edited("mass = 10.0\n", ""), "agents[0].mass", "missing", "[parameters]")


def test_buffer_missing_from_agent_and_parameters(tmp_path):
    assert_error(tmp_path, edited("buffer = 6.0\n", ""), "agents[0].buffer", "missing")


@pytest.mark.parametrize("key", ["omega", "zeta"])
def test_omega_and_zeta_required_in_parameters(tmp_path, key):
    line = {"omega": "omega = 2.0\n", "zeta": "zeta = 0.5\n"}[key]
    assert_error(tmp_path, edited(line, ""), f"parameters.{key}", "missing", "global")


@pytest.mark.parametrize("formulation", ["norm-centralized", "norm-decentralized"])
def test_rectangle_with_norm_formulation(tmp_path, formulation):
    text = edited('"component-centralized"', f'"{formulation}"').replace("buffer = 6.0", "buffer = [6.0, 3.0]")
    assert_error(tmp_path, text, "parameters.buffer", "circles")


def test_rectangle_on_an_agent_with_norm_formulation(tmp_path):
    text = edited("velocity = [-10.0, 0.0]\n", "velocity = [-10.0, 0.0]\nbuffer = [6, 3]\n")
    assert_error(tmp_path, text, "agents[1].buffer", "circles", formulation=1)


def test_scalar_buffer_is_circle_or_square_of_r(tmp_path):
    path = write(tmp_path, BASE)
    for number in range(1, 5):
        assert load_scenario(path, formulation=number).agents[0].buffer == (6.0, 6.0)


def test_duration_not_a_multiple_of_step(tmp_path):
    assert_error(tmp_path, edited("duration = 4.0", "duration = 4.0025"), "duration", "whole multiple",
                 "0.005", "4.0025")


def test_output_interval_not_a_multiple_of_step(tmp_path):
    assert_error(tmp_path, edited("step = 0.005\n", "step = 0.005\noutput_interval = 0.0125\n"),
                 "output_interval", "whole multiple", "0.0125")


def test_duration_not_a_multiple_of_output_interval(tmp_path):
    assert_error(tmp_path, edited("step = 0.005\n", "step = 0.005\noutput_interval = 0.015\n"),
                 "duration", "whole multiple of output_interval")


def test_decimal_multiples_are_accepted_despite_rounding(tmp_path):
    scenario = load_scenario(write(tmp_path, edited("duration = 4.0", "duration = 0.3").replace("0.005", "0.1")))
    assert scenario.n_steps == 3


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.toml"
    message = error_of(path)
    assert str(path) in message and "not found" in message


def test_invalid_toml_includes_the_parser_message(tmp_path):
    path = write(tmp_path, BASE + "zeta = = 1\n")
    message = error_of(path)
    assert message.startswith(f"{path}: invalid TOML")
    assert "line 18" in message


def test_duplicate_key_is_invalid_toml(tmp_path):
    path = write(tmp_path, edited("duration = 4.0\n", "duration = 4.0\nduration = 5.0\n"))
    assert "invalid TOML" in error_of(path)


def test_overrides_change_values_and_appear_in_source(tmp_path):
    path = write(tmp_path, BASE)
    overrides = ["zeta=1.1", "omega=1.821", "duration=6", "name=overdamped", "buffer=[6,3]",
                 "formulation=component-decentralized", "output_interval=0.01", "mass=12", "step=0.01"]
    scenario = load_scenario(path, overrides=overrides)
    assert (scenario.zeta, scenario.omega, scenario.duration, scenario.name) == (1.1, 1.821, 6.0, "overdamped")
    assert scenario.formulation == "component-decentralized"
    assert scenario.agents[0].buffer == (6.0, 3.0) and scenario.rectangular
    assert (scenario.agents[1].mass, scenario.step, scenario.output_every, scenario.n_steps) == (12.0, 0.01, 1, 600)
    source = tomllib.loads(scenario.source)
    assert source["parameters"] == {"mass": 12, "buffer": [6, 3], "omega": 1.821, "zeta": 1.1}
    assert (source["duration"], source["name"], source["formulation"]) == (6, "overdamped", "component-decentralized")


def test_override_mass_keeps_agent_own_mass(tmp_path):
    path = write(tmp_path, edited("velocity = [10.0, 0.0]\n", "velocity = [10.0, 0.0]\nmass = 20.0\n"))
    scenario = load_scenario(path, overrides=["mass=12"])
    assert [agent.mass for agent in scenario.agents] == [20.0, 12.0]


def test_formulation_argument_wins_over_set(tmp_path):
    scenario = load_scenario(write(tmp_path, BASE), formulation=1, overrides=["formulation=2"])
    assert scenario.formulation == "norm-centralized"


def test_overrides_create_a_missing_parameters_table(tmp_path):
    text = BASE.split("[parameters]")[0] + "[[agents]]" + BASE.split("[[agents]]", 1)[1]
    scenario = load_scenario(write(tmp_path, text), overrides=["mass=1", "buffer=2", "omega=3", "zeta=4"])
    assert (scenario.omega, scenario.zeta, scenario.agents[0].mass, scenario.agents[0].buffer) == (3, 4, 1, (2, 2))


@pytest.mark.parametrize("text, key", [
    ("agents=[]", "agents"),
    ("foo=1", "foo"),
    ("parameters.zeta=1", "parameters.zeta"),
    ("position=[1,2]", "position"),
])
def test_bad_override_keys(tmp_path, text, key):
    message = assert_error(tmp_path, BASE, key, "not settable", "--set", overrides=[text])
    assert "zeta" in message.split("allowed:")[1]


@pytest.mark.parametrize("text", ["zeta", "=1.1", "  =1"])
def test_bad_override_format(tmp_path, text):
    assert_error(tmp_path, BASE, "--set", "KEY=VALUE", repr(text), overrides=[text])


@pytest.mark.parametrize("text, key, words", [
    ("zeta=-1", "parameters.zeta", ("must be > 0", "--set 'zeta=-1'")),
    ("zeta=abc", "parameters.zeta", ("must be a number", "--set")),
    ("zeta=", "parameters.zeta", ("must be a number", "--set")),
    ("mass=nan", "parameters.mass", ("finite", "--set")),
    ("duration=true", "duration", ("must be a number", "--set")),
    ("step=0.003", "duration", ("whole multiple",)),
    ("formulation=9", "formulation", ("unknown formulation", "--set")),
    ("buffer=[6,-3]", "parameters.buffer[1]", ("must be > 0",)),
    ("name=", "name", ("non-empty", "--set")),
])
def test_bad_override_values(tmp_path, text, key, words):
    assert_error(tmp_path, BASE, key, *words, overrides=[text])


def test_rectangle_override_with_norm_formulation(tmp_path):
    assert_error(tmp_path, BASE, "parameters.buffer", "circles", "--set", formulation="norm-centralized",
                 overrides=["buffer=[6,3]"])


@pytest.mark.parametrize("text, expected", [
    ("zeta=1.1", ("zeta", 1.1)),
    ("duration=6", ("duration", 6)),
    (" omega = 2 ", ("omega", 2)),
    ("buffer=[6,3]", ("buffer", [6, 3])),
    ("name=foo", ("name", "foo")),
    ('name="two words"', ("name", "two words")),
    ("formulation=component-centralized", ("formulation", "component-centralized")),
    ("zeta=true", ("zeta", True)),
    ("zeta=1\nomega = 3", ("zeta", "1\nomega = 3")),
    ("name=a=b", ("name", "a=b")),
])
def test_parse_override(text, expected):
    assert parse_override(text) == expected


def test_parse_override_without_equals():
    with pytest.raises(ScenarioError, match="KEY=VALUE"):
        parse_override("zeta")


@pytest.mark.parametrize("overrides, formulation", [
    ((), None),
    (("zeta=1.1", "buffer=[6,3]", "output_interval=0.05"), "component-decentralized"),
    (("name=x",), 4),
])
def test_source_round_trips(overrides, formulation):
    scenario = load_scenario(PAPER, formulation=formulation, overrides=overrides)
    again = scenario_from_dict(tomllib.loads(scenario.source))
    assert dataclasses.replace(again, path=scenario.path) == scenario


def test_source_round_trips_with_per_agent_values_and_default_name(tmp_path):
    text = edited("velocity = [10.0, 0.0]\n", "velocity = [10.0, 0.0]\nmass = 12\nbuffer = [6.0, 3.0]\n")
    scenario = load_scenario(write(tmp_path, text, "stem-name.toml"))
    again = scenario_from_dict(tomllib.loads(scenario.source), origin="elsewhere.toml")
    assert again.name == "stem-name"
    assert dataclasses.replace(again, path=scenario.path) == scenario


def test_scenario_from_dict_validates_and_does_not_mutate_input():
    data = tomllib.loads(BASE)
    snapshot = tomllib.loads(BASE)
    scenario = scenario_from_dict(data, overrides=["zeta=1.1"])
    assert data == snapshot
    assert scenario.zeta == 1.1 and scenario.path == "" and scenario.name == "<scenario>"
    data["parameters"]["zeta"] = 0
    with pytest.raises(ScenarioError, match=r"^memory: parameters\.zeta: must be > 0"):
        scenario_from_dict(data, origin="memory")


def test_scenario_is_frozen():
    scenario = load_scenario(PAPER)
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.zeta = 1.1  # type: ignore[misc]


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)


# -- the name is a plain file name; the run length is bounded (SPEC 4) ----------------------

@pytest.mark.parametrize("name, words", [
    ("a/b", ("'/'",)),
    ("..\\up", ("without",)),
    ("nul\x00byte", ("control",)),
    ("tab\there", ("control",)),
    ("new\nline", ("control",)),
    ("del\x7f", ("control",)),
    ("sep\u2028arator", ("control",)),
    (".", ("'.'",)),
    ("..", ("'.'",)),
    (".hidden", ("'.'",)),
    (" padded", ("white space",)),
    ("padded ", ("white space",)),
    ("", ("non-empty",)),
    ("   ", ("non-empty",)),
])
def test_name_must_be_a_plain_file_name(tmp_path, name, words):
    text = BASE.replace('formulation = "component-centralized"\n',
                        f'formulation = "component-centralized"\nname = {tomli_w_string(name)}\n')
    assert_error(tmp_path, text, "name", *words)


def tomli_w_string(text: str) -> str:
    """A TOML basic string of ``text``, control characters escaped."""
    import tomli_w
    return tomli_w.dumps({"v": text}).partition(" = ")[2].strip()


@pytest.mark.parametrize("name", ["headon", "crossing-6", "run 2", "émile", "a.b", "x" * 195, "é" * 97])
def test_ordinary_names_are_accepted(tmp_path, name):
    scenario = load_scenario(write(tmp_path, BASE), overrides=[f"name={name}"])
    assert scenario.name == name


def test_name_length_leaves_room_for_the_longest_output_file_name(tmp_path):
    """195 bytes + _component-decentralized_ + a 16-byte backend + .h5 + 16 bytes for the
    writer's temporary file = 255: one byte more is refused, whatever the formulation."""
    from gplc_sym.scenario import output_file_name
    path = write(tmp_path, BASE)
    longest = load_scenario(path, overrides=["name=" + "x" * 195], formulation=3)
    assert len(output_file_name(longest.name, longest.formulation, "b" * 16)) + 16 == 255
    message = error_of(path, overrides=["name=" + "x" * 196], formulation=1)
    assert "name" in message and "too long" in message and "196 bytes" in message and "at most 195" in message
    assert "é" * 98 not in error_of(path, overrides=["name=" + "é" * 98])  # long values are shortened


def test_name_from_a_hidden_file_stem_is_refused(tmp_path):
    path = write(tmp_path, BASE, ".case.toml")
    assert "name" in error_of(path)
    assert load_scenario(path, overrides=["name=visible"]).name == "visible"


def test_output_file_name():
    from gplc_sym.scenario import output_file_name
    assert output_file_name("headon", "norm-centralized", "fmu-cs") == "headon_norm-centralized_fmu-cs.h5"
    assert output_file_name("pend", "system:pendulum", "python") == "pend_system-pendulum_python.h5"


@pytest.mark.parametrize("overrides, key", [
    (["duration=1e308", "step=1e-300"], "duration"),
    (["duration=5000001", "step=0.005"], "duration"),
    (["duration=1e9", "step=0.5", "output_interval=0.5"], "duration"),
    (["step=1e-300", "duration=1e-290"], "duration"),
])
def test_too_many_steps(tmp_path, overrides, key):
    message = assert_error(tmp_path, BASE, key, "at most 1e+09", overrides=overrides)
    assert "--set" in message


def test_exactly_a_billion_steps_is_accepted(tmp_path):
    scenario = load_scenario(write(tmp_path, BASE), overrides=["duration=1e9", "step=1"])
    assert scenario.n_steps == 10 ** 9


def test_output_interval_longer_than_duration(tmp_path):
    assert_error(tmp_path, BASE, "output_interval", "at most duration", overrides=["output_interval=1e308"])


def test_integer_too_large_for_a_float(tmp_path):
    assert_error(tmp_path, edited("duration = 4.0", "duration = " + "9" * 400), "duration", "finite")
