"""The GPLC FMUs end to end: fmu-cs against the Python reference, fmu-me against the analytic
minimum distance, controller + plant co-simulation, validation, a Python-free run, bad input
at the FMU boundary and the reuse of one extracted FMU across runs.

Every FMU is built into the session's fresh cache (conftest.py, XDG_CACHE_HOME), so no result depends
on what a user's ~/.cache happens to hold, in particular not on an FMU built from older
sources. Runs are memoized per module: several tests read the same run.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from gplc_sym import cosim
from gplc_sym.analysis import select
from gplc_sym.cli import main
from gplc_sym.fmu import build_runner, products
from gplc_sym.fmu import simulate as fmu_simulate
from gplc_sym.formulations import build_controller
from gplc_sym.fmu.variables import AGENTS
from gplc_sym.laws import law_of
from gplc_sym.results import Run, read_run
from gplc_sym.run import samples_for
from gplc_sym.formulations import NORM_BASED
from gplc_sym.scenario import load_scenario, scenario_from_dict
from gplc_sym.record import Samples
from gplc_sym.simulate import SimulationError

from conftest import FORMULATIONS, PAPER

FMI_ERROR = 3
SAME = 1e-9          # fmu-cs against python: the same CasADi arithmetic, only summation order differs
RUNNER_SAME = 1e-12  # the C runner against fmpy: the same binary
SERIES = ("position", "velocity", "energy", "control_force", "active_count")
PAPER_FORMULATION = load_scenario(PAPER).formulation
ASYMMETRIC = """\
# Three robots of different masses and buffers meet off-centre; nothing here is symmetric.
name = "asymmetric"
formulation = "{formulation}"
duration = 3.0
step = 0.005

[parameters]
omega = 4.0
zeta = 0.7

[[agents]]
position = [-9.0, 0.4]
velocity = [8.0, 0.0]
mass = 8.0
buffer = {buffers[0]}

[[agents]]
position = [9.5, -0.6]
velocity = [-7.0, 0.3]
mass = 14.0
buffer = {buffers[1]}

