"""The GPLC FMUs in a second co-simulation engine: libcosim (Open Simulation Platform), through
its Python wrapper libcosimpy from PyPI, whose wheel ships the libcosim/libcosimc binaries.

The closed-loop cs FMU runs in libcosim with a communication step equal to its RK4 substep
(0.005 s) for the paper case's full 4 s and equals the Python reference at every one of the 801
communication points (positions and velocities bit for bit, energy to 2.3e-13 J).

The controller FMU and the plant FMU, connected inside libcosim (plant agent[i].x/y/vx/vy to the
controller's inputs of the same names, the controller's agent[i].fx/fy and fx_applied/fy_applied to
the plant's), do not reproduce gplc_sym.cosim's fmpy master, and they should not be expected to.
libcosim's fixed-step algorithm (src/cosim/algorithm/fixed_step_algorithm.cpp) is a Jacobi scheme.
Every slave steps from t_k with the inputs it was handed before the step (slave_simulator::do_step:
set the cached inputs, fmi2DoStep, read the outputs). Outputs are copied to connected inputs only
after every slave has stepped. So the force the controller reports after its step from t_k is
still the law of the measurement at t_k, and the plant applies it over the next step, from t_{k+1}.
The plant applies F_0 = law(x_0) over the first two steps and F_k = law(x_{k-1}) over each later
one: a zero-order hold with a one-step delay. libcosim's initialization iterates the connections
once per slave, which is why F_0 is the law of x_0 and not of the inputs' defaults. The fmpy master
is Gauss-Seidel and uses the controller's direct feedthrough: it measures at t_k, evaluates the
law and applies the force over the same step. libcosimpy 0.0.6 offers libcosim's fixed-step and
adaptive ECCO algorithms, and neither steps the slaves in sequence.

Measured on the paper case (zeta 0.5, libcosim cs run = Python reference = closed loop): the
largest distance between the libcosim and the fmpy co-simulation over all samples and both agents,
and the largest distance between the libcosim co-simulation and the closed loop, at h = 0.005 s
(h = 0.0025 s in brackets):

    formulation               libcosim - fmpy master    libcosim - closed loop
    norm-centralized          7.02e-2 m (3.47e-2 m)     9.98e-2 m
    component-decentralized   1.32e-1 m (6.49e-2 m)     2.10e-1 m

So the extra delay is an O(h) effect like the hold itself: halving h halves the difference
(ratio 2.02-2.03, also at zeta 1.1 and for the other two formulations). With the delay the
component-based pair is 0.21 m from the closed loop, beyond gplc_sym.cosim.COSIM_BOUND_M, which
bounds the fmpy master's co-simulation only. The connected run is held to the delayed-hold model
itself: the CasADi law of the previous measurement, and an exact double-integrator step, to 1e-9.

libcosimpy 0.0.6 drops the newest sample from CosimObserver.time_series_real_samples(from_step=0).
The wrapper trims its arrays by counting zeros in the step numbers, and the genuine step 0 is one
of them. `_Execution.series` therefore reads step 0 and steps 1.. separately.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("libcosimpy", reason="libcosimpy (pip install libcosimpy) is not installed")

from libcosimpy._internal import get_last_error_message  # noqa: E402
from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from gplc_sym import cosim  # noqa: E402
from gplc_sym.fmu import products  # noqa: E402
from gplc_sym.fmu.simulate import start_values  # noqa: E402
from gplc_sym.fmu.variables import ENERGY  # noqa: E402
from gplc_sym.formulations import build_controller  # noqa: E402
from gplc_sym.laws import law_of  # noqa: E402
from gplc_sym.record import Samples  # noqa: E402
from gplc_sym.run import samples_for  # noqa: E402
from gplc_sym.scenario import load_scenario  # noqa: E402

from conftest import PAPER  # noqa: E402

NS = 1_000_000_000  # libcosim's clock: integer nanoseconds
SAME = 1e-9  # the cs FMU against the Python reference (test_fmu_gplc.SAME)
H = 0.005  # communication step [s]; the paper case's RK4 substep too
DELAY_BOUND_M = 0.2  # libcosim against the fmpy master at H (measured up to 0.132 m; module docstring)
CLOSED_BOUND_M = 0.3  # libcosim co-simulation against the closed loop at H (measured up to 0.210 m)
FORMULATIONS = ["norm-centralized", "component-decentralized"]

log_output_level(CosimLogLevel.WARNING)  # libcosim logs FMI Library debug lines by default


def _ns(seconds: float) -> int:
    n = round(seconds * NS)
    assert n > 0 and abs(n - seconds * NS) < 1e-3 * n, f"{seconds} s is not a whole number of ns"
    return n


class _Execution:
    """A libcosim fixed-step execution of FMUs, their variables addressed by name."""

    def __init__(self, step: float):
        self.step = step
        self.execution = CosimExecution.from_step_size(_ns(step))
        self.observer = CosimObserver.create_time_series()
        assert self.execution.add_observer(self.observer), get_last_error_message()
        self.refs: dict[int, dict[str, int]] = {}
        self.n_points = 0

    def add(self, path, name: str, values: dict[str, float], subset: bool = False) -> int:
        """Add the FMU at `path` as a slave with `values` as real start values (with `subset`,
        only those of them the FMU has); its index."""
        index = self.execution.add_local_slave(CosimLocalSlave(str(path), name))
        assert index >= 0, f"libcosim cannot load {path}: {get_last_error_message()}"
        refs = {v.name.decode(): v.reference for v in self.execution.slave_variables(index)}
        self.refs[index] = refs
        for key, value in values.items():
            if subset and key not in refs:
                continue
            assert self.execution.real_initial_value(index, refs[key], value), (key, get_last_error_message())
        return index

    def connect(self, source: int, target: int, names: list[str]) -> None:
        """Connect each output `name` of `source` to the input of the same name of `target`."""
        for name in names:
            code = self.execution.connect_real_variables(source, self.refs[source][name],
                                                         target, self.refs[target][name])
            assert code == 0, (name, get_last_error_message())

    def observe(self, index: int, names: list[str]) -> None:
        for name in names:
            assert self.observer.start_time_series(index, self.refs[index][name], CosimVariableType.REAL), name

    def run(self, duration: float) -> None:
        assert self.execution.simulate_until(_ns(duration)), get_last_error_message()
        status = self.execution.status()
        assert status.current_time == _ns(duration), status
        self.n_points = round(duration / self.step) + 1

    def series(self, index: int, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """(time [s], values (n_points, len(names))) at every communication point, t = 0 included."""
        columns, time = [], None
        for name in names:
            ref = self.refs[index][name]
            t0, steps0, values0 = self.observer.time_series_real_samples(index, ref, 0, self.n_points)
            t1, steps1, values1 = self.observer.time_series_real_samples(index, ref, 1, self.n_points)
            assert steps0[0] == 0 and list(steps1) == list(range(1, self.n_points)), name
            t = np.array([t0[0], *t1], dtype=np.int64)
            assert time is None or np.array_equal(t, time)
            time = t
            columns.append([values0[0], *values1])
        return time / NS, np.array(columns).T


def paper(formulation: str):
    return load_scenario(PAPER, formulation)


@pytest.fixture(scope="module")
def closed_loop_runs():
    """Per formulation: (time, [q, qd, E, f_c, active count] from libcosim's run of the cs FMU),
    and the Python reference's Samples."""
    runs = {}

    def run(formulation: str):
        if formulation not in runs:
            scenario = paper(formulation)
            law = law_of(scenario)
            names = cosim.measurement_names(law) + [ENERGY] + cosim.command_names(law)[:law.n] + ["active_count"]
            execution = _Execution(scenario.step)
            slave = execution.add(products.cached_fmu(law, "cs"), "closed_loop",
                                  start_values(law, "cs", scenario.step))
            execution.observe(slave, names)
            execution.run(scenario.duration)
            python = Samples.concatenate(samples_for(scenario, "python")[1])
            runs[formulation] = (*execution.series(slave, names), python)
        return runs[formulation]
    return run


def connected(scenario, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The controller and plant FMUs connected inside libcosim with communication step h:
    (time, plant [q, qd, E], controller [f_c, f]) at every communication point."""
    law = law_of(scenario)
    execution = _Execution(h)
    controller = execution.add(products.cached_fmu(law, "controller"), "controller",
                               start_values(law, "controller"))
    plant = execution.add(products.cached_fmu(law, "plant", cosim.PLANT_STEP), "plant",
                          start_values(law, "cs", h), subset=True)  # as cosim: RK4 substep = h
    execution.connect(plant, controller, cosim.measurement_names(law))
    execution.connect(controller, plant, cosim.actuation_names(law))
    measured, commanded = cosim.measurement_names(law) + [ENERGY], cosim.actuation_names(law)
    execution.observe(plant, measured)
    execution.observe(controller, commanded)
    execution.run(scenario.duration)
    time, x = execution.series(plant, measured)
    time_c, y = execution.series(controller, commanded)
    assert np.array_equal(time, time_c)
    return time, x, y


@pytest.fixture(scope="module")
def connected_runs():
    """Memoized (formulation, h) -> (libcosim connected run, fmpy cosim.cosimulate Samples)."""
    runs = {}

    def run(formulation: str, h: float):
        if (formulation, h) not in runs:
            scenario = paper(formulation)
            runs[formulation, h] = (connected(scenario, h), cosim.cosimulate(scenario, h))
        return runs[formulation, h]
    return run


def largest_distance(a: np.ndarray, b: np.ndarray) -> float:
    """The largest distance between two agents' positions (samples x 2N) over samples and agents."""
    return float(np.linalg.norm((a - b).reshape(len(a), -1, 2), axis=-1).max())


# ---------------------------------------------------------------- the closed-loop cs FMU

@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_libcosim_runs_the_cs_fmu_to_the_python_reference(closed_loop_runs, formulation):
    time, values, python = closed_loop_runs(formulation)
    n = law_of(paper(formulation)).n
    assert len(time) == len(python) == round(4.0 / H) + 1  # every communication point, t = 0 and 4 s
    np.testing.assert_allclose(time, python.time, rtol=0, atol=1e-12)
    q, qd, energy, f_c, count = np.split(values, [n, 2 * n, 2 * n + 1, 3 * n + 1], axis=1)
    assert python.active_count.max() >= 1 and python.energy[-1] < -500  # the law acted and dissipated
    np.testing.assert_allclose(q, python.q, rtol=0, atol=SAME, err_msg="positions")
    np.testing.assert_allclose(qd, python.qd, rtol=0, atol=SAME, err_msg="velocities")
    np.testing.assert_allclose(energy[:, 0], python.energy, rtol=0, atol=SAME, err_msg="energy")
    np.testing.assert_allclose(f_c, python.control_force, rtol=0, atol=SAME, err_msg="control force")
    np.testing.assert_array_equal(count[:, 0], python.active_count)


# ---------------------------------------------------------------- controller + plant connected in libcosim

@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_libcosim_holds_the_law_of_the_previous_measurement_over_each_step(connected_runs, formulation):
    """Independent truth for libcosim's connection timing (module docstring). The force the
    controller reports at t_k is the CasADi law of the plant's state at t_{k-1} (of x_0 at t_0),
    not of its state at t_k. The plant moves exactly as a double integrator under that force,
    held over [t_k, t_{k+1}]."""
    (time, x, y), _ = connected_runs(formulation, H)
    scenario = paper(formulation)
    law = law_of(scenario)
    n = law.n
    q, v, energy = x[:, :n], x[:, n:2 * n], x[:, 2 * n]
    f_c, f = y[:, :n], y[:, n:]
    controller = build_controller(formulation, len(scenario.agents))
    previous = [0, *range(len(time) - 1)]
    lag = [controller(q[j], v[j], time[j], law.p) for j in previous]
    np.testing.assert_allclose(f_c, [r.f_c for r in lag], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(f, [r.f for r in lag], rtol=1e-12, atol=1e-9)
    same_step = np.array([controller(q[k], v[k], time[k], law.p).f_c for k in range(len(time))])
    assert np.abs(f_c - same_step).max() > 1.0  # the delay is real: not the law of the current state
    mass = np.repeat([a.mass for a in scenario.agents], 2)
    a = (f_c + f)[:-1] / mass
    np.testing.assert_allclose(q[1:], q[:-1] + H * v[:-1] + H * H / 2 * a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v[1:], v[:-1] + H * a, rtol=0, atol=1e-9)
    work = H * (f_c[:-1] * v[:-1]).sum(1) + H * H / 2 * (f_c[:-1] * a).sum(1)
    np.testing.assert_allclose(energy[1:], energy[:-1] + work, rtol=0, atol=1e-9)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_libcosim_differs_from_the_fmpy_master_by_its_delay_an_order_h_effect(
        connected_runs, closed_loop_runs, formulation):
    """libcosim's one-step delay against the fmpy master's same-step feedthrough: a bounded
    difference that halves with the communication step (measured in the module docstring)."""
    deviation = {}
    for h in (H, H / 2):
        (time, x, _), fmpy_master = connected_runs(formulation, h)
        n = law_of(paper(formulation)).n
        np.testing.assert_allclose(time, fmpy_master.time, rtol=0, atol=1e-12)
        deviation[h] = largest_distance(x[:, :n], fmpy_master.q)
    assert 0.01 < deviation[H] < DELAY_BOUND_M, deviation  # really different, and bounded
    assert 1.8 < deviation[H] / deviation[H / 2] < 2.25, deviation  # O(h): measured 2.02-2.03
    (_, x, _), _ = connected_runs(formulation, H)
    _, closed, python = closed_loop_runs(formulation)
    n = python.q.shape[1]
    assert largest_distance(x[:, :n], closed[:, :n]) < CLOSED_BOUND_M
