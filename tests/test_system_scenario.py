"""System scenarios (SPEC 8): a `model = "file.py:function"` scenario loads the user's System."""

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from gplc_sym import System
from gplc_sym.cli import main
from gplc_sym.scenario import ScenarioError, SystemScenario, load_scenario, scenario_from_dict

MODEL = '''\
import casadi as ca
from gplc_sym import Constraint, System


def build():
    """A point mass on a rod of a given length, under gravity; `gains` is a vector parameter."""
    s = System("pendulum", 2)
    length, m = s.parameter("length", 1.0), s.parameter("m", 2.0)
    s.parameter("gains", [1.0, 2.0, 3.0])
    s.mass_matrix = m * ca.SX.eye(2)
    s.forces = ca.vertcat(0, -9.81 * m)
    s.add(Constraint(ca.sumsqr(s.q), "==", length ** 2, omega=5.0, zeta=1.0, name="rod"))
    return s


def not_a_system():
    return 42


def raises():
    x = 1
    raise RuntimeError("the model is broken")


def wants_an_argument(n):
    return System("x", n)


not_callable = 3
'''

SCENARIO = '''\
name = "swing"
model = "models/pendulum.py:build"
duration = 1.0
step = 0.01
output_interval = 0.05

[initial]
q = [1.0, 0.0]
qd = [0.0, 0.5]

[parameters]
length = 1.0
gains = [4.0, 5.0, 6.0]
'''


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "pendulum.py").write_text(MODEL)
    return tmp_path


