"""`gplc sweep` (SPEC 9) on Dask: summary rows equal single runs, failures are rows, re-runs skip
what is done, kept run files, bad sweep files, an existing cluster through --scheduler; and the
paper's omega x zeta map on the same engine."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from gplc_sym import sweep as S
from gplc_sym.cli import main
from gplc_sym.metrics import metrics_of
from gplc_sym.results import read_run

from conftest import PAPER

GRID = {"omega": [1.5, 2.5], "zeta": [0.5, 1.1]}
SEEDS = 2


def scenario_text() -> str:
    """The paper case, 1 s (past the closest approach) and with a disturbance, so seeds matter."""
    text = PAPER.read_text().replace("duration = 4.0", "duration = 1.0", 1)
    assert "zeta = 0.5\n" in text
    return text.replace("zeta = 0.5\n", "zeta = 0.5\nforce_noise = 20.0\n", 1)


def sweep_text(grid: dict, seeds: int | None = SEEDS, keep_runs: bool = False, extra: str = "") -> str:
    lines = ['scenario = "headon.toml"', 'backend = "python"', f"keep_runs = {str(keep_runs).lower()}", extra, "[grid]"]
    lines += [f"{key} = {json.dumps(values)}" for key, values in grid.items()]
    if seeds:
        lines += ["[random]", f"seeds = {seeds}"]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep")
    (path / "headon.toml").write_text(scenario_text())
    (path / "sweep.toml").write_text(sweep_text(GRID))
    return path


def sweep(capsys, folder, name: str, out, *options) -> tuple[int, str, str]:
    code = main(["sweep", str(folder / name), "--out", str(out), *options])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def local(folder):
    """The sweep on a local cluster of 2 workers, once for the module."""
    out = folder / "local"
    assert main(["sweep", str(folder / "sweep.toml"), "--out", str(out), "--workers", "2"]) == 0
    return out


def by_run(out) -> dict[str, dict]:
    return {row["run"]: row for row in S.read_summary(out / "summary.h5")}


def test_rows_equal_single_runs(local, folder, tmp_path, capsys):
    rows = by_run(local)
    assert len(rows) == 2 * 2 * SEEDS
    for omega in GRID["omega"]:
        for zeta in GRID["zeta"]:
            for seed in range(SEEDS):
                row = rows[f"omega={omega}_zeta={zeta}_seed={seed}"]
                assert row["status"] == "ok" and row["message"] == "" and row["elapsed"] > 0
                assert row["grid"] == {"omega": omega, "zeta": zeta} and row["seed"] == seed
                run = tmp_path / f"{omega}_{zeta}_{seed}.h5"
                assert main(["simulate", str(folder / "headon.toml"), "--set", f"omega={omega}", "--set",
                             f"zeta={zeta}", "--set", f"seed={seed}", "--out", str(run)]) == 0
                capsys.readouterr()
                assert main(["metrics", str(run), "--json"]) == 0
                assert row["metrics"] == json.loads(capsys.readouterr().out)  # every measure, exactly
    distances = {run: row["metrics"]["min_distance"] for run, row in rows.items()}
    assert distances["omega=1.5_zeta=0.5_seed=0"] != distances["omega=1.5_zeta=0.5_seed=1"]  # the seed is used


def test_summary_layout(local):
    """Datasets cut to the committed rows when the writer closes."""
    with h5py.File(local / "summary.h5", "r") as f:
        assert f.attrs["format"] == "gplc-sweep" and f.attrs["format_version"] == 1 and f.attrs["rows"] == 8
        assert json.loads(f.attrs["grid_keys"]) == ["omega", "zeta"] and f.attrs["seeds"] == SEEDS
        assert f["grid/omega"].dtype == np.float64 and f["seed"].dtype == np.int64
        assert f["measures/arrival_time"].shape == (8, 2)
        assert np.isnan(f["measures/makespan"][:]).all()  # null: no goals
        assert f["measures/collisions"].attrs["null"] == -1 and f["measures/min_distance"].attrs["unit"] == "m"
        assert {f[name].shape for name in ("run", "status", "message", "elapsed")} == {(8,)}


def test_rerun_skips_what_is_done(local, folder, capsys):
    before = by_run(local)
    code, out, _ = sweep(capsys, folder, "sweep.toml", local, "--workers", "2")
    assert code == 0 and "nothing to run, all 8 runs are in the summary" in out
    (folder / "more.toml").write_text(sweep_text({"omega": GRID["omega"], "zeta": [*GRID["zeta"], 0.8]}))
    code, out, _ = sweep(capsys, folder, "more.toml", local, "--workers", "2")
    assert code == 0 and ": 4 runs (4 ok, 0 failed)" in out and "8 already in the summary" in out
    after = by_run(local)
    assert len(after) == 12 and all(after[run] == row for run, row in before.items())  # old rows untouched
    assert {row["grid"]["zeta"] for run, row in after.items() if run not in before} == {0.8}


def test_failed_run_is_a_row_and_kept_runs_are_files(folder, capsys):
    """omega = 1e200 passes the scenario's checks but overflows at the onset: a run-time failure."""
    (folder / "fails.toml").write_text(sweep_text({"omega": [2.0, 1e200], "zeta": [0.5]}, seeds=None, keep_runs=True))
    out = folder / "fails"
    code, stdout, stderr = sweep(capsys, folder, "fails.toml", out, "--workers", "2")
    assert code == 0 and "(1 ok, 1 failed)" in stdout and "1 of 2 runs failed" in stderr
    rows = by_run(out)
    failed, ok = rows["omega=1e+200_zeta=0.5"], rows["omega=2.0_zeta=0.5"]
    assert failed["status"] == "error" and "non-finite" in failed["message"] and failed["metrics"] is None
    with h5py.File(out / "summary.h5", "r") as f:
        index = list(f["run"].asstr()[:]).index(failed["run"])
        assert np.isnan(f["measures/min_distance"][index]) and f["measures/collisions"][index] == -1
    assert ok["status"] == "ok" and ok["seed"] == 0
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["omega=2.0_zeta=0.5.h5"]  # no file of a failed run
    run = read_run(out / "runs" / "omega=2.0_zeta=0.5.h5")
    assert run.attrs["complete"] is True and metrics_of(run) == ok["metrics"]
    stamp = (out / "runs" / "omega=2.0_zeta=0.5.h5").stat().st_mtime_ns
    code, stdout, _ = sweep(capsys, folder, "fails.toml", out, "--workers", "2")
    assert code == 0 and "nothing to run" in stdout  # neither run again, the failed one included
    assert (out / "runs" / "omega=2.0_zeta=0.5.h5").stat().st_mtime_ns == stamp


