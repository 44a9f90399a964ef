"""The paper case's FMUs as importers see them: the solver-restart flag of Model Exchange at
the law's switches, the states as outputs, the DefaultExperiment of every kind.

The paper case (experiments/paper/headon.toml): two robots 20 m apart close at 20 m/s; with a
buffer of 6 m the norm-based row g = d^2 - |dp|^2 activates when |dp| = 12 m, at t = 0.4 s,
and releases the pair again near t = 2.21 s (zeta = 0.5).
"""

from __future__ import annotations

import ctypes
import shutil

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model
from fmpy.validation import validate_fmu

from gplc_sym.fmu import products
from gplc_sym.fmu.contract import variable_names
from gplc_sym.run import run_scenario
from gplc_sym.results import read_run
from gplc_sym.scenario import load_scenario

from conftest import PAPER

FORMULATION = "norm-centralized"
SETTLED = (False, False, False, False, False, 0.0)
# (newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
#  valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime) when m moved
SWITCHED = (True, False, False, True, False, 0.0)
ONSET = 0.4  # s, |dp| = 20 - 20 t reaches 2 r = 12 m
ME_SAME = 0.01  # m, CVode against the fixed-step RK4 reference (measured 3.2e-3 m: RK4 straddles the onset)


def paper_law(formulation: str = FORMULATION):
    return products.agent_law(formulation, 2)


def paper_fmu(kind: str, formulation: str = FORMULATION):
    return products.cached_fmu(paper_law(formulation), kind)


def paper_start_values(scenario) -> dict[str, float]:
    """The scenario as FMU parameters, by the variable names of the closed-loop models."""
    values = {"omega": scenario.omega, "zeta": scenario.zeta}
    for i, a in enumerate(scenario.agents):
        values[f"agent[{i}].mass"] = a.mass
        values[f"agent[{i}].buffer_x"], values[f"agent[{i}].buffer_y"] = a.buffer
        values[f"agent[{i}].x0"], values[f"agent[{i}].y0"] = a.position
        values[f"agent[{i}].vx0"], values[f"agent[{i}].vy0"] = a.velocity
    return values


class FMU2Recorder(FMU2Model):
    """fmpy's FMU2Model keeping every fmi2NewDiscreteStates result with the time it was at.
    (fmpy binds the C functions by the class name's prefix, hence FMU2...)"""

    def instantiate(self, *args, **kwargs):
        self.now, self.updates = 0.0, []
        return super().instantiate(*args, **kwargs)

    def setTime(self, time):
        self.now = time
        return super().setTime(time)

    def newDiscreteStates(self):
        result = super().newDiscreteStates()
        self.updates.append((self.now, result))
        return result


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(PAPER, FORMULATION, ["zeta=0.5"])


@pytest.fixture(scope="module")
def me_model(scenario):
    """The paper case's ME FMU, extracted, one recording instance, its value references."""
    directory = fmpy.extract(str(paper_fmu("me")))
    description = fmpy.read_model_description(directory)
    model = FMU2Recorder(guid=description.guid, unzipDirectory=directory, instanceName="importer",
                         modelIdentifier=description.modelExchange.modelIdentifier)
    model.instantiate()
    vr = {v.name: v.valueReference for v in description.modelVariables}
    yield model, description, vr
    model.freeInstance()
    shutil.rmtree(directory, ignore_errors=True)


def _initialize(model, vr, values) -> None:
    model.reset()
    model.setupExperiment(startTime=0.0)
    model.setReal([vr[name] for name in values], list(values.values()))
    model.enterInitializationMode()
    model.exitInitializationMode()


def test_me_asks_for_a_solver_restart_exactly_when_the_law_switches(me_model, scenario):
    """An importer's event loop by hand: the flag is set where m changes (the row activates at
    the onset) and nowhere else (after initialization, at an event that crosses nothing).

    Before the onset no force acts, so x(t) = x0 + v0 t exactly and the crossing of the
    event indicator can be located by bisection on that motion.
    """
    model, description, vr = me_model
    nx, nz = description.numberOfContinuousStates, description.numberOfEventIndicators
    x0 = np.array(_initial_states(scenario))
    rate = np.concatenate([x0[4:8], np.zeros(5)])  # dq/dt = qd, dqd/dt = 0, dE/dt = 0

    def at(t):
        model.setTime(t)
        model.setContinuousStates((ctypes.c_double * nx)(*(x0 + rate * t)), nx)

    def indicators():
        z = (ctypes.c_double * nz)()
        model.getEventIndicators(z, nz)
        return np.array(z)

    def derivatives():
        dx = (ctypes.c_double * nx)()
        model.getDerivatives(dx, nx)
        return np.array(dx)

    _initialize(model, vr, paper_start_values(scenario))
    assert model.newDiscreteStates() == SETTLED  # initialization latched m already
    model.enterContinuousTimeMode()
    free = derivatives()
    np.testing.assert_array_equal(free, rate)

    at(0.2)  # an event that crosses nothing (a step or time event of the importer)
    model.enterEventMode()
    assert model.newDiscreteStates() == SETTLED
    np.testing.assert_array_equal(derivatives(), free)
    model.enterContinuousTimeMode()

    at(0.2)
    before = indicators()
    at(0.6)
    crossing = np.sign(indicators()) != np.sign(before)
    assert crossing.any()
    lo, hi = 0.2, 0.6
    for _ in range(60):
        mid = (lo + hi) / 2
        at(mid)
        lo, hi = (mid, hi) if np.array_equal(np.sign(indicators()), np.sign(before)) else (lo, mid)
    assert hi == pytest.approx(ONSET, abs=1e-12)
    at(hi)
    np.testing.assert_array_equal(derivatives(), free)  # still latched inactive in continuous time
    assert model.completedIntegratorStep() == (False, False)
    model.enterEventMode()
    assert model.newDiscreteStates() == SWITCHED
    pushed = derivatives()
    assert pushed[4] < 0 < pushed[6]  # the row acts: the robots are pushed apart along x
    np.testing.assert_array_equal(pushed[:4], free[:4])  # x itself did not jump
    assert model.newDiscreteStates() == SETTLED
    model.enterContinuousTimeMode()


