"""Bad input at the command line: exit status 2, a message naming the key, no result file."""

import io
import subprocess
import sys

import pytest

from gplc_sym.cli import main
from gplc_sym.progress import progress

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


# -- messages: one prefix, no traceback; --version; help shows defaults --------------------

def test_usage_error_has_one_prefix(capsys):
    assert main(["simulate", str(PAPER), "--backend", "gpu"]) == 2
    err = capsys.readouterr().err
    assert "gplc simulate: error: argument --backend" in err
    assert err.count("error:") == 1 and "gplc: error: gplc" not in err


def test_scenario_error_names_the_command(tmp_path, capsys):
    assert main(["simulate", str(PAPER), "--set", "zeta=-1", "--out", str(tmp_path / "r.h5")]) == 2
    assert capsys.readouterr().err.startswith(f"gplc simulate: error: {PAPER}: parameters.zeta")


def test_version(capsys):
    from gplc_sym import __version__
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"gplc {__version__}"


def test_help_exits_0(capsys):
    assert main(["--help"]) == 0
    assert "simulate" in capsys.readouterr().out


def test_analyze_help_shows_every_default(capsys):
    assert main(["analyze", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    for text in ("--formulation FORMULATION formulation, a name or 1-4 (required, no default)",
                 "(required, no default)", "(default: 10.0, the paper's)", "(default: 6.0, the paper's)",
                 "(default: the buffer r)", "(default: text)"):
        assert text in out, text


def test_paper_help_shows_the_real_default_backend(capsys):
    from gplc_sym.paper import DEFAULT_BACKEND
    assert main(["paper", "--help"]) == 0
    assert f"(default: {DEFAULT_BACKEND})" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("args, option", [
    (["--zeta", "1e308"], "--zeta 1e+308"),
    (["--zeta", "0.5", "--speed", "1e308"], "--speed 1e+308"),
    (["--zeta", "0.5", "--buffer", "1e200"], "--buffer 1e+200"),
    (["--zeta", "0.5", "--buffer", "1e-200"], "--buffer 1e-200"),
    (["--zeta", "1e309"], "--zeta"),
    (["--zeta", "nan"], "--zeta"),
    (["--zeta", "0.5", "--min-distance", "inf"], "--min-distance"),
    (["--zeta", "0.5", "--min-distance", "-1"], "--min-distance"),
    (["--zeta", "0.5", "--min-distance", "12"], "--min-distance"),
])
def test_analyze_non_finite_result_is_bad_input_naming_the_option(capsys, args, option):
    assert main(["analyze", "--formulation", "1", *args]) == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err and "gplc analyze: error:" in err


def test_analyze_extreme_but_finite_values_print(capsys):
    assert main(["analyze", "--formulation", "2", "--zeta", "1e200", "--json"]) == 0
    import json
    result = json.loads(capsys.readouterr().out)
    assert result["omega_crit"] > 0 and result["overshoot_factor"] == pytest.approx(0.5e-200)


@pytest.mark.parametrize("sets, key", [
    (["duration=1e308", "step=1e-300"], "duration"),
    (["duration=1e7"], "duration"),
    (["name=../escape"], "name"),
    (["name=.hidden"], "name"),
    (["name=" + "n" * 300], "name"),
])
def test_bad_name_and_sample_counts_exit_2(tmp_path, monkeypatch, capsys, sets, key):
    monkeypatch.chdir(tmp_path)
    args = ["simulate", str(PAPER)]
    for text in sets:
        args += ["--set", text]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_default_output_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(PAPER), "--set", "duration=0.1", "--formulation", "3"]) == 0
    assert (tmp_path / "headon_component-decentralized_python.h5").is_file()


def test_output_that_is_a_folder_is_bad_input(tmp_path, capsys):
    assert main(["simulate", str(PAPER), "--out", str(tmp_path), "--force"]) == 2
    assert "folder" in capsys.readouterr().err


def test_failure_is_exit_1_without_traceback_unless_debug(tmp_path, monkeypatch, capsys):
    import gplc_sym.run

    def broken(*args, **kwargs):
        raise RuntimeError("boom")
    monkeypatch.setattr(gplc_sym.run, "run_scenario", broken)
    args = ["simulate", str(PAPER), "--out", str(tmp_path / "r.h5")]
    monkeypatch.delenv("GPLC_DEBUG", raising=False)
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "gplc simulate: failed: RuntimeError: boom" in err and "Traceback" not in err
    monkeypatch.setenv("GPLC_DEBUG", "1")
    assert main(args) == 1
    assert "Traceback" in capsys.readouterr().err


# -- gplc plot ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot") / "short.h5"
    assert main(["simulate", str(PAPER), "--out", str(out), "--set", "duration=0.5", "--set",
                 "output_interval=0.05"]) == 0
    return out


MAGIC = {".png": b"\x89PNG", ".svg": b"<?xml", ".pdf": b"%PDF", ".gif": b"GIF8"}


@pytest.mark.parametrize("suffix", [".png", ".svg", ".pdf", ".gif", ".PNG"])
def test_plot_writes_each_figure_type(tmp_path, capsys, run_file, suffix):
    out = tmp_path / f"figure{suffix}"
    assert main(["plot", str(run_file), "--out", str(out)]) == 0
    assert out.read_bytes().startswith(MAGIC[suffix.lower()])
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temporary left behind


def test_plot_of_several_runs(tmp_path, run_file):
    assert main(["plot", str(run_file), str(run_file), "--out", str(tmp_path / "two.svg")]) == 0


