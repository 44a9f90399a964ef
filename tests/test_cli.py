"""Bad input at the command line: exit status 2, a message naming the key, no result file."""

import subprocess
import sys

import pytest

from gplc_sym.cli import main

from conftest import PAPER

GOOD = PAPER.read_text()

# (what is wrong, the scenario text, a word the message must contain)
BAD_SCENARIOS = [
    ("unknown top-level key", GOOD + "\ncolour = 'red'\n", "colour"),
    ("unknown parameter key", GOOD.replace("zeta = 0.5", "zeta = 0.5\nkappa = 1"), "kappa"),
    ("unknown agent key", GOOD.replace("velocity = [10.0, 0.0]", "velocity = [10.0, 0.0]\nspin = 1", 1), "spin"),
    ("wrong type", GOOD.replace("step = 0.005", 'step = "fast"'), "step"),
    ("bool as number", GOOD.replace("omega = 2.0", "omega = true"), "omega"),
    ("non-finite", GOOD.replace("zeta = 0.5", "zeta = nan"), "zeta"),
    ("infinite", GOOD.replace("duration = 4.0", "duration = inf"), "duration"),
    ("negative mass", GOOD.replace("mass = 10.0", "mass = -1.0"), "mass"),
    ("zero omega", GOOD.replace("omega = 2.0", "omega = 0.0"), "omega"),
    ("negative zeta", GOOD.replace("zeta = 0.5", "zeta = -0.5"), "zeta"),
    ("zero step", GOOD.replace("step = 0.005", "step = 0.0"), "step"),
    ("negative buffer", GOOD.replace("buffer = 6.0", "buffer = -6.0"), "buffer"),
    ("no agents", GOOD.split("[[agents]]")[0], "agents"),
    ("rectangle with norm", GOOD.replace("buffer = 6.0", "buffer = [6.0, 3.0]").replace(
        '"component-centralized"', '"norm-centralized"'), "buffer"),
    ("position of one number", GOOD.replace("position = [-10.0, 0.0]", "position = [-10.0]"), "position"),
    ("bad formulation", GOOD.replace('"component-centralized"', '"sideways"'), "formulation"),
    ("bad TOML", GOOD.replace("step = 0.005", "step = = 0.005"), "bad.toml"),
]


@pytest.mark.parametrize("what,text,key", BAD_SCENARIOS, ids=[b[0] for b in BAD_SCENARIOS])
def test_bad_scenario_exits_2_names_key_writes_nothing(tmp_path, capsys, what, text, key):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(text)
    out = tmp_path / "run.h5"
    assert main(["simulate", str(scenario), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert key in err and "bad.toml" in err
    assert not out.exists()


@pytest.mark.parametrize("args,key", [
    (["--set", "zeta=-1"], "zeta"),
    (["--set", "agents=1"], "agents"),
    (["--set", "warp=9"], "warp"),
    (["--set", "omega"], "omega"),
    (["--formulation", "7"], "formulation"),
    (["--backend", "gpu"], "backend"),
])
def test_bad_options_exit_2(tmp_path, capsys, args, key):
    out = tmp_path / "run.h5"
    assert main(["simulate", str(PAPER), "--out", str(out), *args]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()


def test_missing_scenario_file(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nowhere.toml"), "--out", str(tmp_path / "r.h5")]) == 2
    assert "nowhere.toml" in capsys.readouterr().err


def test_existing_result_is_not_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "mine.h5"
    out.write_bytes(b"user data")
    assert main(["simulate", str(PAPER), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_bytes() == b"user data"
    assert main(["simulate", str(PAPER), "--out", str(out), "--force", "--set", "duration=0.5"]) == 0
    assert out.read_bytes() != b"user data"


@pytest.mark.parametrize("args", [
    ["analyze", "--formulation", "2", "--zeta", "0"],
    ["analyze", "--formulation", "2", "--zeta", "0.5", "--min-distance", "13"],
    ["analyze", "--formulation", "9", "--zeta", "0.5"],
    ["analyze", "--zeta", "0.5"],
    ["frobnicate"],
])
def test_bad_analyze_exits_2(capsys, args):
    assert main(args) == 2
    assert capsys.readouterr().err


def test_console_script_runs(tmp_path):
    """The installed `gplc` entry point, as a user types it."""
    out = tmp_path / "r.h5"
    done = subprocess.run([sys.executable, "-m", "gplc_sym.cli", "simulate", str(PAPER), "--out", str(out),
                           "--set", "duration=1"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert out.exists() and "backend python" in done.stdout
