"""The FMU's noise (model.h, "Noise"): SPEC section 9's generator in C, bit for bit, and the
draws each kind of FMU feeds its model, step by step.

The reference here is SPEC 9 written out in Python integers masked to 64 bits and the math
module (the C library's log and cos, as the FMU's C uses). The C generator is the one inside
the FMU: a harness includes the engine.c of a noisy toy FMU's sources/ and prints its results.
The toys (tests/fmu_toy.py) output w, the draws of their step, and integrate x' = w[0].
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import random
import shutil
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model, FMU2Slave

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_toy  # noqa: E402

from gplc_sym.fmu import build_fmu, build_runner, compile_flags  # noqa: E402
from gplc_sym.fmu.contract import check_function, check_info  # noqa: E402

MASK = (1 << 64) - 1
NW = fmu_toy.NOISE
STEP = 0.01          # the cs toy's RK4 substep
H = 0.1              # the me and controller toys' noise step (their parameter h's default)
SEED = 2024
FMI_ERROR = 3
# Value references (model.h): cs p seed, step, x, der(x), y w0..w2; me p seed, h, x, der(x),
# y w0..w2 [, sign]; controller p seed, h, u, y w0..w2.
CS_SEED, CS_STEP, CS_X, CS_Y = 0, 1, 2, [4, 5, 6]
ME_SEED, ME_H, ME_X, ME_Y, ME_SIGN = 0, 1, 2, [4, 5, 6], 7
CTL_SEED, CTL_H, CTL_U, CTL_Y = 0, 1, 2, [3, 4, 5]


# ---------------------------------------------------------------- SPEC 9 in Python

def splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & MASK
    z = x
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def uniform(seed: int, c: int) -> float:
    return ((splitmix64((splitmix64(seed) + c) & MASK) >> 11) + 0.5) * 2.0**-53


def normal(seed: int, c: int) -> float:
    return (math.sqrt(-2.0 * math.log(uniform(seed, (2 * c) & MASK)))
            * math.cos(2.0 * math.pi * uniform(seed, (2 * c + 1) & MASK)))


def draws(seed: int, k: int, n: int = NW) -> list[float]:
    """w of step k: normal(seed, k n + i), i < n."""
    k = int(k)
    return [normal(seed, (k * n + i) & MASK) for i in range(n)]


def _bits(value: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", value))[0]


def test_reference_is_the_published_splitmix64():
    """splitmix64 of the states 0 + g, 2 g, 3 g (g the golden gamma) are SplitMix64's first
    outputs for seed 0, as published with the algorithm."""
    gamma = 0x9E3779B97F4A7C15
    assert [splitmix64(i * gamma & MASK) for i in range(3)] == [
        0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]
    values = [uniform(s, c) for s in (0, 1, 2**53 - 1) for c in range(1000)]
    assert all(0.0 < u <= 1.0 for u in values)
    normals = np.array([normal(7, c) for c in range(20000)])
    assert abs(normals.mean()) < 0.03 and abs(normals.std() - 1.0) < 0.03


# ---------------------------------------------------------------- the C generator, bit for bit

_HARNESS = r"""
/* SPEC 9's generator as the FMU compiles it: engine.c of an FMU's sources/, included whole. */
#include <inttypes.h>
#include "engine.c"

