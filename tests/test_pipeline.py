"""The run path's own rules: warnings a user must see, `gplc metrics`, the law's input checks."""

import json
from pathlib import Path

import numpy as np
import pytest

from gplc_sym import Constraint, Controller, System
from gplc_sym.cli import main
from gplc_sym.laws import RK4_STABLE, law_of, stiffness_warnings
from gplc_sym.metrics import metrics_of
from gplc_sym.results import read_run
from gplc_sym.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "paper" / "headon.toml"


def test_a_step_beyond_rk4_stability_is_warned_about(capsys, tmp_path):
    fine = load_scenario(PAPER)
    assert stiffness_warnings(fine) == []  # omega h = 0.01
    # zeta = 1.1: the fast rate is omega (zeta + sqrt(zeta^2 - 1)) = 1.558 omega
    edge = RK4_STABLE / (0.005 * 1.1 * (1 + np.sqrt(1 - 1 / 1.1 ** 2)))
    assert stiffness_warnings(load_scenario(PAPER, None, ["zeta=1.1", f"omega={edge * 0.99}"])) == []
    assert len(stiffness_warnings(load_scenario(PAPER, None, ["zeta=1.1", f"omega={edge * 1.01}"]))) == 1
    out = tmp_path / "stiff.h5"
    assert main(["simulate", str(PAPER), "--set", "omega=1e4", "--set", "duration=0.05", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "gplc: warning: omega, zeta: step * rate = 0.005 s * 1e+04 1/s = 50" in err and "step <= 0.00025 s" in err


def test_a_run_that_regularized_says_so(capsys, tmp_path):
    """Two norm-based agents at the same point: the row's Jacobian vanishes (SPEC 1)."""
    scenario = tmp_path / "same.toml"
    scenario.write_text(PAPER.read_text().replace("position = [10.0, 0.0]", "position = [-10.0, 0.0]"))
    out = tmp_path / "same.h5"
    assert main(["simulate", str(scenario), "--formulation", "1", "--set", "duration=0.05", "--out", str(out)]) == 0
    run = read_run(out)
    assert run.regularized[0] == 1 and run.regularized[-1] == 0  # at dp = 0 the row has A = 0; then they part
    assert f"regularized in {run.regularized.sum()} of {run.regularized.size} samples" in capsys.readouterr().err


def test_metrics_command_prints_the_measures_of_the_file(capsys, tmp_path):
    out = tmp_path / "run.h5"
    assert main(["simulate", str(PAPER), "--formulation", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["metrics", str(out), "--json"]) == 0
    measured = json.loads(capsys.readouterr().out)
    assert measured == json.loads(json.dumps(metrics_of(read_run(out))))
    run = read_run(out)
    distance = np.linalg.norm(run.position[:, 0] - run.position[:, 1], axis=1)
    assert measured["min_distance"] == distance.min() and measured["complete"] is True
    assert measured["with_goal"] == 0 and measured["makespan"] is None
    assert main(["metrics", str(out)]) == 0
    assert "min distance" in capsys.readouterr().out


def test_metrics_of_a_system_run_or_a_missing_file_is_bad_input(capsys, tmp_path):
    assert main(["metrics", str(tmp_path / "nowhere.h5")]) == 2
    assert "no such file" in capsys.readouterr().err
    out = tmp_path / "pendulum.h5"
    assert main(["simulate", str(ROOT / "experiments" / "systems" / "pendulum.toml"), "--set", "duration=0.1",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["metrics", str(out)]) == 2
    assert "system run" in capsys.readouterr().err


def test_a_threshold_that_moves_is_refused():
    s = System("track", 1)
    s.add(Constraint(s.q[0], "==", 2.0 * s.t, omega=4.0, zeta=1.0, name="x"))
    with pytest.raises(ValueError, match="'x': the threshold c must be a constant"):
        Controller(s)
    s = System("track", 1)  # the same behaviour, written as the contract wants it
    s.add(Constraint(s.q[0] - 2.0 * s.t, "==", 0.0, omega=4.0, zeta=1.0, name="x"))
    np.testing.assert_allclose(Controller(s)([0.0], [2.0], 0.0).qdd, [0.0])


@pytest.mark.parametrize("name", ["step", "energy", "q", "f_c"])
def test_parameter_names_of_fmu_variables_are_refused(name):
    with pytest.raises(ValueError, match=f"parameter name '{name}' is taken"):
        System("probe", 1).parameter(name, 1.0)


def test_agent_law_records_navigation_parameters_and_obstacles(tmp_path):
    scenario = tmp_path / "nav.toml"
    scenario.write_text("""
formulation = "component-centralized"
duration = 1.0
step = 0.01
[parameters]
mass = 2.0
buffer = [1.0, 0.5]
omega = 3.0
zeta = 1.0
max_speed = 2.0
[[agents]]
position = [0.0, 0.0]
velocity = [0.0, 0.0]
goal = [4.0, 1.0]
radius = 0.4
[[agents]]
position = [6.0, 0.0]
velocity = [0.0, 0.0]
leader = [[0.0, 6.0, 0.0], [2.0, 6.0, 4.0]]
[[agents]]
position = [0.0, 6.0]
velocity = [0.0, 0.0]
[[obstacles]]
kind = "rectangle"
center = [3.0, 3.0]
half_size = [0.5, 1.5]
""")
    law = law_of(load_scenario(scenario))
    assert law.controller.system.name == "component_centralized_n3_o1_l2"
    p = law.parameters
    np.testing.assert_array_equal(p["goal"], [[4.0, 1.0], [np.nan, np.nan], [np.nan, np.nan]])
    np.testing.assert_array_equal(p["has_target"], [1, 1, 0])
    np.testing.assert_array_equal(p["radius"], [0.4, 0.25, 0.25])  # default: half the smaller extent
    np.testing.assert_array_equal(p["path"][0], [[0, 4, 1], [1, 4, 1]])  # a goal, padded to two knots
    np.testing.assert_array_equal(p["path"][1], [[0, 6, 0], [2, 6, 4]])
    np.testing.assert_array_equal(p["max_speed"], [2.0, 2.0, 2.0])
    assert law.obstacles["kind"] == ["rectangle"]
    out = tmp_path / "nav.h5"
    assert main(["simulate", str(scenario), "--out", str(out)]) == 0
    run = read_run(out)
    assert list(run.obstacles["kind"]) == ["rectangle"]
    np.testing.assert_array_equal(run.obstacles["half_size"], [[0.5, 1.5]])
    np.testing.assert_array_equal(run.parameters["path"], p["path"])
    assert run.applied_force[0, 0, 0] == pytest.approx(2.0 * 2.0 * 4.0 / np.hypot(4, 1) / 0.5)  # m v_pref / T


@pytest.mark.parametrize("flag, recorded", [((), True), (("--no-constraints",), False), (("--constraints",), True)])
def test_the_constraints_group_is_recorded_as_asked(tmp_path, flag, recorded):
    out = tmp_path / "run.h5"
    assert main(["simulate", str(PAPER), "--set", "duration=0.1", "--out", str(out), *flag]) == 0
    run = read_run(out)
    assert (run.constraint_names is not None) == recorded
    assert run.time.size == 21


def test_above_4096_rows_the_constraints_group_is_off_by_default(monkeypatch, tmp_path):
    import gplc_sym.run as run_module
    monkeypatch.setattr(run_module, "CONSTRAINTS_BY_DEFAULT", 1)  # the paper case has 2 rows
    out = tmp_path / "run.h5"
    run_module.run_scenario(load_scenario(PAPER, None, ["duration=0.1"]), out)
    assert read_run(out).constraint_names is None
    run_module.run_scenario(load_scenario(PAPER, None, ["duration=0.1"]), out, force=True, constraints=True)
    assert read_run(out).constraint_names == ["x[0,1]", "y[0,1]"]