[[agents]]
position = [0.8, -10.0]
velocity = [0.0, 6.5]
mass = 11.0
buffer = {buffers[2]}
"""
CIRCLES = ("2.5", "3.0", "2.0")
RECTANGLES = ("[2.5, 1.5]", "[2.0, 3.0]", "[1.8, 2.2]")


@pytest.fixture(scope="module")
def gplc(tmp_path_factory):
    """`gplc simulate SCENARIO --backend B ARGS...` through the CLI, read back; memoized."""
    out = tmp_path_factory.mktemp("runs")
    runs: dict[tuple, Run] = {}

    def simulate(scenario: Path, backend: str, *args: str) -> Run:
        key = (str(scenario), backend, args)
        if key not in runs:
            path = out / f"run{len(runs)}.h5"
            code = main(["simulate", str(scenario), "--backend", backend, "--out", str(path), *args])
            assert code == 0, f"gplc simulate {scenario} --backend {backend} {args} exited {code}"
            runs[key] = read_run(path)
        return runs[key]
    return simulate


@pytest.fixture(scope="module")
def asymmetric(tmp_path_factory) -> dict[str, Path]:
    """The asymmetric three-robot scenario per formulation: circles (norm) or rectangles."""
    out = tmp_path_factory.mktemp("scenarios")
    paths = {}
    for formulation in FORMULATIONS:
        buffers = CIRCLES if formulation in NORM_BASED else RECTANGLES
        paths[formulation] = out / f"asymmetric_{formulation}.toml"
        paths[formulation].write_text(ASYMMETRIC.format(formulation=formulation, buffers=buffers))
    return paths


def assert_same_run(actual: Run, expected: Run, atol: float) -> None:
    np.testing.assert_allclose(actual.time, expected.time, rtol=0, atol=1e-12)
    for name in SERIES:
        np.testing.assert_allclose(getattr(actual, name), getattr(expected, name), rtol=0, atol=atol, err_msg=name)
    assert actual.constraint_names == expected.constraint_names
    np.testing.assert_array_equal(actual.constraint_active, expected.constraint_active)


def centroid_distance(positions: np.ndarray) -> np.ndarray:
    """|p_0 - p_1| per sample."""
    return np.linalg.norm(positions[:, 0] - positions[:, 1], axis=-1)


def _samples(blocks) -> Samples:
    return Samples.concatenate(list(blocks))


# ---------------------------------------------------------------- fmu-cs, fmu-me against truth

@pytest.mark.parametrize("zeta", ["0.5", "1.1"])
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_fmu_cs_equals_python_on_the_paper_case(gplc, formulation, zeta):
    args = ("--formulation", formulation, "--set", f"zeta={zeta}")
    fmu, python = gplc(PAPER, "fmu-cs", *args), gplc(PAPER, "python", *args)
    assert (fmu.attrs["backend"], python.attrs["backend"]) == ("fmu-cs", "python")
    assert python.active_count.max() >= 1 and python.energy[-1] < -500  # the law acted and dissipated
    assert_same_run(fmu, python, SAME)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_fmu_cs_equals_python_with_three_unequal_agents(gplc, asymmetric, formulation):
    fmu, python = gplc(asymmetric[formulation], "fmu-cs"), gplc(asymmetric[formulation], "python")
    assert np.unique(python.parameters["mass"]).size == 3
    buffer = python.parameters["buffer"]
    assert np.all(buffer[:, 0] == buffer[:, 1]) == (formulation in NORM_BASED)  # circles, else rectangles
    assert python.active_count.max() >= 2  # several rows act at once
    assert_same_run(fmu, python, SAME)


def test_fmu_me_reaches_the_analytic_minimum_distance(gplc):
    """At omega_min the analytic minimum centroid distance is the buffer r = 6 m (eq. 24-26).

    The fixed-step RK4 misses it by several mm (its step straddles the activation instant);
    the variable-step, event-locating ME run must come closer.
    """
    selection = select("norm-centralized", 0.5)
    args = ("--formulation", "norm-centralized", "--set", f"omega={selection.omega_min!r}")
    me, python = gplc(PAPER, "fmu-me", *args), gplc(PAPER, "python", *args)
    me_error = abs(centroid_distance(me.position).min() - selection.min_distance)
    python_error = abs(centroid_distance(python.position).min() - selection.min_distance)
    assert selection.min_distance == 6.0
    assert me_error < 2e-3
    assert me_error < python_error


# ---------------------------------------------------------------- co-simulation

def closed_loop(scenario) -> Samples:
    return _samples(samples_for(scenario, "fmu-cs")[1])


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_cosimulation_stays_within_its_bound(formulation):
    scenario = load_scenario(PAPER, formulation)
    co, closed = cosim.cosimulate(scenario, 0.005), closed_loop(scenario)
    np.testing.assert_allclose(co.time, closed.time, rtol=0, atol=1e-12)
    assert co.active_count.max() >= 1
    deviation = np.linalg.norm((co.q - closed.q).reshape(len(co), -1, 2), axis=-1).max()
    assert deviation < cosim.COSIM_BOUND_M


@pytest.mark.parametrize("formulation", ["norm-centralized", "component-decentralized"])
def test_cosimulation_is_the_law_of_the_measured_state_held_over_each_step(formulation):
    """Independent truth for the master loop: at every communication point the force is the
    CasADi law of the plant's state, and the plant moves exactly as a double integrator under
    that force held constant for h."""
    h = 0.005
    scenario = load_scenario(PAPER, formulation)
    co = cosim.cosimulate(scenario, h)
    controller = build_controller(formulation, 2)
    p = law_of(scenario).p
    q, v = co.q, co.qd
    for k in range(len(co.time)):
        law = controller(q[k], v[k], co.time[k], p)
        np.testing.assert_allclose(co.control_force[k], law.f_c, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(co.multiplier[k], law.lam, rtol=1e-12, atol=1e-9)
        assert co.active_count[k] == law.active.sum()
    mass = np.repeat([a.mass for a in scenario.agents], 2)
    f = co.control_force[:-1]
    a = f / mass
    np.testing.assert_allclose(q[1:], q[:-1] + h * v[:-1] + h * h / 2 * a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v[1:], v[:-1] + h * a, rtol=0, atol=1e-9)
    work = h * (f * v[:-1]).sum(1) + h * h / 2 * (f * a).sum(1)
    np.testing.assert_allclose(co.energy[1:], co.energy[:-1] + work, rtol=0, atol=1e-9)


def test_cosimulation_refuses_a_step_that_does_not_divide_the_duration():
    with pytest.raises(ValueError, match="whole multiple"):
        cosim.cosimulate(load_scenario(PAPER), 0.003)


def test_cosimulation_reports_a_failing_fmu_and_recovers():
    scenario = load_scenario(PAPER, "norm-centralized")
    before = cosim.cosimulate(scenario)
    far = dataclasses.replace(scenario.agents[0], position=(-1e200, 0.0))  # finite, but |dp|^2 overflows
    with pytest.raises(SimulationError, match=r"norm_centralized_n2_controller.*failed at t = 0"):
        cosim.cosimulate(dataclasses.replace(scenario, agents=(far, *scenario.agents[1:])))
    np.testing.assert_array_equal(cosim.cosimulate(scenario).q, before.q)


# ---------------------------------------------------------------- the FMU files

def paper_fmu(kind: str) -> Path:
    return products.cached_fmu(products.agent_law(PAPER_FORMULATION, 2), kind)


@pytest.mark.parametrize("kind", ["cs", "me", "controller", "plant"])
def test_paper_case_fmus_pass_fmpy_validation_and_fmutool(kind):
    path = paper_fmu(kind)
    assert validate_fmu(str(path)) == []
    result = subprocess.run([sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool",
                             "-input", str(path), "-check"], capture_output=True, text=True, timeout=120)
    log = result.stdout + result.stderr
    assert result.returncode == 0 and "ERROR" not in log, log


# ---------------------------------------------------------------- without Python

@pytest.fixture(scope="module")
def runner_case(tmp_path_factory, gplc):
    """The paper-case CS binary unzipped, its GUID, value references, and fmpy's run of it."""
    scenario = load_scenario(PAPER)
    law = law_of(scenario)
    path = products.cached_fmu(law, "cs")
    out = tmp_path_factory.mktemp("runner")
    with zipfile.ZipFile(path) as archive:
        archive.extractall(out / "fmu")
    description = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    library = out / "fmu" / "binaries" / "linux64" / f"{description.coSimulation.modelIdentifier}.so"
    outputs = cosim.measurement_names(law) + ["energy"]
    settings = [f"{vr[name]}={value!r}" for name, value in fmu_simulate.start_values(law, "cs", scenario.step).items()]
    command = [str(build_runner(out)), str(library), description.guid, str(scenario.n_steps), repr(scenario.step),
               ",".join(str(vr[name]) for name in outputs), *settings]
    return command, gplc(PAPER, "fmu-cs")