BAD_SWEEPS = [
    ('scenario = "headon.toml"\ncolour = 1\n', "colour"),
    ('backend = "python"\n', "scenario"),
    ('scenario = "missing.toml"\n', "missing.toml"),
    ('scenario = "headon.toml"\nbackend = "fmu-xx"\n', "fmu-xx"),
    ('scenario = "headon.toml"\nkeep_runs = "yes"\n', "keep_runs"),
    ('scenario = "headon.toml"\n[grid]\nomega = 2.0\n', "grid.omega"),
    ('scenario = "headon.toml"\n[grid]\nomega = []\n', "grid.omega"),
    ('scenario = "headon.toml"\n[grid]\nomega = [1.0, 1.0]\n', "grid.omega"),
    ('scenario = "headon.toml"\n[grid]\nomegaa = [1.0]\n', "omegaa"),
    ('scenario = "headon.toml"\n[grid]\nomega = [1.0]\nzeta = [0.5, -1.0]\n', "zeta = -1.0"),
    ('scenario = "headon.toml"\n[grid]\nformulation = ["component-centralized", "five"]\n', "five"),
    ('scenario = "headon.toml"\n[random]\nseeds = 0\n', "random.seeds"),
    ('scenario = "headon.toml"\n[random]\nruns = 3\n', "random.runs"),
    ('scenario = "headon.toml"\n[grid]\nseed = [1, 2]\n[random]\nseeds = 2\n', "grid.seed"),
    ('scenario = "headon.toml"\n[grid\n', "invalid TOML"),
]


@pytest.mark.parametrize("text, named", BAD_SWEEPS)
def test_bad_sweep_files_exit_2(folder, tmp_path, capsys, text, named):
    path = folder / f"bad_{abs(hash(text))}.toml"
    path.write_text(text)
    code = main(["sweep", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and str(path) in err and named in err, err
    assert not (tmp_path / "out").exists()  # found before anything is written


def test_bad_options_and_folders_exit_2(folder, local, tmp_path, capsys, monkeypatch):
    path = str(folder / "sweep.toml")
    assert main(["sweep", path, "--workers", "0", "--out", str(tmp_path / "a")]) == 2
    assert "--workers 0" in capsys.readouterr().err
    assert main(["sweep", path, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "a")]) == 2
    (tmp_path / "file").write_text("")
    assert main(["sweep", path, "--out", str(tmp_path / "file")]) == 2
    assert "not a folder" in capsys.readouterr().err
    (folder / "other.toml").write_text(sweep_text({"omega": [1.5]}))  # other grid keys than local's summary
    assert main(["sweep", str(folder / "other.toml"), "--out", str(local)]) == 2
    assert "grid keys" in capsys.readouterr().err
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "summary.h5").write_text("not hdf5")
    assert main(["sweep", path, "--out", str(tmp_path / "b")]) == 2
    monkeypatch.setattr(S, "CONNECT_TIMEOUT", 1.0)
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    assert main(["sweep", path, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "c")]) == 2
    assert f"127.0.0.1:{port}" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()


