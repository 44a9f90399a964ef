"""generated/: the committed C regenerates byte for byte, compiles strictly, and computes what
the CasADi Function computes."""

import subprocess

import casadi as ca
import numpy as np
import pytest

from gplc_sym.fmu.package import compile_flags
from gplc_sym.fmu.products import GENERATED, paper_generated_files
from gplc_sym.formulations import build_controller, system_name

from conftest import FORMULATIONS

EXPECTED = paper_generated_files()


def test_generated_sources_regenerate_byte_for_byte():
    committed = {str(p.relative_to(GENERATED)): p.read_bytes() for p in GENERATED.rglob("*") if p.is_file()}
    assert sorted(committed) == sorted(EXPECTED), "generated/ has missing or extra files; run python -m gplc_sym.fmu.products"
    for path, text in EXPECTED.items():
        assert committed[path] == text.encode("utf-8"), f"generated/{path} differs from what the toolchain emits"


def test_every_bundle_names_its_generator():
    for path, text in EXPECTED.items():
        if path.endswith((".c", ".h")):
            assert f"CasADi {ca.__version__}" in text[:600] and "gplc-sym" in text[:600], path


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_kkt_step_c_compiles_strictly_and_matches_casadi(tmp_path, formulation):
    name = system_name(formulation, 2)
    source = GENERATED / name / f"{name}_kkt_step.c"
    library = tmp_path / f"{name}.so"
    flags = [f for f in compile_flags(bundle=True) if f != "-fvisibility=hidden"]  # casadi.external needs the symbols
    cmd = ["cc", *flags, "-shared", "-o", str(library), str(source), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    compiled = ca.external(f"{name}_kkt_step", str(library))
    controller = build_controller(formulation, 2)
    rng = np.random.default_rng(5)
    p = controller.system.parameter_vector()
    for _ in range(20):
        q, qd = rng.uniform(-8, 8, 4), rng.normal(size=4) * 10
        for a, b in zip(controller.step(q, qd, 0.0, p), compiled(q, qd, 0.0, p)):
            np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-13, atol=1e-12)