def runner_table(stdout: str) -> np.ndarray:
    return np.loadtxt(stdout.splitlines()[1:], delimiter=",", ndmin=2)


def fmpy_table(run: Run, rows: int) -> np.ndarray:
    k = run.time.size
    return np.column_stack([run.time, run.position.reshape(k, -1), run.velocity.reshape(k, -1), run.energy])[:rows]


def test_c_runner_matches_fmpy(runner_case):
    command, run = runner_case
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    table = runner_table(result.stdout)
    assert table.shape == (run.time.size, 10)
    np.testing.assert_allclose(table, fmpy_table(run, run.time.size), rtol=0, atol=RUNNER_SAME)


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_c_runner_under_valgrind(runner_case):
    """120 steps: past the onset at t = 0.4 s, so the KKT solve with active rows runs too."""
    command, run = runner_case
    steps = 120
    command = [*command[:3], str(steps), *command[4:]]
    result = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=3", "--quiet", *command],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert run.active_count[:steps + 1].max() >= 1
    np.testing.assert_allclose(runner_table(result.stdout), fmpy_table(run, steps + 1), rtol=0, atol=RUNNER_SAME)


# ---------------------------------------------------------------- bad input at the FMU boundary

def _instance(path: Path, tmp: Path) -> tuple[FMU2Slave, dict[str, int]]:
    """An instance of our own (not the backends' shared one)."""
    directory = fmpy.extract(str(path), unzipdir=str(tmp))
    description = fmpy.read_model_description(directory)
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=directory,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="bad-input")
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in description.modelVariables}