def _group_alive(group: int) -> bool:
    try:
        os.killpg(group, 0)
        return True
    except ProcessLookupError:
        return False


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.fixture
def scheduler(tmp_path, request):
    """A Dask scheduler and one worker, each its own process (group) on 127.0.0.1, stopped at the end."""
    file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    request.addfinalizer(log.close)

    def start(*args: str) -> subprocess.Popen:
        process = subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=tmp_path, stdout=log,
                                   stderr=subprocess.STDOUT, start_new_session=True)
        request.addfinalizer(lambda: _stop(process))
        return process

    start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(file))
    deadline = time.monotonic() + 60
    while not (file.exists() and file.stat().st_size):
        assert time.monotonic() < deadline, (tmp_path / "dask.log").read_text()
        time.sleep(0.1)
    time.sleep(0.2)  # the file is written in one go, but give the writer a moment to close it
    start("worker", "--scheduler-file", str(file), "--nworkers", "1", "--nthreads", "1", "--no-dashboard")
    address = json.loads(file.read_text())["address"]
    from distributed import Client
    with Client(address, timeout=30) as client:
        client.wait_for_workers(1, timeout=60)
    return address


def test_existing_cluster_gives_the_same_summary(scheduler, local, folder, capsys):
    out = folder / "remote"
    code, stdout, _ = sweep(capsys, folder, "sweep.toml", out, "--scheduler", scheduler)
    assert code == 0 and "8 runs (8 ok, 0 failed)" in stdout and "on 1 worker," in stdout
    remote, here = by_run(out), by_run(local)
    strip = lambda row: {k: v for k, v in row.items() if k != "elapsed"}
    assert {run: strip(row) for run, row in remote.items()} == {run: strip(here[run]) for run in remote}


def test_paper_map_on_the_engine_equals_the_map_in_process():
    simulate = S.min_distance_function(PAPER, "python")
    speed, buffer = S.head_on_geometry(PAPER)
    grid = (np.array([1.2, 2.4]), np.array([0.5, 1.1]))
    alone = S.run_sweep(simulate, "python", speed, buffer, *grid, workers=1)
    with S.local_client(2) as client:
        engine = S.run_sweep(simulate, "python", speed, buffer, *grid, client=client)
    assert np.array_equal(alone.simulated, engine.simulated) and np.array_equal(alone.predicted, engine.predicted)


def test_run_ids():
    assert S.run_id([("omega", 1.5), ("zeta", 0.5), ("seed", 3)]) == "omega=1.5_zeta=0.5_seed=3"
    assert S.run_id([("formulation", "norm-centralized")]) == "formulation=norm-centralized"
    odd = S.run_id([("buffer", [6.0, 3.0])])
    assert odd.startswith("buffer=-6.0-3.0-") and odd != S.run_id([("buffer", [6.0, 3.5])])
    assert S.run_id([]) == "run"


def test_sigint_stops_between_rows_and_a_rerun_finishes(folder, capsys):
    """Ctrl-C in a terminal reaches the whole process group: the sweep stops with exit 1, its
    summary readable, no process left behind, and the same command does exactly the rest."""
    (folder / "headon4.toml").write_text(scenario_text().replace("duration = 1.0", "duration = 4.0", 1))
    (folder / "long.toml").write_text(sweep_text({"omega": [1.0, 1.5, 2.0, 2.5, 3.0], "zeta": [0.5, 1.1]}, seeds=None)
                                      .replace("headon.toml", "headon4.toml"))
    out = folder / "long"
    process = subprocess.Popen([sys.executable, "-m", "gplc_sym.cli", "sweep", str(folder / "long.toml"), "--out",
                                str(out), "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not ((out / "summary.h5").exists() and S.read_summary(out / "summary.h5")):
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        _stop(process)
    assert process.returncode == 1 and "interrupted: stopped by SIGINT" in stderr, stderr
    assert "Traceback" not in stderr
    deadline = time.monotonic() + 10  # the workers went with the client (reaped once it is gone)
    while _group_alive(process.pid):
        assert time.monotonic() < deadline, "worker processes outlived the interrupted sweep"
        time.sleep(0.1)
    kept = by_run(out)
    assert 0 < len(kept) < 10 and all(row["status"] == "ok" for row in kept.values())
    code, stdout, _ = sweep(capsys, folder, "long.toml", out, "--workers", "2")
    assert code == 0 and f": {10 - len(kept)} runs ({10 - len(kept)} ok" in stdout
    rows = S.read_summary(out / "summary.h5")
    assert len(rows) == 10 and len({row["run"] for row in rows}) == 10
