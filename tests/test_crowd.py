"""The crowd engine (crowd.py, fmu/crowd.c) against the symbolic laws it must equal.

Truths: the symbolic engine's law of the same Structure (all pairs, N - 1 or K symbolic neighbour
slots), evaluated by CasADi on random crowded states; the symbolic engine's trajectory; and the
Python driver against the C driver inside the FMU.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from gplc_sym.crowd import CrowdController
from gplc_sym.fmu.package import fmu_files
from gplc_sym.fmu.products import agent_law, model_for
from gplc_sym.fmu.simulate import FMUError
from gplc_sym.formulations import Structure, build_controller
from gplc_sym.kkt import evaluate
from gplc_sym.results import read_run
from gplc_sym.run import run_scenario
from gplc_sym.scenario import scenario_from_dict

FORMULATIONS = ["norm-centralized", "component-centralized", "component-decentralized", "norm-decentralized"]


def random_law(structure: Structure, rng, spread: float):
    """(symbolic, crowd, p, q, qd) for random masses, buffers, leaders and one obstacle."""
    n = structure.n_agents
    symbolic = build_controller(structure)
    crowd = CrowdController(Structure(**{**structure.__dict__, "engine": "crowd"}))
    assert symbolic.system.parameter_slices() == crowd.system.parameter_slices()
    L = structure.n_knots
    path = np.concatenate([np.sort(rng.uniform(0, 5, (n, L, 1)), axis=1), rng.uniform(-6, 6, (n, L, 2))], axis=2)
    values = dict(mass=rng.uniform(5, 15, n), buffer=rng.uniform(0.4, 1.1, 2 * n), has_target=np.ones(n), path=path,
                  max_speed=np.full(n, 1.5), relax_time=np.full(n, 0.5), right_hand_range=np.full(n, 8.0),
                  clearance_margin=rng.uniform(0.5, 1.5, n), clearance_gain=2.0,
                  obstacle_center=[1.0, 0.5], obstacle_half_size=[0.7, 0.7], sensing_radius=3.0)
    p = symbolic.system.parameter_vector({k: v for k, v in values.items() if k in symbolic.system.parameter_names})
    return symbolic, crowd, p, lambda: (rng.uniform(-spread, spread, 2 * n), rng.normal(size=2 * n))


def assert_same_step(a, b, tol=1e-9, force_tol=None):
    """Counts exactly, accelerations and forces to tol relative. The `regularized` flag is not
    compared here: it thresholds the last multiplier increment, a rounding-level quantity for
    nearly dependent rows, and the symbolic kernel's masked slots round differently (random
    crowds hit the threshold; the accelerations then still agree to 1e-14)."""
    assert a.active_count == b.active_count
    assert a.dropped == b.dropped
    scale = lambda x: max(1.0, float(np.abs(x).max()))
    np.testing.assert_allclose(b.f, a.f, rtol=0, atol=tol * scale(a.f))
    np.testing.assert_allclose(b.qdd, a.qdd, rtol=0, atol=tol * scale(a.qdd))
    np.testing.assert_allclose(b.f_c, a.f_c, rtol=0, atol=(force_tol or tol) * scale(a.f_c))


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("rule", ["none", "right-hand", "right-hand-clear"])
def test_crowd_step_equals_symbolic_law(formulation, rule):
    """Every pair (centralized) or every other agent as a neighbour (K >= N - 1): the same step.

    A centralized crowd regularizes each group with its own row scale (kkt.py's eps), the
    all-pairs law with the whole system's: the accelerations agree to 1e-9, the forces keep the
    multipliers' regularization bias, 4 (eps / sigma)^3 (groups.py), measured up to 1e-7. Where
    a centralized step regularized (rows that conflict), that bias is the step's own size and
    the two laws differ by it (5e-5 measured); both are checked against the Udwadia-Kalaba
    truth in test_groups.py and test_kkt."""
    rng = np.random.default_rng(7)
    structure = Structure(formulation, 7, 1, 2, None, False, rule)
    symbolic, crowd, p, state = random_law(structure, rng, 2.5)
    active = 0
    for _ in range(15):
        q, qd = state()
        a, b = evaluate(symbolic, q, qd, 1.3, p), crowd.evaluate(q, qd, 1.3, p)
        if structure.decentralized or not a.regularized:  # see the docstring
            assert_same_step(a, b, force_tol=None if structure.decentralized else 1e-6)
        active += a.active_count
    assert active > 30, "the random crowds must activate rows"


@pytest.mark.parametrize("formulation", ["component-decentralized", "norm-decentralized"])
def test_crowd_neighbour_limit_equals_symbolic_choice(formulation):
    """K = 2 within a sensing radius: the same neighbours, the same dropped count."""
    rng = np.random.default_rng(3)
    structure = Structure(formulation, 7, 0, 1, 2, True, "none")
    symbolic, crowd, p, state = random_law(structure, rng, 2.0)
    dropped = 0
    for _ in range(15):
        q, qd = state()
        a, b = evaluate(symbolic, q, qd, 0.0, p), crowd.evaluate(q, qd, 0.0, p)
        assert_same_step(a, b)
        dropped += a.dropped
    assert dropped > 0, "the limit must leave overlapping neighbours out"


def swap(n: int, formulation: str, radius: float, duration: float, engine: str = "crowd",
         rule: str = "none", **parameters) -> dict:
    """An antipodal circle swap as a scenario dict (buffers 0.9 m, max_speed 1.5 m/s)."""
    agents = []
    for i in range(n):
        x, y = radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n)
        agents.append({"position": [x, y], "velocity": [0.0, 0.0], "goal": [-x, -y]})
    return {"name": f"swap{n}", "formulation": formulation, "duration": duration, "step": 0.05,
            "output_interval": 0.25, "agents": agents,
            "parameters": {"mass": 10.0, "buffer": 0.9, "omega": 4.0, "zeta": 1.0, "max_speed": 1.5,
                           "relax_time": 0.5, "deadlock_resolution": rule, "engine": engine, **parameters}}


def run(tmp_path: Path, data: dict, backend: str, name: str):
    scenario = scenario_from_dict(data, "test")
    return read_run(run_scenario(scenario, tmp_path / f"{name}.h5", backend, force=True))


@pytest.mark.parametrize("formulation", ["component-centralized", "norm-decentralized"])
def test_crowd_trajectory_equals_symbolic(tmp_path, formulation):
    """Eight robots packed on a ring (every neighbour overlapping) for 4 s: the same run."""
    data = swap(8, formulation, 2.2, 4.0, max_neighbours=7)
    crowd = run(tmp_path, data, "python", "crowd")
    data["parameters"]["engine"] = "symbolic"
    symbolic = run(tmp_path, data, "python", "symbolic")
    assert crowd.active_count.max() >= 8
    np.testing.assert_array_equal(crowd.active_count, symbolic.active_count)
    np.testing.assert_allclose(crowd.position, symbolic.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(crowd.control_force, symbolic.control_force, rtol=0, atol=1e-7)


@pytest.mark.parametrize("formulation, n, rule", [("norm-decentralized", 64, "none"),
                                                  ("component-decentralized", 64, "right-hand"),
                                                  ("norm-decentralized", 64, "right-hand-clear"),
                                                  ("norm-centralized", 32, "right-hand")])
def test_python_equals_fmu_cs_in_a_crowd(tmp_path, formulation, n, rule):
    """Robots packed on a ring, every neighbour overlapping at the start: the Python driver and
    the FMU's C driver give the same run (to the last bit, 1e-9 asserted)."""
    data = swap(n, formulation, n * 1.4 / (2 * math.pi), 6.0, rule=rule)
    python = run(tmp_path, data, "python", "python")
    fmu = run(tmp_path, data, "fmu-cs", "fmu")
    assert python.active_count.max() >= n
    for name in ("position", "velocity", "control_force", "applied_force", "energy"):
        np.testing.assert_allclose(getattr(fmu, name), getattr(python, name), rtol=0, atol=1e-9, err_msg=name)
    for name in ("active_count", "regularized", "dropped_count"):
        np.testing.assert_array_equal(getattr(fmu, name), getattr(python, name), err_msg=name)


@pytest.mark.parametrize("rule", ["right-hand", "right-hand-clear"])
def test_python_equals_fmu_cs_in_a_pile_beyond_the_near_lists(tmp_path, rule):
    """300 robots on a 0.4 m lattice: the C driver's near lists (crowd.c: 64 N + 64 entries of
    radius 1.8 + 2 x 0.225 m for the neighbour search, 256 N + 64 of radius 11.7 + 2 x 0.73 m for
    the right-hand rule and the clearance pushes) do not fit, so it searches without them while
    the pile is that dense; the run is still the Python driver's."""
    side, spacing, n = 18, 0.4, 300
    start = np.array([[spacing * (i % side), spacing * (i // side)] for i in range(n)])
    d = np.hypot(*(start[:, None] - start[None]).transpose(2, 0, 1))
    assert (d <= 2.25).sum() - n > 64 * n + 64 and (d <= 13.16).sum() - n > 256 * n + 64
    agents = [{"position": list(p), "velocity": [0.0, 0.0], "goal": [20.0 - p[0], p[1]]} for p in start.tolist()]
    data = {**swap(n, "norm-decentralized", 1.0, 0.75, rule=rule), "agents": agents}
    python = run(tmp_path, data, "python", "python")
    fmu = run(tmp_path, data, "fmu-cs", "fmu")
    assert python.active_count.max() >= n * 8  # K = 8 rows per robot
    for name in ("position", "velocity", "control_force"):
        np.testing.assert_allclose(getattr(fmu, name), getattr(python, name), rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_array_equal(fmu.active_count, python.active_count)
    np.testing.assert_array_equal(fmu.dropped_count, python.dropped_count)


@pytest.mark.parametrize("formulation", ["norm-centralized", "norm-decentralized"])
def test_a_robot_far_from_the_crowd_changes_nothing(tmp_path, formulation):
    """One robot 1e11 m away from a packed ring (2^33 of the right-hand grid's cells): the C
    driver's hashed grids (right-hand rule, centralized pairs, near lists) and neighbour search
    keep the crowd's cells (up to a span of 2^40 cells) instead of lumping the crowd into one.
    Three more 1e15 m away (beyond 2^40 cells of every grid), two of them overlapping each other:
    the grids keep them out of their cells as outliers, checked one by one. The run is still the
    Python driver's (k-d trees, numpy search) to the last bit."""
    data = swap(24, formulation, 24 * 1.4 / (2 * math.pi), 3.0, rule="right-hand")
    for position in ([1e11, -3e10], [1e15, 0.0], [1e15 + 1.0, 0.5], [-3e14, 2e15]):
        data["agents"].append({"position": position, "velocity": [0.0, 0.0]})
    python = run(tmp_path, data, "python", "python")
    fmu = run(tmp_path, data, "fmu-cs", "fmu")
    assert python.active_count.max() >= 24
    assert np.abs(python.control_force[:, -3:-1]).max() > 0  # the far pair's rows act
    for name in ("position", "velocity", "control_force", "applied_force"):
        np.testing.assert_array_equal(getattr(fmu, name), getattr(python, name), err_msg=name)
    np.testing.assert_array_equal(fmu.active_count, python.active_count)


def test_a_jam_beyond_the_c_capacity_is_named(tmp_path):
    """600 robots on a 1 m grid, every one overlapping its 8 neighbours: one group of 2 255 active
    rows, more than the C driver's 2048 for one joint KKT step. The FMU's error says so (and that
    the python backend has no such limit) instead of a bare "the generated model failed"."""
    agents = [{"position": [float(i % 24), float(i // 24)], "velocity": [0.0, 0.0]} for i in range(600)]
    data = {"name": "jam", "formulation": "norm-centralized", "duration": 0.1, "step": 0.05,
            "output_interval": 0.05, "agents": agents,
            "parameters": {"mass": 10.0, "buffer": 0.9, "omega": 4.0, "zeta": 1.0, "engine": "crowd"}}
    with pytest.raises(FMUError, match="more than 2048 active rows.*python backend has no such limit"):
        run(tmp_path, data, "fmu-cs", "jam")
    assert not (tmp_path / "jam.h5").exists()


def test_crowd_record_has_counts_and_no_rows(tmp_path):
    result = run(tmp_path, swap(20, "norm-decentralized", 3.0, 1.0, engine="auto"), "python", "auto")
    assert result.parameters["engine"] == "crowd"
    assert result.constraint_names in (None, [])
    assert result.active_count.max() > 0


def test_generated_code_does_not_depend_on_n():
    """The FMU's C is the same for 16 and 10 000 agents but for the sizes in crowd_config.h, and
    its config.h (names, defaults as runs, model.h) but for numbers: the binary's size and build
    time do not follow N."""
    texts, configs = {}, {}
    for n in (16, 10000):
        info, functions = model_for(agent_law(Structure("norm-decentralized", n, 0, 1, 8, False, "right-hand",
                                                        engine="crowd")), "cs")
        files = fmu_files(info, functions)
        texts[n] = files[f"sources/{info.identifier}.c"].replace(info.identifier, "ID").split("\n", 3)[3]
        assert "CROWD_N" in files["sources/crowd_config.h"]
        config = files["sources/config.h"].replace(info.identifier, "ID")
        configs[n] = re.sub(r"[0-9]+", "#", re.sub(r"MODEL_GUID .*", "", config))
    assert texts[16] == texts[10000]
    assert configs[16] == configs[10000]


def test_fmu_me_and_cosim_follow_the_crowd_law(tmp_path):
    """Model exchange (unlatched, CVODE) follows the RK4 run closely; controller + plant, whose
    controller holds its force over a communication step (the output interval), deviates O(h)."""
    data = swap(24, "norm-decentralized", 24 * 1.6 / (2 * math.pi), 3.0)
    python = run(tmp_path, data, "python", "python")
    me = run(tmp_path, data, "fmu-me", "me")
    assert np.abs(me.position - python.position).max() < 1e-3
    deviation = []
    for interval in (0.1, 0.05):
        data["output_interval"] = interval
        reference = run(tmp_path, data, "python", f"python{interval}")
        cosim = run(tmp_path, data, "fmu-cosim", f"cosim{interval}")
        deviation.append(np.abs(cosim.position - reference.position).max())
    print("co-simulation deviation at h = 0.1, 0.05 s:", deviation)
    assert deviation[1] < 0.65 * deviation[0] and deviation[1] < 0.1