@pytest.mark.parametrize("name", ["figure.jpg", "figure", "figure.h5", "figure.png.txt"])
def test_plot_unknown_suffix_is_bad_input(tmp_path, capsys, run_file, name):
    assert main(["plot", str(run_file), "--out", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and ".png" in err
    assert not (tmp_path / name).exists()


def test_plot_out_naming_a_folder_is_bad_input(tmp_path, capsys, run_file):
    folder = tmp_path / "figs.png"
    folder.mkdir()
    assert main(["plot", str(run_file), "--out", str(folder)]) == 2
    assert main(["plot", str(run_file), "--out", str(tmp_path / "new") + "/"]) == 2
    assert "folder" in capsys.readouterr().err
    assert list(folder.iterdir()) == []


def test_plot_gif_animates_one_run_only(tmp_path, capsys, run_file):
    assert main(["plot", str(run_file), str(run_file), "--out", str(tmp_path / "a.gif")]) == 2
    assert "one run" in capsys.readouterr().err


def test_plot_does_not_replace_without_force(tmp_path, capsys, run_file):
    out = tmp_path / "figure.png"
    out.write_bytes(b"mine")
    assert main(["plot", str(run_file), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_bytes() == b"mine"
    assert main(["plot", str(run_file), "--out", str(out), "--force"]) == 0
    assert out.read_bytes().startswith(MAGIC[".png"])


def test_plot_keeps_the_old_figure_when_drawing_fails(tmp_path, monkeypatch, capsys, run_file):
    import gplc_sym.plots

    def broken(runs, out):
        out.write_bytes(b"half")
        raise RuntimeError("drawing failed")
    monkeypatch.setattr(gplc_sym.plots, "runs_figure", broken)
    out = tmp_path / "figure.png"
    out.write_bytes(b"mine")
    assert main(["plot", str(run_file), "--out", str(out), "--force"]) == 1
    assert out.read_bytes() == b"mine" and sorted(p.name for p in tmp_path.iterdir()) == ["figure.png"]


@pytest.mark.parametrize("content", [None, b"not hdf5"])
def test_plot_of_a_missing_or_foreign_file_is_bad_input(tmp_path, capsys, content):
    run = tmp_path / "run.h5"
    if content is not None:
        run.write_bytes(content)
    assert main(["plot", str(run), "--out", str(tmp_path / "f.png")]) == 2
    assert "run.h5" in capsys.readouterr().err
    assert not (tmp_path / "f.png").exists()


# -- progress: a bar on a terminal, plain lines elsewhere ----------------------------------

class Clock:
    """A clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_lines_when_not_a_terminal():
    stream, clock = io.StringIO(), Clock()
    with progress(4.0, "headon (python)", "s", stream=stream, interval=5.0, clock=clock) as p:
        for k in range(1, 9):
            clock.now += 2.0
            p.set(0.5 * k)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "headon (python): started, 0/4 s"
    assert lines[1] == "headon (python): 1.5/4 s (38%), 6.0 s elapsed, ETA 10 s"  # after 5 s, not before
    assert lines[-1] == "headon (python): done, 4/4 s in 16 s"
    assert len(lines) == 4  # start, one line per 5 s (at 6 and 12 s), end
    assert "\r" not in stream.getvalue() and "\x1b" not in stream.getvalue()


def test_progress_counts_increments_and_says_when_stopped():
    stream, clock = io.StringIO(), Clock()
    with pytest.raises(RuntimeError):
        with progress(310, "sweep", "runs", stream=stream, interval=0.0, clock=clock) as p:
            clock.now += 90
            p.update()
            p.update(30)
            raise RuntimeError
    lines = stream.getvalue().splitlines()
    assert lines[1] == "sweep: 1/310 runs (0%), 1 min 30 s elapsed, ETA 7 h 43 min"
    assert lines[-1] == "sweep: stopped at 31/310 runs after 1 min 30 s"


def test_progress_of_an_indeterminate_phase():
    stream, clock = io.StringIO(), Clock()
    with progress(None, "building FMU gplc_x_cs", stream=stream, clock=clock):
        clock.now += 1.25
    assert stream.getvalue() == "building FMU gplc_x_cs: started\nbuilding FMU gplc_x_cs: done in 1.2 s\n"


def test_progress_goes_to_stderr_by_default(capsys):
    with progress(3, "work", "items", interval=0.0) as p:
        p.update(3)
    captured = capsys.readouterr()
    assert captured.out == "" and "work: done, 3/3 items" in captured.err
    assert "\r" not in captured.err and "\x1b" not in captured.err


def test_progress_disabled_says_nothing(capsys):
    with progress(3, "work", enabled=False) as p:
        p.update(3)
        p.set(1)
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("total, unit", [(4.0, "s"), (None, ""), (None, "blocks")])
def test_progress_bar_on_a_terminal(total, unit):
    stream = Terminal()
    with progress(total, "headon (fmu-cs)", unit, stream=stream) as p:
        p.update(2.0)
    text = stream.getvalue()
    assert "headon (fmu-cs)" in text and "\r" in text  # drawn in place
    assert text.endswith("\r") and text.split("\r")[-2].strip() == ""  # and cleared at the end


def test_progress_close_twice_is_harmless():
    stream = io.StringIO()
    p = progress(1, "once", stream=stream)
    p.close()
    p.close()
    assert stream.getvalue().count("done") == 1


def test_simulate_progress_in_a_log_has_no_control_characters(tmp_path, capsys):
    assert main(["simulate", str(PAPER), "--out", str(tmp_path / "r.h5"), "--set", "duration=0.5"]) == 0
    err = capsys.readouterr().err
    assert "headon" in err and "done" in err
    assert "\r" not in err and "\x1b" not in err
