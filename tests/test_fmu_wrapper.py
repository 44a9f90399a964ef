"""The C side of the product: CasADi bundles, the FMI 2.0 wrapper, the FMU build.

Toy models (tests/fmu_toy.py) are built once per module as cs, me and controller FMUs, plus
two Model Exchange FMUs with latched relations (bang, relays). For
the low-level checks each FMU is extracted and instantiated once and reset() between checks
(DESIGN.md pitfall: logger callbacks across many fmpy instances in one process).
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import re
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import NamedTuple

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_toy  # noqa: E402

from gplc_sym.codegen import CodegenError, generate_bundle, generate_c, write_bundle  # noqa: E402
from gplc_sym.fmu import BuildError, build_fmu, build_runner, compile_flags  # noqa: E402
from gplc_sym.fmu.contract import check_function, check_info  # noqa: E402

STEP = 0.01
FMI_ERROR = 3
# Value references of the oscillator (model.h): p 0..4, [step 5], then x, dx, u, y.
K, C, M = 0, 1, 2
CS_STEP, CS_X, CS_F, CS_Y = 5, 6, 12, 13
ME_F = 11
# bang: p a, x0, v0; x, v; der(x), der(v); y force. relays: p flip; y relay0..relay3.
BANG_X0, BANG_FORCE = 1, 7
RELAY_FLIP, RELAY_Y = 0, [1, 2, 3, 4]
BUILT = ("cs", "me", "controller", "bang", "relays")
FMU_SOURCES = Path(__file__).resolve().parents[1] / "gplc_sym" / "fmu"
MAX_SUBSTEPS = int(re.search(r"#define MODEL_MAX_SUBSTEPS (\d+)", (FMU_SOURCES / "model.h").read_text()).group(1))


def _build(toy: tuple, out: Path, **options) -> Path:
    info, function = toy
    return build_fmu(info, [function], out, **options)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """The toy FMUs, by the names of BUILT."""
    out = tmp_path_factory.mktemp("fmus")
    return {
        "cs": _build(fmu_toy.oscillator("osc_cs", "cs"), out / "osc_cs.fmu", step=STEP),
        "me": _build(fmu_toy.oscillator("osc_me", "me"), out / "osc_me.fmu"),
        "controller": _build(fmu_toy.controller("ctl"), out / "ctl.fmu"),
        "bang": _build(fmu_toy.bang_bang("bang"), out / "bang.fmu"),
        "relays": _build(fmu_toy.relays("relays"), out / "relays.fmu"),
    }


class Loaded(NamedTuple):
    fmu: FMU2Slave | FMU2Model
    directory: str
    description: fmpy.model_description.ModelDescription


def _instance(path: Path, cls) -> Loaded:
    """Extract `path` and instantiate it once (with fmpy's default, printing logger)."""
    directory = fmpy.extract(str(path))
    description = fmpy.read_model_description(directory)
    interface = description.coSimulation or description.modelExchange
    fmu = cls(guid=description.guid, unzipDirectory=directory, modelIdentifier=interface.modelIdentifier,
              instanceName="test")
    fmu.instantiate()
    return Loaded(fmu, directory, description)


def _loaded(path: Path, cls):
    loaded = _instance(path, cls)
    yield loaded
    loaded.fmu.freeInstance()
    shutil.rmtree(loaded.directory, ignore_errors=True)


@pytest.fixture(scope="module")
def cs(built):
    yield from _loaded(built["cs"], FMU2Slave)


@pytest.fixture(scope="module")
def me(built):
    yield from _loaded(built["me"], FMU2Model)


@pytest.fixture(scope="module")
def controller(built):
    yield from _loaded(built["controller"], FMU2Slave)


@pytest.fixture(scope="module")
def bang(built):
    yield from _loaded(built["bang"], FMU2Model)


@pytest.fixture(scope="module")
def relays(built):
    yield from _loaded(built["relays"], FMU2Model)


def _start(fmu, parameters: dict[int, float] | None = None) -> None:
    """reset() and initialize with the given parameter values."""
    fmu_toy.start(fmu, parameters, reset=True)


_fails = fmu_toy.fails


# ---------------------------------------------------------------- codegen

def _solve_function(solver: str) -> ca.Function:
    a, b = ca.MX.sym("a", 2, 2), ca.MX.sym("b", 2)
    return ca.Function("toy_solve", [a, b], [ca.solve(a, b, solver)])


def test_generate_c_is_deterministic_and_bannered():
    functions = [_solve_function("qr")]
    first = generate_c(functions, "toy_bundle", "gplc-sym test\nhash 1234")
    assert first == generate_c(functions, "toy_bundle", "gplc-sym test\nhash 1234")
    assert first.startswith("/*\n * gplc-sym test\n * hash 1234\n */\n")
    with pytest.raises(CodegenError):
        generate_c(functions, "toy_bundle", "ends */ the comment")


def test_non_self_contained_solver_is_refused():
    with pytest.raises(CodegenError, match="qr.*ldl.*lsqr.*SX solve"):
        generate_c([_solve_function("csparse")], "toy_bundle", "test")


def test_write_bundle_keeps_unchanged_files(tmp_path):
    functions = [_solve_function("qr")]
    paths = write_bundle(functions, tmp_path, "toy_bundle", "test")
    assert [p.name for p in paths] == ["toy_bundle.c", "toy_bundle.h"]
    for path in paths:
        os.utime(path, (1_000_000, 1_000_000))
    write_bundle(functions, tmp_path, "toy_bundle", "test")
    assert all(p.stat().st_mtime == 1_000_000 for p in paths)
    write_bundle(functions, tmp_path, "toy_bundle", "changed")
    assert all(p.stat().st_mtime != 1_000_000 for p in paths)


def test_bundle_needs_exactly_its_extra_flag(tmp_path):
    """The bundle compiles strictly with -Wno-unused-parameter, and not without it."""
    for file, text in generate_bundle([_solve_function("qr")], "toy_bundle", "test").items():
        (tmp_path / file).write_text(text)
    command = ["cc", "-c", str(tmp_path / "toy_bundle.c"), "-o", str(tmp_path / "toy_bundle.o")]
    assert subprocess.run(command[:1] + compile_flags(bundle=True) + command[1:]).returncode == 0
    strict = subprocess.run(command[:1] + compile_flags() + command[1:], capture_output=True, text=True)
    assert strict.returncode != 0 and "unused parameter" in strict.stderr


def test_written_out_fmax_and_fmin_equal_libm_and_casadi_bit_for_bit(tmp_path):
    """The bundle's casadi_fmax / casadi_fmin (codegen._inline_min_max) give CasADi's own value (the
    python backend's), sign of zero and NaN included, for ties, infinities and random doubles;
    libm's too, but for a tie of signed zeros, where glibc gives the second argument."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    function = ca.Function("toy_minmax", [x, y], [ca.fmax(x, y), ca.fmin(x, y)])
    files = generate_bundle([function], "toy_minmax", "test")
    assert "fmax(x, y)" not in files["toy_minmax.c"] and "fmin(x, y)" not in files["toy_minmax.c"]
    for file, text in files.items():
        (tmp_path / file).write_text(text)
    library = tmp_path / "toy_minmax.so"
    subprocess.run(["cc", *compile_flags(bundle=True), "-fvisibility=default", "-shared",
                    str(tmp_path / "toy_minmax.c"), "-o", str(library), "-lm"], check=True)
    generated = ctypes.CDLL(str(library)).toy_minmax
    libm = ctypes.CDLL("libm.so.6")
    libm.fmax.restype = libm.fmin.restype = ctypes.c_double
    libm.fmax.argtypes = libm.fmin.argtypes = [ctypes.c_double, ctypes.c_double]
    special = [0.0, -0.0, 1.0, -1.0, 5e-324, math.inf, -math.inf, math.nan]
    rng = np.random.default_rng(7)
    pairs = [(a, b) for a in special for b in special] + [tuple(v) for v in rng.normal(size=(200, 2))]
    pairs += [(a, a) for a, _ in pairs[-50:]]
    bits = lambda v: "nan" if math.isnan(v) else np.float64(v).tobytes()
    scalars = lambda values: (ctypes.POINTER(ctypes.c_double) * 2)(*(ctypes.pointer(ctypes.c_double.from_buffer(
        values, 8 * k)) for k in range(2)))  # CasADi's arg / res: one pointer per scalar
    for a, b in pairs:
        inputs, out = (ctypes.c_double * 2)(a, b), (ctypes.c_double * 2)()
        assert generated(scalars(inputs), scalars(out), None, None, 0) == 0
        casadi_max, casadi_min = (float(v) for v in function(a, b))
        assert bits(out[0]) == bits(casadi_max) and bits(out[1]) == bits(casadi_min), (a, b)
        signed_zeros = a == b == 0 and math.copysign(1, a) != math.copysign(1, b)
        assert signed_zeros != (bits(out[0]) == bits(libm.fmax(a, b)) and bits(out[1]) == bits(libm.fmin(a, b)))


# ---------------------------------------------------------------- the FMU files

@pytest.mark.parametrize("kind", BUILT)
def test_fmpy_validation_passes(built, kind):
    assert validate_fmu(str(built[kind])) == []


@pytest.mark.parametrize("kind", BUILT)
def test_fmutool_check_passes(built, kind):
    result = subprocess.run([sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool",
                             "-input", str(built[kind]), "-check"], capture_output=True, text=True)
    log = result.stdout + result.stderr
    assert result.returncode == 0 and "ERROR" not in log, log


@pytest.mark.parametrize("kind", BUILT)
def test_only_fmi2_symbols_are_exported(built, kind, tmp_path):
    with zipfile.ZipFile(built[kind]) as archive:
        name = next(n for n in archive.namelist() if n.endswith(".so"))
        library = tmp_path / "lib.so"
        library.write_bytes(archive.read(name))
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True,
                             text=True, check=True).stdout.split()[2::3]
    assert symbols and all(s.startswith("fmi2") for s in symbols)
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetDerivatives"} <= set(symbols)


def test_rebuild_is_byte_identical(built, tmp_path):
    again = _build(fmu_toy.oscillator("osc_cs", "cs"), tmp_path / "again.fmu", step=STEP)
    assert again.read_bytes() == built["cs"].read_bytes()


def test_sources_alone_rebuild_the_binary(built, tmp_path):
    with zipfile.ZipFile(built["me"]) as archive:
        archive.extractall(tmp_path)
    library = tmp_path / "binaries" / "linux64" / "osc_me.so"
    original = library.read_bytes()
    library.unlink()
    subprocess.run(["sh", str(tmp_path / "sources" / "build.sh")], check=True)
    assert library.read_bytes() == original


def test_build_errors_are_clear(tmp_path):
    info, function = fmu_toy.oscillator("osc_bad", "cs")
    with pytest.raises(BuildError, match="no-such-cc"):
        build_fmu(info, [function], tmp_path / "bad.fmu", cc="no-such-cc")
    with pytest.raises(ValueError, match="osc_bad_model"):
        build_fmu(info, [ca.Function("other", [], [])], tmp_path / "bad.fmu")
    with pytest.raises(ValueError, match="step"):
        build_fmu(info, [function], tmp_path / "bad.fmu", step=0.0)
    with pytest.raises(ValueError, match="model.h"):
        _build(fmu_toy.oscillator("model", "cs"), tmp_path / "bad.fmu")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("kind", BUILT)
def test_every_kind_has_a_default_experiment(built, kind):
    """startTime always; stepSize (the default RK4 substep) only where the FMU integrates."""
    experiment = fmpy.read_model_description(str(built[kind])).defaultExperiment
    assert (experiment.startTime, experiment.stopTime) == ("0.0", None)
    assert experiment.stepSize == (repr(STEP) if kind == "cs" else None)


@pytest.mark.parametrize("kind", ["cs", "me", "controller"])
def test_stop_time_reaches_the_default_experiment(tmp_path, kind):
    toy = fmu_toy.controller("ctl_stop") if kind == "controller" else fmu_toy.oscillator(f"osc_stop_{kind}", kind)
    path = _build(toy, tmp_path / f"{kind}.fmu", stop_time=2.5)
    experiment = fmpy.read_model_description(str(path)).defaultExperiment
    assert (experiment.startTime, experiment.stopTime) == ("0.0", "2.5")
    assert validate_fmu(str(path)) == []
    checked = subprocess.run([sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool", "-input", str(path),
                              "-check"], capture_output=True, text=True)
    assert checked.returncode == 0 and "ERROR" not in checked.stdout + checked.stderr
    result = fmpy.simulate_fmu(str(path), output_interval=0.5)  # no stop_time: the FMU's own
    assert result["time"][-1] == pytest.approx(2.5)


def test_bad_stop_times_are_refused(tmp_path):
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"stop_time = .* must be finite and > 0"):
            _build(fmu_toy.oscillator("osc_bad_stop", "cs"), tmp_path / "bad.fmu", stop_time=bad)
    assert not list(tmp_path.iterdir())


def test_states_are_outputs_listed_in_model_structure(built):
    description = fmpy.read_model_description(str(built["me"]))
    outputs = {u.variable.name: u for u in description.outputs}
    assert list(outputs) == ["x", "v", "e", "position", "Q"]
    assert [d.name for d in outputs["v"].dependencies] == ["v"]   # a state output: itself alone
    assert outputs["Q"].dependencies is None                       # the others: every known
    assert {u.variable.name for u in description.initialUnknowns} >= {"x", "der(x)", "Q"}
    result = fmpy.simulate_fmu(str(built["me"]), stop_time=0.5, output_interval=0.1)
    assert {"x", "v", "e", "position", "Q"} == set(result.dtype.names) - {"time"}


# ---------------------------------------------------------------- simulation

def _rk4(state, h, rhs):
    k1 = rhs(state)
    k2 = rhs(state + h / 2 * k1)
    k3 = rhs(state + h / 2 * k2)
    k4 = rhs(state + h * k3)
    return state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("substeps", [(1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 0.5)])
def test_cs_reproduces_numpy_rk4(built, substeps):
    """Communication step 4 h (whole substeps) and 2.5 h (the last substep shorter)."""
    force, damping = 0.5, 0.3
    interval = STEP * sum(substeps)
    n = round(2.0 / interval)
    result = fmpy.simulate_fmu(str(built["cs"]), stop_time=n * interval, output_interval=interval,
                               start_values={"F": force, "c": damping}, output=["x", "v", "e", "position"])

    def rhs(state):
        return fmu_toy.oscillator_rhs(state, 4.0, damping, 1.0, force)

    state = np.array([1.0, 0.0, 0.0])
    expected = [state]
    for _ in range(n):
        for fraction in substeps:
            state = _rk4(state, STEP * fraction, rhs)
        expected.append(state)
    actual = np.column_stack([result["x"], result["v"], result["e"]])
    assert actual.shape == (n + 1, 3)
    np.testing.assert_allclose(actual, np.array(expected), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result["position"], result["x"])


def test_me_matches_the_analytic_oscillator_and_finds_the_crossings(built):
    k, c, m, x0 = 4.0, 0.4, 1.0, 1.0
    result = fmpy.simulate_fmu(str(built["me"]), stop_time=3.0, output_interval=0.01, solver="CVode",
                               relative_tolerance=1e-11, output=["x", "v", "e"])
    w0, zeta = math.sqrt(k / m), c / (2 * math.sqrt(k * m))
    wd, decay = w0 * math.sqrt(1 - zeta**2), zeta * w0
    t = result["time"]
    b = decay * x0 / wd
    x = np.exp(-decay * t) * (x0 * np.cos(wd * t) + b * np.sin(wd * t))
    v = np.exp(-decay * t) * (-x0 * wd - decay * b) * np.sin(wd * t)
    np.testing.assert_allclose(result["x"], x, atol=1e-6)
    np.testing.assert_allclose(result["v"], v, atol=1e-6)
    np.testing.assert_allclose(result["e"], 0.5 * k * x0**2 - 0.5 * k * x**2 - 0.5 * m * v**2, atol=1e-6)
    events = t[1:][np.diff(t) == 0]
    crossings = (math.pi - math.atan(x0 * wd / (decay * x0)) + math.pi * np.arange(2)) / wd
    np.testing.assert_allclose(events, crossings, atol=1e-6)


def test_controller_output_follows_inputs_and_parameters(controller):
    slave = controller.fmu
    y, u, k = 2, 1, 0
    _start(slave, {k: 2.0})
    assert slave.getReal([y, 3]) == [-1.0, 0.0]
    slave.setReal([u], [1.5])
    assert slave.getReal([y]) == [-3.0]
    slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    slave.doStep(currentCommunicationPoint=0.1, communicationStepSize=0.25)
    assert slave.getReal([y]) == [-3.0]
    assert slave.getRealStatus(fmpy.fmi2.fmi2LastSuccessfulTime) == pytest.approx(0.35, abs=1e-15)


# ---------------------------------------------------------------- bad input

def test_cs_refuses_bad_parameters(cs, capsys):
    slave = cs.fmu
    for vr, value, message in [(K, math.nan, "fmi2SetReal: k (vr 0) = nan is not finite"),
                               (K, -1.0, "parameter k (vr 0) = -1 must be > 0"),
                               (M, 0.0, "parameter m (vr 2) = 0 must be > 0"),
                               (CS_STEP, 0.0, "parameter step (vr 5) = 0 must be > 0"),
                               (CS_STEP, -0.01, "parameter step (vr 5) = -0.01 must be > 0"),
                               (CS_STEP, math.inf, "step (vr 5) = inf is not finite"),
                               (CS_X, 1.0, "x (vr 6) is calculated by the FMU and cannot be set"),
                               (99, 1.0, "unknown value reference 99")]:
        slave.reset()
        _fails(lambda: slave.setReal([vr], [value]), capsys, message)
    _fails(lambda: slave.getReal([CS_X]), capsys, "fmi2GetReal called in state error")


def test_cs_refuses_calls_out_of_order(cs, capsys):
    slave = cs.fmu
    slave.reset()
    _fails(lambda: slave.doStep(0.0, 0.1), capsys, "fmi2DoStep called in state instantiated")
    slave.reset()
    slave.enterInitializationMode()
    _fails(lambda: slave.doStep(0.0, 0.1), capsys, "fmi2DoStep called in state initializationMode")
    _start(slave)
    _fails(lambda: slave.setReal([K], [5.0]), capsys, "k (vr 0) has variability fixed")
    _start(slave)
    _fails(lambda: slave.doStep(1.0, 0.1), capsys, "currentCommunicationPoint = 1 but the FMU is at t=0")
    _start(slave)
    _fails(lambda: slave.doStep(0.0, -0.1), capsys, "need finite values and a step > 0")


def test_do_step_takes_at_most_max_substeps(cs, capsys):
    """The cap of model.h, exactly: MAX_SUBSTEPS substeps run, one more is refused before any
    runs (so at once), as is a step whose substep count is not finite."""
    slave = cs.fmu
    _start(slave)
    slave.doStep(0.0, MAX_SUBSTEPS * STEP)
    assert slave.getRealStatus(fmpy.fmi2.fmi2LastSuccessfulTime) == MAX_SUBSTEPS * STEP
    refused = f"more than the {MAX_SUBSTEPS} one call may take"
    for step, length, message in [
            (STEP, (MAX_SUBSTEPS + 0.5) * STEP, f"needs {MAX_SUBSTEPS + 1} RK4 substeps of step = 0.01, {refused}"),
            (STEP, 1e300, f"at t=0 needs 1.0000000000000001e+302 RK4 substeps of step = 0.01, {refused}"),
            (1e-300, 1e10, f"needs a non-finite number of RK4 substeps of step = 1e-300 (at most {MAX_SUBSTEPS} per call)")]:
        _start(slave, {CS_STEP: step})
        started = time.perf_counter()
        _fails(lambda: slave.doStep(0.0, length), capsys, message)
        assert time.perf_counter() - started < 0.5
        _fails(lambda: slave.getReal([CS_X]), capsys, "fmi2GetReal called in state error")


def test_do_step_refuses_to_end_at_a_non_finite_time(controller, capsys):
    slave = controller.fmu
    _start(slave)
    slave.doStep(0.0, 1e308)  # a controller has no substeps: any finite step is fine
    _fails(lambda: slave.doStep(1e308, 1e308), capsys,
           "fmi2DoStep: communication step 1e+308 at t=1e+308 ends at a non-finite time")


def test_cs_refuses_bad_inputs_and_non_finite_results(cs, capsys):
    slave = cs.fmu
    _start(slave)
    _fails(lambda: slave.setReal([CS_F], [math.nan]), capsys, "F (vr 12) = nan is not finite")
    slave.reset()
    slave.setReal([C], [0.0])
    slave.enterInitializationMode()
    _fails(slave.exitInitializationMode, capsys, "non-finite result at t=0: Q = inf")
    _start(slave)
    slave.setReal([CS_F], [1e308])
    _fails(lambda: slave.doStep(0.0, 1.0), capsys, "non-finite result at t=")
    _start(slave)
    slave.doStep(0.0, 0.04)
    assert all(map(math.isfinite, slave.getReal([CS_X, CS_X + 1, CS_X + 2, CS_Y])))


def test_me_refuses_bad_states_and_time(me, capsys):
    model = me.fmu
    _start(model)
    model.enterContinuousTimeMode()
    _fails(lambda: model.setContinuousStates((ctypes.c_double * 3)(math.nan, 0.0, 0.0), 3), capsys,
           "x (vr 5) = nan is not finite")
    _start(model)
    model.enterContinuousTimeMode()
    _fails(lambda: model.setTime(math.inf), capsys, "time = inf is not finite")
    _start(model)
    _fails(lambda: model.setReal([ME_F], [math.inf]), capsys, "F (vr 11) = inf is not finite")
    _start(model)
    model.enterContinuousTimeMode()
    model.setTime(0.5)
    model.setContinuousStates((ctypes.c_double * 3)(0.5, 2.0, 0.0), 3)
    dx = (ctypes.c_double * 3)()
    model.getDerivatives(dx, 3)
    assert list(dx) == [2.0, -4.0 * 0.5 - 0.4 * 2.0, 0.4 * 4.0]


def test_wrong_guid_is_refused(cs, capsys):
    directory, description = cs.directory, cs.description
    other = FMU2Slave(guid="{not-this-one}", unzipDirectory=directory,
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="other")
    with pytest.raises(Exception, match="Failed to instantiate"):
        other.instantiate()
    assert "does not match this binary's" in capsys.readouterr().out


def test_stateless_models_build_run_and_escape_names(tmp_path, capsys):
    """Empty parameter, state and input tables; a name with '%', '?' and '"' in it."""
    clock = _build(fmu_toy.stateless("clock_cs", "controller"), tmp_path / "clock_cs.fmu")
    exchange = _build(fmu_toy.stateless("clock_me", "me"), tmp_path / "clock_me.fmu")
    assert validate_fmu(str(clock)) == [] and validate_fmu(str(exchange)) == []
    result = fmpy.simulate_fmu(str(clock), start_time=1.0, stop_time=2.0, output_interval=0.25)
    np.testing.assert_array_equal(result["clock"], result["time"])
    np.testing.assert_allclose(result['root%??="'], np.sqrt(result["time"] - 1), rtol=1e-15)
    model, directory, _ = _instance(exchange, FMU2Model)
    try:
        model.setupExperiment(startTime=2.0)
        model.enterInitializationMode()
        model.exitInitializationMode()
        assert model.getReal([0, 1]) == [2.0, 1.0]
        model.enterContinuousTimeMode()
        model.setTime(0.5)
        _fails(lambda: model.getReal([0]), capsys, 'non-finite result at t=0.5: root%??=" = ')
    finally:
        model.freeInstance()
        shutil.rmtree(directory, ignore_errors=True)


# ---------------------------------------------------------------- latched relations

def test_relations_are_checked_in_python():
    info, function = fmu_toy.bang_bang("bang")
    check_info(info, STEP)
    check_function(info, function)
    with pytest.raises(ValueError, match="only kind 'me' can latch relations"):
        check_info(dataclasses.replace(info, kind="cs"), STEP)
    with pytest.raises(ValueError, match="n_relations = -1 is negative"):
        check_info(dataclasses.replace(info, n_relations=-1), STEP)
    with pytest.raises(ValueError, match=r"must be \(p, t, x, u\) -> \(dx, y, z\) for n_relations = 0"):
        check_function(dataclasses.replace(info, n_relations=0), function)
    with pytest.raises(ValueError, match=r"input m has shape \(1, 1\), expected \(2, 1\)"):
        check_function(dataclasses.replace(info, n_relations=2), function)
    oscillator_info, oscillator = fmu_toy.oscillator("osc", "me")
    with pytest.raises(ValueError, match=r"must be \(p, t, x, u, m\) -> \(dx, y, z, r\)"):
        check_function(dataclasses.replace(oscillator_info, n_relations=1), oscillator)


@pytest.mark.parametrize("amplitude,a", [(0.37, 1.3), (0.5, 1.0)])
def test_bang_bang_follows_the_analytic_parabolas(built, amplitude, a):
    """Events where x crosses 0, x and v exact between them, outputs from the latched relation.

    (0.37, 1.3): the crossing times T (2 k + 1), T = sqrt(2 x0 / a), are irrational, no event
    lands exactly on x == 0. (0.5, 1.0): CVode integrates the parabolas exactly and stops
    exactly on x == 0.0, where x >= 0 still holds; the relation must take the far side
    anyway (the state arrived from x > 0), or the mass would fall forever.
    """
    result = fmpy.simulate_fmu(str(built["bang"]), stop_time=10.0, output_interval=0.01, solver="CVode",
                               relative_tolerance=1e-11, start_values={"x0": amplitude, "a": a},
                               output=["x", "v", "force"])
    t = result["time"]
    x, v = fmu_toy.bang_bang_motion(t, amplitude, a)
    np.testing.assert_allclose(result["x"], x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result["v"], v, rtol=0, atol=1e-6)
    quarter = math.sqrt(2 * amplitude / a)
    crossings = quarter * np.arange(1, 10.0 / quarter, 2)
    before = np.flatnonzero(np.diff(t) == 0)  # fmpy samples an event before and after it
    assert len(crossings) >= 5
    np.testing.assert_allclose(t[before], crossings, rtol=0, atol=1e-6)
    # Falling first: the force is -a up to the first crossing, then alternates.
    sign = (-1.0) ** np.arange(len(crossings))
    np.testing.assert_array_equal(result["force"][before], -a * sign)
    np.testing.assert_array_equal(result["force"][before + 1], a * sign)


# Run in a child process, so that chattering fails the test after 20 s instead of hanging it.
_ON_THE_SURFACE = """
import sys
import fmpy
import numpy as np
result = fmpy.simulate_fmu(sys.argv[1], stop_time=10.0, output_interval=0.01, solver="CVode",
                           relative_tolerance=1e-11, start_values={"x0": 0.0, "v0": 0.0},
                           output=["x", "force"])
np.save(sys.argv[2], result)
"""


def test_a_state_on_the_switching_surface_does_not_chatter(built, tmp_path):
    """x0 = v0 = 0: the relation x >= 0 holds initially, so the force is -1 and the mass falls,
    x = -t^2 / 2: z = x leaves 0 without crossing it, and no event happens.

    With a live relation, if_else(x >= 0, -1, 1) without latching, CVode fails instead near
    t = 8 ("the corrector convergence test failed repeatedly or with |h| = hmin").
    """
    out = tmp_path / "result.npy"
    subprocess.run([sys.executable, "-c", _ON_THE_SURFACE, str(built["bang"]), str(out)], check=True,
                   timeout=20)
    result = np.load(out)
    t = result["time"]
    assert t[-1] == pytest.approx(10.0) and np.all(np.diff(t) > 0)
    assert np.all(result["x"][1:] < 0)
    np.testing.assert_allclose(result["x"], -t**2 / 2, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(result["force"], -1.0)


def test_relations_change_only_in_event_mode(bang):
    model = bang.fmu
    dx, z = (ctypes.c_double * 2)(), (ctypes.c_double * 1)()

    def derivatives():
        model.getDerivatives(dx, 2)
        return list(dx)

    def states(x, v):
        model.setContinuousStates((ctypes.c_double * 2)(x, v), 2)

    _start(model)
    model.enterContinuousTimeMode()
    states(-0.25, 0.0)
    assert derivatives() == [0.0, -1.0]  # still the latched x >= 0
    model.getEventIndicators(z, 1)
    assert list(z) == [-0.25]
    assert model.completedIntegratorStep() == (False, False)
    model.enterEventMode()
    # (newDiscreteStatesNeeded, terminate, nominalsChanged, valuesOfContinuousStatesChanged, ...):
    # x did not jump, but the right-hand side switched, so the importer must restart its solver.
    assert model.newDiscreteStates() == (True, False, False, True, False, 0.0)
    assert derivatives() == [0.0, 1.0]
    assert model.getReal([BANG_FORCE]) == [1.0]
    assert model.newDiscreteStates() == (False, False, False, False, False, 0.0)
    # Exactly on the surface the relation's own value decides: x >= 0 holds at x == 0,
    # whichever way the state is moving.
    model.enterContinuousTimeMode()
    states(0.0, -1.0)
    model.enterEventMode()
    assert model.newDiscreteStates()[0] and derivatives() == [-1.0, -1.0]
    _start(model, {BANG_X0: -0.5})
    assert model.getReal([BANG_FORCE]) == [1.0]


def _initialize_at(model, time: float, parameters: dict[int, float]) -> None:
    model.reset()
    model.setupExperiment(startTime=time)
    model.setReal(list(parameters), list(parameters.values()))
    model.enterInitializationMode()


def test_relations_settle_within_nm_plus_one_iterations(relays, capsys):
    model = relays.fmu
    off, on = [0.0] * fmu_toy.RELAYS, [1.0] * fmu_toy.RELAYS
    settled = (False, False, False, False, False, 0.0)
    changed = (True, False, False, True, False, 0.0)  # m moved: iterate again, restart the solver
    _start(model)
    assert model.getReal(RELAY_Y) == off
    model.enterContinuousTimeMode()
    model.setTime(1.5)
    assert model.getReal(RELAY_Y) == off  # relay 0 is live at t >= 1 but latched only at an event
    model.enterEventMode()
    steps = [model.newDiscreteStates() for _ in range(fmu_toy.RELAYS + 1)]
    assert steps == [changed] * fmu_toy.RELAYS + [settled]
    assert model.getReal(RELAY_Y) == on
    _start(model)  # relay 0 holds itself on; only initialization's restart from m = 0 clears it
    assert model.getReal(RELAY_Y) == off
    _initialize_at(model, 2.0, {})
    assert model.getReal(RELAY_Y) == on  # settled in initialization mode, in exactly NM + 1 evaluations
    model.exitInitializationMode()
    assert model.newDiscreteStates() == settled
    _initialize_at(model, 2.0, {RELAY_FLIP: 1.0})
    _fails(model.exitInitializationMode, capsys,
           "fmi2ExitInitializationMode: relations do not settle at t=2: still changing after 5 evaluations")
    _start(model, {RELAY_FLIP: 1.0})
    model.enterContinuousTimeMode()
    model.setTime(1.5)
    model.enterEventMode()
    assert all(model.newDiscreteStates()[0] for _ in range(fmu_toy.RELAYS))
    _fails(model.newDiscreteStates, capsys,
           "fmi2NewDiscreteStates: relations do not settle at t=1.5: still changing after 5 event iterations")


def test_fmpy_iterates_the_relations_at_an_event(built):
    result = fmpy.simulate_fmu(str(built["relays"]), stop_time=2.0, output_interval=0.3, solver="CVode")
    t = result["time"]
    event = np.flatnonzero(np.diff(t) == 0)
    assert len(event) == 1 and t[event[0]] == pytest.approx(1.0, abs=1e-9)
    for name in (f"relay{i}" for i in range(fmu_toy.RELAYS)):
        np.testing.assert_array_equal(result[name], np.arange(len(t)) > event[0])


# ---------------------------------------------------------------- without Python

@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_runner_under_valgrind(cs, tmp_path):
    directory, description = cs.directory, cs.description
    runner = build_runner(tmp_path)
    library = Path(directory) / "binaries" / "linux64" / "osc_cs.so"
    steps, interval = 25, 4 * STEP
    result = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=3", "--quiet", str(runner),
                             str(library), description.guid, str(steps), str(interval),
                             f"{CS_X},{CS_X + 1},{CS_X + 2}", f"{C}=0.5", f"{CS_F}=0.25"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    rows = np.loadtxt(result.stdout.splitlines()[1:], delimiter=",")
    state = np.array([1.0, 0.0, 0.0])
    for _ in range(steps * 4):
        state = _rk4(state, STEP, lambda s: fmu_toy.oscillator_rhs(s, 4.0, 0.5, 1.0, 0.25))
    assert rows.shape == (steps + 1, 4)
    np.testing.assert_allclose(rows[-1, 1:], state, rtol=0, atol=1e-12)
    bad = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=3", "--quiet", str(runner),
                          str(library), description.guid, "1", "0.1", f"{CS_X}", f"{K}=-1"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 1 and "k (vr 0) = -1 must be > 0" in bad.stderr, bad.stderr
    typo = subprocess.run([str(runner), str(library), description.guid, "1", "0.1", f"{CS_X}", f"{K}=4x"],
                          capture_output=True, text=True, timeout=60)
    assert typo.returncode == 1 and "is not a number" in typo.stderr, typo.stderr