def _initial_states(scenario) -> list[float]:
    """x0 of the closed loop: positions, velocities (agents outer), energy 0."""
    q = [c for a in scenario.agents for c in a.position]
    qd = [c for a in scenario.agents for c in a.velocity]
    return q + qd + [0.0]


@pytest.fixture(scope="module")
def cvode_run(me_model, scenario):
    """fmpy's CVode run of the ME FMU, as the fmu-me backend runs it, recording the updates."""
    model, description, _ = me_model
    model.reset()
    model.now, model.updates = 0.0, []
    result = fmpy.simulate_fmu(model.unzipDirectory, stop_time=scenario.duration,
                               output_interval=scenario.output_interval, solver="CVode",
                               relative_tolerance=1e-10, step_size=1e-3, record_events=False,
                               start_values=paper_start_values(scenario), model_description=description,
                               fmu_instance=model)
    return result, list(model.updates)


def test_cvode_run_restarts_at_both_switches_of_the_paper_case(cvode_run):
    """Events at the onset and at the release; at each the first update switches the law and
    sets the flag, the next one settles; the update after initialization changes nothing."""
    _, updates = cvode_run
    assert updates[0] == (0.0, SETTLED)
    pairs = updates[1:]
    assert len(pairs) == 4
    for (t_switch, switched), (t_settled, settled) in zip(pairs[::2], pairs[1::2]):
        assert (switched, settled) == (SWITCHED, SETTLED) and t_switch == t_settled
    times = [t for t, _ in pairs[::2]]
    assert times[0] == pytest.approx(ONSET, abs=1e-9)
    assert times[1] == pytest.approx(2.2138, abs=1e-3)
    for _, update in updates:
        assert update[3] == update[0]  # restart exactly when m moved


def test_cvode_run_records_the_states_and_matches_python(cvode_run, scenario, tmp_path):
    """States are outputs: fmpy records them without being asked (no output= argument)."""
    result, _ = cvode_run
    states = [f"agent[{i}].{f}" for i in range(2) for f in ("x", "y")]
    states += [f"agent[{i}].{f}" for i in range(2) for f in ("vx", "vy")] + ["energy"]
    assert set(states) <= set(result.dtype.names)
    python = read_run(run_scenario(scenario, tmp_path / "python.h5", "python"))
    np.testing.assert_allclose(result["time"], python.time, rtol=0, atol=1e-12)
    position = np.stack([np.stack([result[f"agent[{i}].x"], result[f"agent[{i}].y"]], -1) for i in range(2)], 1)
    np.testing.assert_allclose(position, python.position, rtol=0, atol=ME_SAME)


@pytest.mark.parametrize("kind", ["cs", "me", "plant"])
def test_states_are_outputs_with_unchanged_names_and_value_references(kind):
    info, _ = products.model_for(paper_law(), kind)
    path = paper_fmu(kind)
    description = fmpy.read_model_description(str(path))
    variables = {v.name: v for v in description.modelVariables}
    names = variable_names(info)
    outputs = {u.variable.name: u for u in description.outputs}
    for state in info.states:
        variable = variables[state.name]
        assert variable.valueReference == names.index(state.name)  # model.h's layout
        assert (variable.causality, variable.variability, variable.initial) == ("output", "continuous", "calculated")
        assert [d.name for d in outputs[state.name].dependencies] == [state.name]  # no feedthrough
    assert [v.name for v in description.modelVariables] == names
    assert validate_fmu(str(path)) == []


def test_cs_run_records_the_states_by_default(scenario):
    values = {**paper_start_values(scenario), "step": scenario.step}
    result = fmpy.simulate_fmu(str(paper_fmu("cs")), stop_time=1.0, output_interval=scenario.step,
                               start_values=values)
    assert {"agent[0].x", "agent[1].vx", "energy"} <= set(result.dtype.names)
    assert result["agent[0].x"][0] == -10.0 and result["agent[0].vx"][0] == 10.0
    np.testing.assert_allclose(result["agent[0].x"][:80], -10 + 10 * result["time"][:80], rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind, step_size", [("cs", 0.005), ("me", None), ("controller", None), ("plant", 0.005)])
def test_every_kind_has_a_default_experiment(kind, step_size):
    experiment = fmpy.read_model_description(str(paper_fmu(kind))).defaultExperiment
    assert experiment is not None
    assert (experiment.startTime, experiment.stopTime) == ("0.0", None)
    assert experiment.stepSize == (None if step_size is None else repr(step_size))