@pytest.fixture(scope="module")
def closed_cs(tmp_path_factory):
    fmu, vr = _instance(products.cached_fmu(products.agent_law("norm-centralized", 2), "cs"), tmp_path_factory.mktemp("cs"))
    yield fmu, vr
    fmu.freeInstance()


@pytest.fixture(scope="module")
def controller_fmu(tmp_path_factory):
    fmu, vr = _instance(products.cached_fmu(products.agent_law("norm-centralized", 2), "controller"), tmp_path_factory.mktemp("ctl"))
    yield fmu, vr
    fmu.freeInstance()


def _fails(call, capsys, *messages: str) -> None:
    """`call` raises with fmi2Error and the FMU logs every one of `messages`."""
    capsys.readouterr()
    fmu_simulate.fmu_messages()
    with pytest.raises(FMICallException) as failure:
        call()
    assert failure.value.status == FMI_ERROR
    # fmpy routes every instance's messages to the last logger registered in the process:
    # its printing default, or the backends' collecting one (gplc_sym.fmu.simulate).
    logged = capsys.readouterr().out + fmu_simulate.fmu_messages()
    assert all(m in logged for m in messages), logged


def _initialize(fmu, vr: dict[str, int], values: dict[str, float]) -> None:
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr[n] for n in values], list(values.values()))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


BAD_VALUES = [("agent[0].x0", math.nan, "is not finite"), ("agent[1].vy0", math.inf, "is not finite"),
              ("omega", -math.inf, "is not finite"), ("agent[0].x", math.nan, "calculated by the FMU"),
              ("agent[0].mass", 0.0, "must be > 0"), ("agent[1].mass", -10.0, "must be > 0"),
              ("omega", 0.0, "must be > 0"), ("zeta", -0.5, "must be > 0"), ("step", 0.0, "must be > 0"),
              ("agent[0].buffer_x", 0.0, "must be > 0"), ("agent[1].buffer_y", -6.0, "must be > 0")]


@pytest.mark.parametrize("name, value, message", BAD_VALUES)
def test_closed_loop_fmu_refuses_bad_values(closed_cs, capsys, name, value, message):
    fmu, vr = closed_cs
    fmu.reset()
    _fails(lambda: fmu.setReal([vr[name]], [value]), capsys, f"{name} (vr {vr[name]})", message)
    _fails(lambda: fmu.getReal([vr["agent[0].x"]]), capsys, "called in state error")


@pytest.mark.parametrize("kind", ["cs", "controller", "plant", "me"])
def test_written_description_reads_back_as_fmpy_reads_it(tmp_path, kind):
    """The backends skip fmpy's parser for what they built (description.read_written): the GUID,
    the model identifier and every value reference must be fmpy's, names with XML escapes too."""
    from gplc_sym.fmu.contract import Variable
    from gplc_sym.fmu.description import model_description, read_written
    law = products.agent_law("component-decentralized", 3)
    with zipfile.ZipFile(products.cached_fmu(law, kind)) as archive:
        archive.extractall(tmp_path)
    text = (tmp_path / "modelDescription.xml").read_text(encoding="utf-8")
    md = fmpy.read_model_description(str(tmp_path))
    written = read_written(text)
    interface = md.modelExchange or md.coSimulation
    assert (written.guid, written.identifier) == (md.guid, interface.modelIdentifier)
    assert written.value_reference == {v.name: v.valueReference for v in md.modelVariables}
    info, _ = products.model_for(law, kind)
    odd = dataclasses.replace(info, identifier="odd", description='"a" & <b>',
                              parameters=(Variable('k"&<>', "x & y", None, 10.0), *info.parameters[1:]))
    again = read_written(model_description(odd, "{g&}"))
    assert again.guid == "{g&}" and again.identifier == "odd"
    assert list(again.value_reference)[0] == 'k"&<>' and len(again.value_reference) == len(md.modelVariables)


