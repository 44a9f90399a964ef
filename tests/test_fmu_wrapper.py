"""The C side of the product: CasADi bundles, the FMI 2.0 wrapper, the FMU build.

Toy models (tests/fmu_toy.py) are built once per module as cs, me and controller FMUs. For
the low-level checks each FMU is extracted and instantiated once and reset() between checks
(DESIGN.md pitfall: logger callbacks across many fmpy instances in one process).
"""

from __future__ import annotations

import ctypes
import math
import os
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
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_toy  # noqa: E402

from gplc_sym.codegen import CodegenError, generate_bundle, generate_c, write_bundle  # noqa: E402
from gplc_sym.fmu import BuildError, build_fmu, build_runner, compile_flags  # noqa: E402

STEP = 0.01
FMI_ERROR = 3
# Value references of the oscillator (model.h): p 0..4, [step 5], then x, dx, u, y.
K, C, M = 0, 1, 2
CS_STEP, CS_X, CS_F, CS_Y = 5, 6, 12, 13
ME_F = 11


def _build(toy: tuple, out: Path, **options) -> Path:
    info, function = toy
    return build_fmu(info, [function], out, **options)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """The three toy FMUs."""
    out = tmp_path_factory.mktemp("fmus")
    return {
        "cs": _build(fmu_toy.oscillator("osc_cs", "cs"), out / "osc_cs.fmu", step=STEP),
        "me": _build(fmu_toy.oscillator("osc_me", "me"), out / "osc_me.fmu"),
        "controller": _build(fmu_toy.controller("ctl"), out / "ctl.fmu"),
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


def _start(fmu, parameters: dict[int, float] | None = None) -> None:
    """reset() and initialize with the given parameter values."""
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    if parameters:
        fmu.setReal(list(parameters), list(parameters.values()))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def _fails(call, capsys, message: str) -> None:
    """`call` must fail with fmi2Error and log `message`."""
    capsys.readouterr()
    with pytest.raises(FMICallException) as failure:
        call()
    assert failure.value.status == FMI_ERROR
    logged = capsys.readouterr().out
    assert message in logged, logged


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


# ---------------------------------------------------------------- the FMU files

@pytest.mark.parametrize("kind", ["cs", "me", "controller"])
def test_fmpy_validation_passes(built, kind):
    assert validate_fmu(str(built[kind])) == []


@pytest.mark.parametrize("kind", ["cs", "me", "controller"])
def test_fmutool_check_passes(built, kind):
    result = subprocess.run([sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool",
                             "-input", str(built[kind]), "-check"], capture_output=True, text=True)
    log = result.stdout + result.stderr
    assert result.returncode == 0 and "ERROR" not in log, log


@pytest.mark.parametrize("kind", ["cs", "me", "controller"])
def test_only_fmi2_symbols_are_exported(built, kind, tmp_path):
    with zipfile.ZipFile(built[kind]) as archive:
        name = next(n for n in archive.namelist() if n.endswith(".so"))
        library = tmp_path / "lib.so"
        library.write_bytes(archive.read(name))
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True,
                             text=True, check=True).stdout.split()[2::3]
    assert symbols and all(s.startswith("fmi2") for s in symbols)
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetDerivatives"} <= set(symbols)


def test_rebuild_is_byte_identical_and_quick(built, tmp_path):
    start = time.perf_counter()
    again = _build(fmu_toy.oscillator("osc_cs", "cs"), tmp_path / "again.fmu", step=STEP)
    seconds = time.perf_counter() - start
    assert again.read_bytes() == built["cs"].read_bytes()
    assert seconds < 10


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
