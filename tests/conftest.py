"""Shared fixtures: the paper's scenario and a runner for the `gplc` command line."""

from pathlib import Path

import pytest

from gplc_sym.cli import main
from gplc_sym.results import read_run

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "paper" / "headon.toml"
FORMULATIONS = ["norm-centralized", "component-centralized", "component-decentralized", "norm-decentralized"]


@pytest.fixture(scope="session", autouse=True)
def fmu_cache(tmp_path_factory):
    """Every FMU the tests build goes to a fresh cache: no result depends on (or lands in) the
    user's ~/.cache, in particular not on an FMU built from an older wrapper."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("xdg-cache")))
        yield


@pytest.fixture
def simulate(tmp_path):
    """Run `gplc simulate` in-process and return the result file, read back."""
    def run(*args, scenario=PAPER, name="run.h5"):
        out = tmp_path / name
        code = main(["simulate", str(scenario), "--out", str(out), *args])
        assert code == 0, f"gplc simulate {args} exited {code}"
        return read_run(out)
    return run