def test_every_variable_keeps_its_name_and_default_in_the_c_tables(tmp_path, capsys):
    """config.h spells names, defaults and the positive parameters as runs (model.h), so that its
    size does not follow N: the C must still name every value reference as modelDescription.xml
    does, start every parameter at its description's start value and refuse exactly the
    positive ones (ModelInfo.positive) at 0. A
    crowd of 12 with three-knot leaders (names with two numbers, strides of 3) and obstacles."""
    agents = [{"position": [3.0 * i, 0.0], "velocity": [0.0, 0.0], "mass": 10.0 + i % 3,
               "leader": [[0.0, 3.0 * i, 0.0], [1.0, 3.0 * i, 2.0], [2.5, 3.0 * i, 1.0 + i]]} for i in range(12)]
    data = {"name": "names", "formulation": "norm-decentralized", "duration": 1.0, "step": 0.05,
            "agents": agents, "obstacles": [{"kind": "circle", "center": [5.0, 9.0], "radius": 1.0},
                                            {"kind": "circle", "center": [-5.0, 9.0], "radius": 2.0}],
            "parameters": {"buffer": 0.9, "omega": 4.0, "zeta": 1.0, "engine": "crowd",
                           "deadlock_resolution": "right-hand"}}
    law = law_of(scenario_from_dict(data, "test"))
    fmu, vr = _instance(products.cached_fmu(law, "cs"), tmp_path)
    description = fmpy.read_model_description(str(tmp_path))
    variables = {v.name: v for v in description.modelVariables}
    assert len(variables) > 400 and "agent[11].path[2].y" in variables and "obstacle[1].half_x" in variables
    parameters = [n for n, v in variables.items() if v.causality == "parameter"]
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    assert fmu.getReal([vr[n] for n in parameters]) == [float(variables[n].start) for n in parameters]
    states = [f"agent[{a}].{c}" for a in range(12) for c in ("x", "y", "vx", "vy")]
    assert fmu.getReal([vr[n] for n in states]) == [float(variables[f"{n}0"].start) for n in states]
    for name, v in variables.items():
        fmu.reset()
        _fails(lambda: fmu.setReal([v.valueReference], [math.nan]), capsys, f" {name} (vr {v.valueReference}) ")
    info, _ = products.model_for(law, "cs")
    positive = {info.parameters[i].name for i in info.positive} | {"step"}
    assert {"agent[11].mass", "agent[0].buffer_y", "obstacle[1].half_x", "omega"} <= positive
    for name in parameters:
        fmu.reset()
        if name in positive:
            _fails(lambda: fmu.setReal([vr[name]], [0.0]), capsys, f"parameter {name} (vr {vr[name]}) = 0 must be > 0")
        else:
            fmu.setReal([vr[name]], [0.0])
    fmu.freeInstance()


def test_closed_loop_fmu_reports_an_overflowing_state_and_recovers(closed_cs, capsys):
    fmu, vr = closed_cs
    scenario = load_scenario(PAPER, "norm-centralized")
    fmu.reset()
    fmu.setReal([vr["agent[0].x0"]], [1e200])  # finite, but |dp|^2 overflows
    fmu.enterInitializationMode()
    _fails(fmu.exitInitializationMode, capsys, "non-finite result at t=0")
    law = law_of(scenario)
    _initialize(fmu, vr, fmu_simulate.start_values(law, "cs", scenario.step))  # reset() brings it back
    fmu.doStep(0.0, 1.0)
    names = cosim.measurement_names(law) + ["energy"]
    reference = closed_loop(scenario)
    k = round(1.0 / scenario.output_interval)
    expected = [*reference.q[k], *reference.qd[k], reference.energy[k]]
    np.testing.assert_allclose(fmu.getReal([vr[n] for n in names]), expected, rtol=0, atol=1e-12)


