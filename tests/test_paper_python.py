"""Section 4 of the paper with `gplc simulate --backend python`, and the analytic table."""

import json

import numpy as np
import pytest

from gplc_sym.analysis import select
from gplc_sym.cli import main

from conftest import FORMULATIONS

PAPER_TABLE = {  # SPEC 3 headline numbers: (omega_crit, omega_min)
    ("norm-centralized", 0.5): (1.821, 2.428),
    ("component-centralized", 0.5): (0.911, 1.821),
    ("norm-centralized", 1.1): (1.149, 1.533),
    ("component-centralized", 1.1): (0.575, 1.149),
}


def kinetic(run):
    return 0.5 * 10.0 * (run.velocity ** 2).sum(axis=(1, 2))


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("zeta", [0.5, 1.1])
def test_paper_case(simulate, formulation, zeta):
    run = simulate("--backend", "python", "--formulation", formulation, "--set", f"zeta={zeta}")
    assert run.attrs["backend"] == "python" and run.attrs["formulation"] == formulation
    assert run.time[-1] == pytest.approx(4.0) and len(run.time) == 801
    onset = run.time[np.argmax(run.active_count > 0)]
    assert onset == pytest.approx(0.4, abs=1e-9)              # (10 - 6) / 10 s, in every formulation
    assert np.all(run.control_force[run.time < 0.4 - 1e-9] == 0)
    y_start_left = run.position[-1, 0, 1]
    if formulation.startswith("norm"):
        assert np.abs(run.position[..., 1]).max() < 1e-12   # collinear push: never leaves the x axis
    else:
        assert y_start_left < -1.0 and run.position[-1, 1, 1] > 1.0   # both turn to their right
    assert run.energy[-1] < -100.0                             # control forces dissipate
    # work-energy theorem: the integrated control work equals the kinetic energy change (to the
    # RK4 error across the switching instants, where the control is discontinuous)
    assert run.energy[-1] == pytest.approx(kinetic(run)[-1] - kinetic(run)[0], rel=1e-4)


@pytest.mark.parametrize("key", PAPER_TABLE)
def test_analytic_table(capsys, key):
    formulation, zeta = key
    assert main(["analyze", "--formulation", formulation, "--zeta", str(zeta), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["formulation"] == formulation and out["zeta"] == zeta
    assert out["omega_crit"] == pytest.approx(PAPER_TABLE[key][0], abs=1e-3)
    assert out["omega_min"] == pytest.approx(PAPER_TABLE[key][1], abs=1e-3)


def test_analyze_aliases_and_decentralized_share_the_table(capsys):
    assert main(["analyze", "--formulation", "3", "--zeta", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["formulation"] == "component-decentralized"
    assert out["omega_min"] == pytest.approx(1.821, abs=1e-3)


def approach_distance(run, formulation):
    dp = run.position[:, 0] - run.position[:, 1]
    return np.linalg.norm(dp, axis=1) if formulation.startswith("norm") else np.abs(dp[:, 0])


@pytest.mark.parametrize("formulation", FORMULATIONS[:3])
@pytest.mark.parametrize("zeta", [0.5, 1.1])
def test_omega_crit_and_omega_min(simulate, formulation, zeta):
    sel = select(formulation, zeta)
    crit = simulate("--formulation", formulation, "--set", f"zeta={zeta}", "--set", f"omega={sel.omega_crit}", name="crit.h5")
    assert approach_distance(crit, formulation).min() < 0.5
    low = simulate("--formulation", formulation, "--set", f"zeta={zeta}", "--set", f"omega={sel.omega_min}", name="min.h5")
    assert approach_distance(low, formulation).min() == pytest.approx(6.0, abs=0.05)


def test_formulations_2_and_3_agree_in_the_symmetric_case(simulate):
    f2 = simulate("--formulation", "2", name="f2.h5")
    f3 = simulate("--formulation", "3", name="f3.h5")
    assert np.abs(f2.position - f3.position).max() < 1e-12
    assert np.abs(f2.energy - f3.energy).max() < 1e-9
    # F3's row for agent a is dg/dp_a - dg/dp_b = 2 dg/dp_a: each agent's copy carries half of
    # F2's multiplier, so A^T lambda, the force, is the same (README, "Formulations 2 and 3")
    for k, name in enumerate(f2.constraint_names):
        active = np.abs(f2.constraint_multiplier[:, k]) > 1e-9
        assert active.any(), name
        for agent in (0, 1):
            copy = f3.constraint_multiplier[:, f3.constraint_names.index(f"{name}@{agent}")]
            np.testing.assert_allclose(copy[active], 0.5 * f2.constraint_multiplier[active, k], rtol=1e-9)
    np.testing.assert_allclose(f3.control_force, f2.control_force, rtol=0, atol=1e-9)


def test_formulations_2_and_3_differ_with_unequal_masses(tmp_path, simulate):
    scenario = tmp_path / "unequal.toml"
    scenario.write_text("""
name = "unequal"
formulation = "component-centralized"
duration = 4.0
step = 0.005
[parameters]
mass = 10.0
buffer = 6.0
omega = 2.0
zeta = 0.5
[[agents]]
position = [-10.0, 0.0]
velocity = [10.0, 0.0]
mass = 30.0
[[agents]]
position = [10.0, 0.0]
velocity = [-10.0, 0.0]
""")
    f2 = simulate("--formulation", "2", scenario=scenario, name="f2.h5")
    f3 = simulate("--formulation", "3", scenario=scenario, name="f3.h5")
    # F2 shares the push by mass (momentum conserved); F3 gives each agent the same acceleration
    momentum = lambda r: (r.velocity * np.array([30.0, 10.0])[None, :, None]).sum(axis=1)
    np.testing.assert_allclose(momentum(f2), momentum(f2)[:1].repeat(len(f2.time), 0), atol=1e-9)
    accel = np.diff(f3.velocity, axis=0)
    np.testing.assert_allclose(accel[:, 0], -accel[:, 1], atol=1e-9)
    assert np.abs(f2.position - f3.position).max() > 1.0