int main(void)
{
    unsigned long long seed, counter;
    while (scanf("%llu %llu", &seed, &counter) == 2) {
        double u = noise_uniform(seed, counter), n = noise_normal(seed, counter);
        uint64_t ub, nb;
        memcpy(&ub, &u, sizeof ub);
        memcpy(&nb, &n, sizeof nb);
        printf("%016" PRIx64 " %016" PRIx64 " %016" PRIx64 "\n", splitmix64(seed), ub, nb);
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("noisy")
    toys = {"cs": fmu_toy.noisy("noisy_cs", "cs"), "me": fmu_toy.noisy("noisy_me", "me"),
            "controller": fmu_toy.noisy("noisy_ctl", "controller"),
            "relation": fmu_toy.noisy("noisy_rel", "me", relation=True),
            "wide": fmu_toy.wide_controller("noisy_wide", 60_000)}
    return {name: build_fmu(info, [function], out / f"{name}.fmu", step=STEP)
            for name, (info, function) in toys.items()}


@pytest.fixture(scope="module")
def harness(built, tmp_path_factory) -> Path:
    """The generator of engine.c, compiled with the FMU's own flags."""
    root = tmp_path_factory.mktemp("harness")
    with zipfile.ZipFile(built["cs"]) as archive:
        archive.extractall(root)
    sources = root / "sources"
    (sources / "harness.c").write_text(_HARNESS)
    program = root / "harness"
    for command in (["cc", *compile_flags(), "-c", "harness.c", "-o", "harness.o"],
                    ["cc", *compile_flags(bundle=True), "-c", "noisy_cs.c", "-o", "bundle.o"],
                    ["cc", "harness.o", "bundle.o", "-o", str(program), "-lm"]):
        done = subprocess.run(command, cwd=sources, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    return program


def test_c_generator_matches_spec_9_bit_for_bit(harness):
    """splitmix64, uniform and normal of C equal SPEC 9's to the last bit, on edge seeds and
    counters (2c and 2c + 1 wrap for c >= 2^63) and on random ones."""
    seeds = [0, 1, 2, 3, 12345, 2**32 - 1, 2**32, 2**53 - 1]
    counters = [0, 1, 2, 3, 59_999, 60_000, 2**31, 2**32 + 7, 2**53 - 1, 2**53 + 1, 10**14 * 60_000 + 5,
                2**62, 2**63 - 1, 2**63, 2**63 + 1, 2**64 - 2, 2**64 - 1]
    rng = random.Random(9)
    pairs = [(s, c) for s in seeds for c in counters]
    pairs += [(rng.randrange(2**53), rng.randrange(2**64)) for _ in range(2000)]
    pairs += [(rng.randrange(2**53), rng.randrange(10**6)) for _ in range(2000)]
    text = "".join(f"{s} {c}\n" for s, c in pairs)
    done = subprocess.run([str(harness)], input=text, capture_output=True, text=True, check=True)
    rows = [line.split() for line in done.stdout.splitlines()]
    assert len(rows) == len(pairs)
    for (s, c), (mix, u, n) in zip(pairs, rows):
        assert int(mix, 16) == splitmix64(s), (s, c)
        assert int(u, 16) == _bits(uniform(s, c)), (s, c)
        assert int(n, 16) == _bits(normal(s, c)), (s, c)


# ---------------------------------------------------------------- the contract in Python

def test_noise_fields_are_checked_in_python():
    for kind in ("cs", "me", "controller"):
        info, function = fmu_toy.noisy("toy", kind)
        check_info(info, STEP)
        check_function(info, function)
    info, function = fmu_toy.noisy("toy", "me")
    bad = [(dict(n_noise=-1), "n_noise = -1 is negative"),
           (dict(noise_seed=2), r"noise_seed = 2 is not -1 or a parameter index in \[0, 2\)"),
           (dict(noise_step=-2), "noise_step = -2 is not -1"),
           (dict(noise_seed=-1), "needs noise_seed"),
           (dict(noise_step=-1), "needs noise_step"),
           (dict(noise_step=0), "noise_seed and noise_step are the same parameter"),
           (dict(kind="cs", states=info.states), "noise_step must be -1, not 1")]
    for seed in (-1.0, 0.5, 2.0**53, math.inf):
        parameters = (dataclasses.replace(info.parameters[0], start=seed), info.parameters[1])
        bad.append((dict(parameters=parameters), r"must be an integer in \[0, 2\^53\)"))
    for step in (0.0, -0.1):
        parameters = (info.parameters[0], dataclasses.replace(info.parameters[1], start=step))
        bad.append((dict(parameters=parameters), "the noise step parameter 'h' must be > 0"))
    for change, message in bad:
        with pytest.raises(ValueError, match=message):
            check_info(dataclasses.replace(info, **change), STEP)
    # Without noise the seed and step indices are not needed, and w is no input.
    check_info(dataclasses.replace(info, n_noise=0, noise_seed=-1, noise_step=-1), STEP)
    with pytest.raises(ValueError, match=r"must be \(p, t, x, u\) -> \(dx, y, z\) for n_relations = 0, n_noise = 0"):
        check_function(dataclasses.replace(info, n_noise=0), function)
    with pytest.raises(ValueError, match=r"input w has shape \(3, 1\), expected \(4, 1\)"):
        check_function(dataclasses.replace(info, n_noise=4), function)
    relation, function = fmu_toy.noisy("toy", "me", relation=True)
    check_function(relation, function)  # (p, t, x, u, m, w) -> (dx, y, z, r)
    with pytest.raises(ValueError, match=r"must be \(p, t, x, u, w\) -> \(dx, y, z\)"):
        check_function(info, function)
    oscillator_info, oscillator = fmu_toy.oscillator("osc", "cs")
    with pytest.raises(ValueError, match=r"must be \(p, t, x, u, w\) -> \(dx, y, z\) for n_relations = 0, n_noise = 2"):
        check_function(dataclasses.replace(oscillator_info, n_noise=2, noise_seed=0), oscillator)


def test_config_h_carries_the_noise_macros():
    from gplc_sym.fmu.package import fmu_files

    for (info, function), expected in [(fmu_toy.noisy("toy", "me"), ("3", "0", "1")),
                                       (fmu_toy.noisy("toy", "cs"), ("3", "0", "-1")),
                                       (fmu_toy.oscillator("osc", "cs"), ("0", "-1", "-1"))]:
        config = fmu_files(info, [function], step=STEP)["sources/config.h"]
        found = tuple(next(line.split()[2] for line in config.splitlines() if line.startswith(f"#define {name} "))
                      for name in ("MODEL_NW", "MODEL_NOISE_SEED", "MODEL_NOISE_STEP"))
        assert found == expected


# ---------------------------------------------------------------- FMUs

def _instance(path: Path, cls):
    directory = fmpy.extract(str(path))
    description = fmpy.read_model_description(directory)
    interface = description.coSimulation or description.modelExchange
    fmu = cls(guid=description.guid, unzipDirectory=directory, modelIdentifier=interface.modelIdentifier,
              instanceName="noise")
    fmu.instantiate()
    return fmu, directory


@pytest.fixture
def loaded(built, request):
    """(name, class) -> an instantiated FMU, freed after the test."""
    opened = []

    def load(name, cls):
        fmu, directory = _instance(built[name], cls)
        opened.append((fmu, directory))
        return fmu

    yield load
    for fmu, directory in opened:
        fmu.freeInstance()
        shutil.rmtree(directory, ignore_errors=True)


def _start(fmu, parameters: dict[int, float] | None = None, start: float = 0.0) -> None:
    fmu_toy.start(fmu, parameters, start_time=start)


_fails = fmu_toy.fails


def _rk4_constant(x: float, h: float, w: float) -> float:
    """One RK4 step of x' = w, every stage seeing the same w, in the FMU's arithmetic."""
    return x + h / 6 * (w + 2 * w + 2 * w + w)


@pytest.mark.parametrize("start", [0.0, 3.7])
def test_cs_substep_k_sees_the_draws_of_step_k(loaded, start):
    """All four RK4 stages of substep k take w_k (x after one substep is h w_0[0]), substeps
    are counted from the start time, and outputs at a communication point are the draws of
    the substep that starts there."""
    slave = loaded("cs", FMU2Slave)
    _start(slave, {CS_SEED: SEED}, start)
    assert slave.getReal(CS_Y) == draws(SEED, 0)
    slave.doStep(start, STEP)
    assert slave.getReal([CS_X]) == [_rk4_constant(0.0, STEP, draws(SEED, 0)[0])]
    assert slave.getReal(CS_Y) == draws(SEED, 1)
    x, k, t = slave.getReal([CS_X])[0], 1, start + STEP
    for substeps in (3, 1, 4, 2):
        slave.doStep(t, substeps * STEP)
        for _ in range(substeps):
            x = _rk4_constant(x, STEP, draws(SEED, k)[0])
            k += 1
        t = start + k * STEP
        assert slave.getReal([CS_X]) == [x]
        assert slave.getReal(CS_Y) == draws(SEED, k)


def test_cs_under_fmpy_follows_the_reference(built):
    result = fmpy.simulate_fmu(str(built["cs"]), stop_time=1.0, output_interval=5 * STEP,
                               start_values={"seed": SEED})
    x, expected_x, expected_w = 0.0, [], []
    for k in range(101):
        if k % 5 == 0:
            expected_x.append(x)
            expected_w.append(draws(SEED, k))
        x = _rk4_constant(x, STEP, draws(SEED, k)[0])
    np.testing.assert_array_equal(result["x"], expected_x)
    np.testing.assert_array_equal(np.column_stack([result[f"w{i}"] for i in range(NW)]), expected_w)


def test_controller_follows_floor_of_t_over_h(loaded):
    """k = floor((t - t_start) / h + 1e-9) at the FMU's time, whatever the communication steps."""
    slave = loaded("controller", FMU2Slave)
    start, h = 1.0, 0.25
    _start(slave, {CTL_SEED: SEED, CTL_H: h}, start)
    t = start
    for dt in (0.1, 0.15, 0.3, 0.2, 0.25, 0.25, 1.0, 0.25):
        slave.setReal([CTL_U], [0.5])
        k = math.floor((t - start) / h + 1e-9)
        expected = draws(SEED, k)
        assert slave.getReal(CTL_Y) == [expected[0] + 0.5, *expected[1:]]
        slave.doStep(t, dt)
        t += dt
    assert math.floor((t - start) / h + 1e-9) == 10  # 2.5 s later: the sum of the steps landed on a boundary
    assert slave.getReal(CTL_Y)[1:] == draws(SEED, 10)[1:]


def test_times_within_the_fmus_tolerance_are_on_the_grid(loaded):
    """An importer's communication point may be off by 1e-9 relative (engine.c's TIME_TOL): at
    t = 1000 - 1e-7 s, 1e-6 steps of h = 0.1 early, the step is already 10,000, not 9,999;
    1e-5 s early it is not."""
    slave = loaded("controller", FMU2Slave)
    for early, k in [(1e-7, 10_000), (1e-5, 9_999)]:
        slave.reset()
        _start(slave, {CTL_SEED: SEED})
        slave.doStep(0.0, 1000.0 - early)
        assert slave.getReal(CTL_Y[1:]) == draws(SEED, k)[1:]


def test_controller_under_fmpy(built):
    result = fmpy.simulate_fmu(str(built["controller"]), stop_time=2.0, output_interval=0.02,
                               start_values={"seed": 5})
    k = np.floor(result["time"] / H + 1e-9).astype(int)
    assert list(np.unique(k)) == list(range(21))
    expected = np.array([draws(5, j) for j in k])
    np.testing.assert_array_equal(np.column_stack([result[f"w{i}"] for i in range(NW)]), expected)


def test_me_has_time_events_at_multiples_of_h(loaded):
    """k is latched: the right-hand side at the end of step k still takes w_k; an event at
    t_start + (k + 1) h moves it on, says the right-hand side jumped, and names the next."""
    model = loaded("me", FMU2Model)
    start, h = 0.5, 0.2
    _start(model, {ME_SEED: SEED, ME_H: h}, start)
    dx = (ctypes.c_double * 1)()

    def derivative() -> float:
        model.getDerivatives(dx, 1)
        return dx[0]

    # (newDiscreteStatesNeeded, terminate, nominalsChanged, valuesChanged, nextEventTimeDefined, nextEventTime)
    assert model.newDiscreteStates() == (False, False, False, False, True, start + h)
    model.enterContinuousTimeMode()
    for k in range(4):
        for t in (start + k * h + 0.3 * h, start + (k + 1) * h):
            model.setTime(t)
            assert derivative() == draws(SEED, k)[0]
            assert model.getReal(ME_Y) == draws(SEED, k)
        assert model.completedIntegratorStep() == (True, False)  # at the event time itself
        model.enterEventMode()
        assert model.newDiscreteStates() == (False, False, False, True, True, start + (k + 2) * h)
        assert model.newDiscreteStates() == (False, False, False, False, True, start + (k + 2) * h)
        assert derivative() == draws(SEED, k + 1)[0]
        model.enterContinuousTimeMode()
        model.setTime(start + (k + 1) * h + 0.1 * h)
        assert model.completedIntegratorStep() == (False, False)
    # An importer that steps past a time event is asked for one at once.
    model.setTime(start + 7.5 * h)
    assert derivative() == draws(SEED, 4)[0]
    assert model.completedIntegratorStep() == (True, False)
    model.enterEventMode()
    assert model.newDiscreteStates() == (False, False, False, True, True, start + 8 * h)
    assert derivative() == draws(SEED, 7)[0]


def test_me_under_fmpy_steps_through_the_draws(built):
    result = fmpy.simulate_fmu(str(built["me"]), stop_time=2.0, output_interval=0.05, solver="CVode",
                               relative_tolerance=1e-10, start_values={"seed": SEED})
    t = result["time"]
    events = t[1:][np.diff(t) == 0]
    np.testing.assert_allclose(events, H * np.arange(1, 21)[:len(events)], rtol=0, atol=1e-12)
    assert len(events) >= 19
    w = np.column_stack([result[f"w{i}"] for i in range(NW)])
    after = np.r_[False, np.diff(t) == 0]  # the sample after an event belongs to the new step
    k = np.where(after, np.round(t / H), np.ceil(t / H - 1e-9) - 1).astype(int)
    k[0] = 0
    np.testing.assert_array_equal(w, [draws(SEED, j) for j in k])
    x = np.cumsum([0.0] + [H * draws(SEED, j)[0] for j in range(20)])  # x at multiples of h
    np.testing.assert_allclose(result["x"][after], x[1:len(events) + 1], rtol=0, atol=1e-9)


def test_me_latches_relations_and_noise_steps_together(built):
    """x' = w[0] crosses 0 now and then: state events there, time events at multiples of h,
    and the latched relation x >= 0 follows the sign of x."""
    result = fmpy.simulate_fmu(str(built["relation"]), stop_time=4.0, output_interval=0.01, solver="CVode",
                               relative_tolerance=1e-10, start_values={"seed": 11, "h": 0.05})
    t, x, sign = result["time"], result["x"], result["sign"]
    events = t[1:][np.diff(t) == 0]
    on_grid = np.abs(events / 0.05 - np.round(events / 0.05)) < 1e-9
    assert on_grid.sum() >= 79 and (~on_grid).sum() >= 2, events  # time events and crossings
    clear = np.abs(x) > 1e-6
    np.testing.assert_array_equal(sign[clear], x[clear] > 0)
    assert sign.min() == 0.0 and sign.max() == 1.0


def test_bad_seeds_and_steps_are_refused(loaded, capsys):
    slave = loaded("controller", FMU2Slave)
    for value in (-1.0, 0.5, 2.0**53, 1e300):
        slave.reset()
        _fails(lambda: slave.setReal([CTL_SEED], [value]), capsys,
               f"parameter seed (vr 0) = {value:.17g} is the noise seed: it must be an integer in [0, 2^53)")
    for value in (0.0, -0.1):
        slave.reset()
        _fails(lambda: slave.setReal([CTL_H], [value]), capsys, f"parameter h (vr 1) = {value:.17g} must be > 0")
    slave.reset()
    _start(slave, {CTL_SEED: 2.0**53 - 1})
    assert slave.getReal(CTL_Y[1:]) == draws(2**53 - 1, 0)[1:]
    slave.reset()
    _start(slave, {CTL_H: 1e-300})
    slave.doStep(0.0, 1e-10)  # step 1e290 of h = 1e-300: beyond 2^62
    _fails(lambda: slave.getReal(CTL_Y), capsys, "outside [0, 2^62)")


def test_wide_noise_is_drawn_once_per_step(loaded):
    """60,000 draws per step (10,000 agents): right at the far end of w, and evaluations that
    stay in a step do not draw again."""
    slave = loaded("wide", FMU2Slave)
    n = 60_000
    _start(slave, {CTL_SEED: SEED})
    slave.doStep(0.0, 5 * H)
    assert slave.getReal([3, 4]) == [normal(SEED, 5 * n), normal(SEED, 5 * n + n - 1)]
    started = time.perf_counter()
    for i in range(1000):
        slave.setReal([2], [float(i)])
        assert slave.getReal([3])[0] == normal(SEED, 5 * n) + i
    assert time.perf_counter() - started < 0.5  # drawing 60,000 normals 1000 times takes seconds


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_noisy_runner_under_valgrind(built, tmp_path):
    """The draws' memory and the cache, under valgrind, without Python."""
    directory = fmpy.extract(str(built["cs"]))
    try:
        description = fmpy.read_model_description(directory)
        runner = build_runner(tmp_path)
        library = Path(directory) / "binaries" / "linux64" / "noisy_cs.so"
        result = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=3", "--quiet", str(runner),
                                 str(library), description.guid, "10", str(2 * STEP), f"{CS_X},{CS_Y[0]}",
                                 f"{CS_SEED}={SEED}"], capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr
        rows = np.loadtxt(result.stdout.splitlines()[1:], delimiter=",")
        np.testing.assert_array_equal(rows[:, 2], [draws(SEED, 2 * j)[0] for j in range(11)])
    finally:
        shutil.rmtree(directory, ignore_errors=True)