def test_controller_fmu_never_reports_a_non_finite_output(controller_fmu, capsys):
    fmu, vr = controller_fmu
    scenario = load_scenario(PAPER, "norm-centralized")
    law_values = fmu_simulate.start_values(law_of(scenario), "controller")
    inputs = [vr[n] for n in cosim.measurement_names(law_of(scenario))]
    outputs = [vr[n] for n in [v.name for v in AGENTS.control_forces(range(4))] + ["active_count"]]
    _initialize(fmu, vr, law_values)
    _fails(lambda: fmu.setReal(inputs[:1], [math.nan]), capsys, "agent[0].x", "is not finite")
    _initialize(fmu, vr, law_values)
    fmu.setReal(inputs, [1e200, 0.0, -1e200, 0.0, 10.0, 0.0, -10.0, 0.0])
    _fails(lambda: fmu.getReal(outputs), capsys, "non-finite result")
    _fails(lambda: fmu.getReal(outputs), capsys, "called in state error")
    _initialize(fmu, vr, law_values)
    state = np.array([-5.0, 0.0, 5.0, 0.0, 10.0, 0.0, -10.0, 0.0])
    fmu.setReal(inputs, list(state))
    controller = build_controller("norm-centralized", 2)
    law = controller(state[:4], state[4:], 0.0, law_of(scenario).p)
    np.testing.assert_allclose(fmu.getReal(outputs), [*law.f_c, law.active.sum()], rtol=1e-12, atol=1e-9)
    assert law.active.sum() == 1


# ---------------------------------------------------------------- one extraction, many runs

def test_repeated_runs_reuse_one_extracted_fmu():
    base = load_scenario(PAPER, "norm-centralized")
    other = load_scenario(PAPER, "norm-centralized", ["omega=3.0", "mass=12.0", "zeta=0.8"])
    run = lambda scenario: _samples(samples_for(scenario, "fmu-cs")[1])
    first = run(base)
    loaded = dict(fmu_simulate._LOADED)
    second, third = run(other), run(base)
    assert fmu_simulate._LOADED.keys() == loaded.keys()
    assert all(fmu_simulate._LOADED[path] is entry for path, entry in loaded.items())
    assert len({entry.unzipdir for entry in loaded.values()}) == len(loaded)
    assert products.cached_fmu(law_of(base), "cs") in loaded
    np.testing.assert_array_equal(third.q, first.q)  # reset() leaves nothing behind
    reference = _samples(samples_for(other, "python")[1])
    np.testing.assert_allclose(second.q, reference.q, rtol=0, atol=SAME)
    np.testing.assert_allclose(second.energy, reference.energy, rtol=0, atol=SAME)
    assert np.abs(second.q - first.q).max() > 0.1


ONE_AGENT = """
name = "alone"
formulation = "norm-centralized"
duration = 1.0
step = 0.01
[parameters]
mass = 2.0
buffer = 1.0
omega = 2.0
zeta = 0.5
[[agents]]
position = [0.5, -1.0]
velocity = [1.0, 2.0]
"""


@pytest.mark.parametrize("backend", ["fmu-cs", "fmu-me"])
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_a_lone_agent_flies_free_in_every_fmu(tmp_path, formulation, backend):
    """No pair, no row (and no relation to latch): straight-line motion, zero force and energy."""
    scenario = tmp_path / "alone.toml"
    scenario.write_text(ONE_AGENT)
    out = tmp_path / "alone.h5"
    assert main(["simulate", str(scenario), "--formulation", formulation, "--backend", backend, "--out", str(out)]) == 0
    run = read_run(out)
    expected = np.array([0.5, -1.0]) + np.outer(run.time, [1.0, 2.0])
    np.testing.assert_allclose(run.position[:, 0], expected, rtol=0, atol=1e-9)
    assert np.all(run.control_force == 0) and np.all(run.energy == 0) and np.all(run.active_count == 0)