def write(folder: Path, text: str, name: str = "swing.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def error_of(path: Path, **kwargs) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kwargs)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    return message


def test_loads_the_model_and_every_value(folder):
    path = write(folder, SCENARIO)
    scenario = load_scenario(path)
    assert isinstance(scenario, SystemScenario) and isinstance(scenario.system, System)
    assert (scenario.name, scenario.model, scenario.system.name) == ("swing", "models/pendulum.py:build", "pendulum")
    assert scenario.formulation == "system:pendulum"
    assert (scenario.duration, scenario.step, scenario.output_interval) == (1.0, 0.01, 0.05)
    assert (scenario.n_steps, scenario.output_every, scenario.n) == (100, 5, 2)
    assert scenario.q0 == (1.0, 0.0) and scenario.qd0 == (0.0, 0.5)
    assert scenario.parameters == {"length": (1.0,), "m": (2.0,), "gains": (4.0, 5.0, 6.0)}  # m: the default
    assert list(scenario.parameters) == scenario.system.parameter_names
    np.testing.assert_array_equal(scenario.parameter_vector(), [1.0, 2.0, 4.0, 5.0, 6.0])
    assert scenario.path == str(path)
    assert scenario.model_file == str((folder / "models" / "pendulum.py").resolve())
    assert tomllib.loads(scenario.source) == tomllib.loads(SCENARIO)


def test_model_path_is_relative_to_the_scenario_not_the_working_folder(folder, tmp_path_factory, monkeypatch):
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    assert load_scenario(write(folder, SCENARIO)).system.n == 2


def test_defaults_name_qd_output_interval_and_parameters(folder):
    text = 'model = "models/pendulum.py:build"\nduration = 1.0\nstep = 0.01\n[initial]\nq = [0, 1]\n'
    scenario = load_scenario(write(folder, text, "at-rest.toml"))
    assert scenario.name == "at-rest" and scenario.qd0 == (0.0, 0.0) and scenario.output_every == 1
    assert scenario.parameters == {"length": (1.0,), "m": (2.0,), "gains": (1.0, 2.0, 3.0)}
    assert all(isinstance(x, float) for x in scenario.q0)


def test_each_load_runs_the_model_afresh(folder):
    path = write(folder, SCENARIO)
    first, second = load_scenario(path), load_scenario(path)
    assert first.system is not second.system


def test_absolute_model_path(folder, tmp_path_factory):
    model = (folder / "models" / "pendulum.py").resolve()
    other = tmp_path_factory.mktemp("other")
    scenario = load_scenario(write(other, SCENARIO.replace("models/pendulum.py", str(model))))
    assert scenario.model_file == str(model)


def test_scenario_from_dict_resolves_against_base(folder):
    data = tomllib.loads(SCENARIO)
    assert scenario_from_dict(data, "memory", base=folder).system.name == "pendulum"
    with pytest.raises(ScenarioError, match="no such Python file"):
        scenario_from_dict(data, str(folder / "elsewhere" / "x.toml"))


def test_overrides_of_top_level_keys_and_system_parameters(folder):
    scenario = load_scenario(write(folder, SCENARIO),
                             overrides=["duration=2", "m=3.5", "gains=[7, 8, 9]", "name=longer"])
    assert (scenario.duration, scenario.n_steps, scenario.name) == (2.0, 200, "longer")
    assert scenario.parameters["m"] == (3.5,) and scenario.parameters["gains"] == (7.0, 8.0, 9.0)
    source = tomllib.loads(scenario.source)
    assert source["parameters"] == {"length": 1.0, "gains": [7, 8, 9], "m": 3.5} and source["duration"] == 2


def test_a_one_value_parameter_may_be_an_array_of_one(folder):
    scenario = load_scenario(write(folder, SCENARIO.replace("length = 1.0", "length = [1.5]")))
    assert scenario.parameters["length"] == (1.5,)


def test_frozen(folder):
    scenario = load_scenario(write(folder, SCENARIO))
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.step = 1.0  # type: ignore[misc]


# -- bad input: ScenarioError naming the key (exit 2 at the command line) ---------------------

@pytest.mark.parametrize("old, new, key, words", [
    ('"models/pendulum.py:build"', '"models/missing.py:build"', "model", ("no such Python file", "missing.py")),
    ('"models/pendulum.py:build"', '"models/pendulum.py:absent"', "model", ("no function 'absent'",)),
    ('"models/pendulum.py:build"', '"models/pendulum.py:not_callable"', "model", ("no function",)),
    ('"models/pendulum.py:build"', '"models/pendulum.py:not_a_system"', "model", ("must return a gplc_sym.System", "int")),
    ('"models/pendulum.py:build"', '"models/pendulum.py:raises"', "model",
     ("RuntimeError: the model is broken", "pendulum.py:22")),
    ('"models/pendulum.py:build"', '"models/pendulum.py:wants_an_argument"', "model", ("TypeError",)),
    ('"models/pendulum.py:build"', '"models/pendulum.py"', "model", ("FILE.py:FUNCTION",)),
    ('"models/pendulum.py:build"', '"models/pendulum.py:"', "model", ("FILE.py:FUNCTION",)),
    ('"models/pendulum.py:build"', '":build"', "model", ("FILE.py:FUNCTION",)),
    ('"models/pendulum.py:build"', "3", "model", ("FILE.py:FUNCTION",)),
    ('"models/pendulum.py:build"', '"models:build"', "model", ("no such Python file",)),
    ("q = [1.0, 0.0]", "q = [1.0]", "initial.q", ("2 numbers",)),
    ("q = [1.0, 0.0]", "q = [1.0, 0.0, 0.0]", "initial.q", ("2 numbers",)),
    ("q = [1.0, 0.0]", "q = 1.0", "initial.q", ("2 numbers",)),
    ("q = [1.0, 0.0]", 'q = [1.0, "a"]', "initial.q[1]", ("must be a number",)),
    ("q = [1.0, 0.0]", "q = [1.0, nan]", "initial.q[1]", ("finite",)),
    ("q = [1.0, 0.0]\n", "", "initial.q", ("missing",)),
    ("qd = [0.0, 0.5]", "qd = [0.0]", "initial.qd", ("2 numbers",)),
    ("qd = [0.0, 0.5]", "qd = [0.0, 0.5]\nqdd = [0, 0]", "initial.qdd", ("unknown key",)),
    ("[initial]\nq = [1.0, 0.0]\nqd = [0.0, 0.5]\n", "initial = 3\n", "initial", ("must be a table",)),
    ("length = 1.0", "length = 1.0\nwidth = 2.0", "parameters.width", ("unknown parameter", "length, m, gains")),
    ("length = 1.0", "length = true", "parameters.length", ("must be a number",)),
    ("length = 1.0", "length = inf", "parameters.length", ("finite",)),
    ("gains = [4.0, 5.0, 6.0]", "gains = [4.0, 5.0]", "parameters.gains", ("3 numbers",)),
    ("gains = [4.0, 5.0, 6.0]", "gains = 4.0", "parameters.gains", ("3 numbers",)),
    ('name = "swing"', 'name = "a/b"', "name", ("plain file name",)),
    ('name = "swing"', 'name = ".x"', "name", ("'.'",)),
    ("step = 0.01", "step = 0", "step", ("must be > 0",)),
    ("duration = 1.0", "duration = 1e308", "duration", ("at most 1e+09",)),
    ("output_interval = 0.05", "output_interval = 0.013", "output_interval", ("whole multiple",)),
    ('name = "swing"', 'name = "swing"\nformulation = "norm-centralized"', "formulation", ("not allowed with model",)),
    ('name = "swing"', 'name = "swing"\ncolour = 1', "colour", ("unknown key",)),
    ("[initial]", "[[agents]]\nposition = [0, 0]\n[initial]", "agents", ("unknown key",)),
])
def test_bad_system_scenarios(folder, old, new, key, words):
    assert old in SCENARIO
    message = error_of(write(folder, SCENARIO.replace(old, new, 1)))
    assert f": {key}" in message, message
    for word in words:
        assert word in message, message


def test_exception_while_running_the_model_file(folder):
    (folder / "models" / "broken.py").write_text("import math\n\nraise ValueError('at import')\n")
    message = error_of(write(folder, SCENARIO.replace("pendulum.py", "broken.py")))
    assert ": model: " in message and "ValueError: at import" in message and "broken.py:3" in message


def test_syntax_error_in_the_model_file(folder):
    (folder / "models" / "syntax.py").write_text("def build(:\n")
    message = error_of(write(folder, SCENARIO.replace("pendulum.py", "syntax.py")))
    assert ": model: " in message and "SyntaxError" in message and "line 1" in message


def test_sys_exit_in_the_model_is_bad_input_too(folder):
    (folder / "models" / "leaves.py").write_text("import sys\nsys.exit(3)\n")
    assert "SystemExit" in error_of(write(folder, SCENARIO.replace("pendulum.py", "leaves.py")))


def test_formulation_argument_is_refused(folder):
    message = error_of(write(folder, SCENARIO), formulation="2")
    assert "formulation (from --formulation '2'): not allowed with model" in message


@pytest.mark.parametrize("override, key, words", [
    ("width=3", "width", ("not settable", "length, m, gains")),
    ("position=[1,2]", "position", ("not settable",)),
    ("m=-", "parameters.m", ("must be a number", "--set")),
    ("gains=[1]", "parameters.gains", ("3 numbers", "--set")),
    ("formulation=1", "formulation", ("not allowed with model", "--set")),
    ("model=models/pendulum.py:raises", "model", ("RuntimeError", "--set")),
])
def test_bad_overrides(folder, override, key, words):
    message = error_of(write(folder, SCENARIO), overrides=[override])
    assert f": {key}" in message, message
    for word in words:
        assert word in message, message


def test_system_without_parameters_lists_none(folder):
    (folder / "models" / "bare.py").write_text(
        "from gplc_sym import System\n\ndef build():\n    return System('bare', 1)\n")
    text = 'model = "models/bare.py:build"\nduration = 1.0\nstep = 0.5\n[initial]\nq = [0]\n[parameters]\nk = 1\n'
    assert "it has none" in error_of(write(folder, text))


def test_name_length_counts_the_system_name(folder):
    """The default output is NAME_system-pendulum_BACKEND.h5: the limit depends on the System's name."""
    limit = 255 - 16 - len("_system-pendulum_") - 16 - len(".h5")
    assert load_scenario(write(folder, SCENARIO), overrides=["name=" + "x" * limit]).name == "x" * limit
    assert "too long" in error_of(write(folder, SCENARIO), overrides=["name=" + "x" * (limit + 1)])


# -- the command line ------------------------------------------------------------------------

def test_cli_bad_system_scenario_exits_2_without_output(folder, capsys):
    path = write(folder, SCENARIO.replace("q = [1.0, 0.0]", "q = [1.0]"))
    out = folder / "run.h5"
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "initial.q" in err and "swing.toml" in err and "Traceback" not in err
    assert not out.exists()


def test_cli_formulation_option_with_a_system_scenario_exits_2(folder, capsys):
    assert main(["simulate", str(write(folder, SCENARIO)), "--formulation", "1", "--out", str(folder / "r.h5")]) == 2
    assert "--formulation" in capsys.readouterr().err


def test_cli_simulates_a_system_scenario(folder, capsys, monkeypatch):
    monkeypatch.chdir(folder)
    assert main(["simulate", str(write(folder, SCENARIO))]) == 0
    out = folder / "swing_system-pendulum_python.h5"
    assert out.is_file()
    assert "System pendulum with 2 coordinates" in capsys.readouterr().out


def test_cli_plots_and_animates_a_system_run(folder):
    run = folder / "swing.h5"
    assert main(["simulate", str(write(folder, SCENARIO)), "--out", str(run)]) == 0
    assert main(["plot", str(run), "--out", str(folder / "swing.svg")]) == 0
    assert main(["plot", str(run), "--out", str(folder / "swing.gif")]) == 0
    assert (folder / "swing.gif").read_bytes()[:6] == b"GIF89a"


def test_a_system_scenario_hashes_like_an_agent_scenario(folder):
    scenario = load_scenario(write(folder, SCENARIO))
    assert hash(scenario) == hash(scenario) and {scenario: 1}[scenario] == 1
