"""Noise and model errors (SPEC 9): the counter-based generator, and the law on measured states."""


import numpy as np
import pytest

from gplc_sym.laws import law_of
from gplc_sym.noise import draws, normal, uniform
from gplc_sym.record import Samples
from gplc_sym.run import samples_for
from gplc_sym.scenario import load_scenario
from test_noise_draws import normal as normal_spec, splitmix64, uniform as uniform_spec

MASK = (1 << 64) - 1
SCENARIO = """
name = "noisy"
formulation = "{formulation}"
duration = 2.0
step = 0.01
output_interval = 0.05
[parameters]
mass = 2.0
buffer = 0.9
omega = 4.0
zeta = 1.0
max_speed = 1.5
{noise}
[[agents]]
position = [-3.0, 0.1]
velocity = [0.0, 0.0]
goal = [3.0, 0.0]
[[agents]]
position = [3.0, 0.0]
velocity = [0.0, 0.0]
goal = [-3.0, 0.0]
[[agents]]
position = [0.0, -3.0]
velocity = [0.0, 0.5]
"""


@pytest.mark.parametrize("seed", [0, 1, 7, 2 ** 32 + 5, 2 ** 53 - 1, MASK])
def test_generator_is_spec_9_to_the_bit(seed):
    counters = [0, 1, 2, 5, 1000, 2 ** 31 - 1, 2 ** 40 + 3, 2 ** 62]
    assert list(uniform(seed, counters)) == [uniform_spec(seed, c) for c in counters]
    assert list(normal(seed, counters)) == [normal_spec(seed, c) for c in counters]
    assert splitmix64(0) == 0xE220A8397B1DCDAF  # the reference value of splitmix64 with state 0


def test_draws_of_a_step_are_its_counters():
    k, n = 12345, 18
    assert list(draws(3, k, n)) == [normal_spec(3, k * n + i) for i in range(n)]
    sample = draws(0, 0, 60000)
    assert abs(sample.mean()) < 0.02 and abs(sample.std() - 1) < 0.02  # standard normal


def _scenario(tmp_path, noise: str, formulation: str = "norm-decentralized", mass: float = 2.0):
    path = tmp_path / "noisy.toml"
    path.write_text(SCENARIO.format(formulation=formulation, noise=noise).replace("mass = 2.0", f"mass = {mass}"))
    return load_scenario(path)


def _run(scenario, backend="python") -> Samples:
    return Samples.concatenate(samples_for(scenario, backend)[1])


@pytest.mark.parametrize("formulation", ["norm-centralized", "component-decentralized"])
def test_zero_noise_is_the_noiseless_law_bit_for_bit(tmp_path, formulation):
    quiet = _run(_scenario(tmp_path, "", formulation))
    zero = _run(_scenario(tmp_path, "force_noise = 0.0\nposition_noise = 0.0\nseed = 9", formulation))
    assert law_of(_scenario(tmp_path, "force_noise = 0.0", formulation)).seed is None
    for name in ("q", "qd", "control_force", "applied_force", "energy"):
        np.testing.assert_array_equal(getattr(zero, name), getattr(quiet, name), err_msg=name)


def test_the_law_sees_measured_states_and_the_plant_feels_the_disturbance(tmp_path):
    """Independent truth: the noiseless law evaluated by hand on p + e_p, v + e_v with model_mass,
    and the true acceleration (f_nav + d + f_c) / m, at the first sample."""
    noise = "force_noise = 0.4\nposition_noise = 0.05\nvelocity_noise = 0.02\nmodel_mass = 2.5\nseed = 11"
    scenario = _scenario(tmp_path, noise)
    law = law_of(scenario)
    run = _run(scenario)
    w = draws(11, 0, 18).reshape(3, 6)
    plain = law_of(_scenario(tmp_path, "", mass=2.5))  # the law as the controller believes it
    q = law.q0 + 0.05 * w[:, 2:4].ravel()
    qd = law.qd0 + 0.02 * w[:, 4:6].ravel()
    seen = plain.controller(q, qd, 0.0, plain.p)
    d = 0.4 * w[:, 0:2].ravel()
    np.testing.assert_allclose(run.control_force[0], seen.f_c, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(run.applied_force[0], seen.f + d, rtol=1e-12, atol=1e-12)
    step = law.controller(law.q0, law.qd0, 0.0, law.p, w.ravel())
    np.testing.assert_allclose(step.qdd, (seen.f + d + seen.f_c) / 2.0, rtol=1e-12, atol=1e-12)
    assert run.q.shape == (41, 6) and np.all(np.isfinite(run.q))


def test_different_seeds_draw_differently_and_a_seed_repeats(tmp_path):
    one = _run(_scenario(tmp_path, "force_noise = 0.3\nseed = 1"))
    again = _run(_scenario(tmp_path, "force_noise = 0.3\nseed = 1"))
    other = _run(_scenario(tmp_path, "force_noise = 0.3\nseed = 2"))
    np.testing.assert_array_equal(one.q, again.q)
    assert np.abs(one.q - other.q).max() > 1e-4


def test_python_and_the_fmus_draw_the_same_noise(tmp_path):
    """SPEC 9: every backend draws the same numbers; fmu-cs runs the same RK4 on them."""
    scenario = _scenario(tmp_path, "force_noise = 0.3\nposition_noise = 0.02\nvelocity_noise = 0.01\n"
                                   "model_mass = 2.2\nseed = 5")
    python, cs = _run(scenario), _run(scenario, "fmu-cs")
    for name in ("q", "qd", "control_force", "applied_force", "energy"):
        np.testing.assert_allclose(getattr(cs, name), getattr(python, name), rtol=0, atol=1e-9, err_msg=name)
    me = _run(scenario, "fmu-me")  # the same draws, integrated by CVODE with a time event per step
    assert np.abs(me.q - python.q).max() < 0.01  # measured 2e-3 m: RK4's error at step 0.01 s
    co = _run(scenario, "fmu-cosim")  # the controller draws at its sample times, the plant holds
    assert np.abs(co.q - python.q).max() < 0.2
    assert np.abs(python.applied_force - _run(_scenario(tmp_path, "", mass=2.0)).applied_force).max() > 0.1


def test_numpy_draws_are_the_c_library_bits():
    """The FMUs compute ln and cos with the C library: so must the Python side, to the bit."""
    counters = np.arange(20000, dtype=np.uint64)
    assert list(normal(3, counters)) == [normal_spec(3, int(c)) for c in counters]
