"""The HDF5 run file (SPEC 5): round trip, layout, overwrite refusal and interrupted runs."""

import os
import signal
import subprocess
import sys
import textwrap
from datetime import datetime, timedelta, timezone
from pathlib import Path

import h5py
import numpy as np
import pytest

from gplc_sym.results import (
    BUFFER_ROWS,
    FORMAT,
    FORMAT_VERSION,
    ResultExistsError,
    RunWriter,
    parameters_of,
    read_run,
)
from gplc_sym.scenario import load_scenario

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper" / "headon.toml"
REPO = PAPER.parents[2]
N_AGENTS = 3
NAMES = ["pair(0,1).x", "pair(0,1).y", "pair(0,2).x", "pair(1,2).y"]


def samples(rows: int, seed: int = 0, constraints: bool = False) -> dict:
    """Random blocks for every dataset, in the argument order of RunWriter.append."""
    rng = np.random.default_rng(seed)
    data = {
        "time": rng.random(rows),
        "position": rng.normal(size=(rows, N_AGENTS, 2)),
        "velocity": rng.normal(size=(rows, N_AGENTS, 2)),
        "control_force": rng.normal(size=(rows, N_AGENTS, 2)),
        "energy": rng.normal(size=rows),
        "active_count": rng.integers(0, 7, size=rows),
    }
    if constraints:
        n_c = len(NAMES)
        data.update(value=rng.normal(size=(rows, n_c)), multiplier=rng.normal(size=(rows, n_c)),
                    active=rng.integers(0, 2, size=(rows, n_c)).astype(bool))
    return data


def writer(path: Path, **kwargs) -> RunWriter:
    options = dict(formulation="component-centralized", backend="python", scenario='name = "t"\n',
                   parameters={"duration": 4.0, "step": 0.005, "omega": 2.0, "zeta": 0.5,
                               "mass": np.full(N_AGENTS, 10.0), "buffer": np.full((N_AGENTS, 2), 6.0)},
                   n_agents=N_AGENTS)
    return RunWriter(path, **{**options, **kwargs})


def write_blocks(path: Path, blocks: list[dict], **kwargs) -> None:
    with writer(path, **kwargs) as run:
        for block in blocks:
            run.append(**block)


def joined(blocks: list[dict]) -> dict:
    return {key: np.concatenate([block[key] for block in blocks]) for key in blocks[0]}


def assert_same(run, expected: dict) -> None:
    for key in ("time", "position", "velocity", "control_force", "energy", "active_count"):
        np.testing.assert_array_equal(getattr(run, key), expected[key], err_msg=key)
    for key in ("value", "multiplier", "active"):
        if key in expected:
            np.testing.assert_array_equal(getattr(run, f"constraint_{key}"), expected[key], err_msg=key)


@pytest.mark.parametrize("sizes", [
    [1] * 300,                                   # many blocks smaller than the buffer
    [BUFFER_ROWS - 1, 1, 5],                     # exactly filling it, then a remainder
    [3 * BUFFER_ROWS + 17],                      # one block larger than the buffer
    [10, 2 * BUFFER_ROWS, 7, BUFFER_ROWS, 1],    # mixed
    [0, 4, 0],                                   # empty blocks are harmless
])
def test_round_trip_is_exact(tmp_path, sizes):
    blocks = [samples(size, seed) for seed, size in enumerate(sizes)]
    write_blocks(tmp_path / "run.h5", blocks)
    run = read_run(tmp_path / "run.h5")
    assert_same(run, joined(blocks))
    assert run.constraint_names is None and run.constraint_value is None
    assert run.attrs["complete"] is True


def test_constraints_group_round_trip(tmp_path):
    blocks = [samples(size, seed, constraints=True) for seed, size in enumerate([100, 300, 1])]
    write_blocks(tmp_path / "run.h5", blocks, constraint_names=NAMES)
    run = read_run(tmp_path / "run.h5")
    assert run.constraint_names == NAMES
    assert_same(run, joined(blocks))
    assert run.constraint_active.dtype == np.uint8


def test_constraint_names_may_be_unicode_and_empty(tmp_path):
    names = ["ω-pair 0–1", ""]
    block = samples(2, constraints=True)
    block.update(value=np.zeros((2, 2)), multiplier=np.zeros((2, 2)), active=np.zeros((2, 2)))
    write_blocks(tmp_path / "run.h5", [block], constraint_names=names)
    assert read_run(tmp_path / "run.h5").constraint_names == names


def test_zero_constraints(tmp_path):
    block = {**samples(5), "value": np.zeros((5, 0)), "multiplier": np.zeros((5, 0)), "active": np.zeros((5, 0))}
    write_blocks(tmp_path / "run.h5", [block], constraint_names=[])
    run = read_run(tmp_path / "run.h5")
    assert run.constraint_names == [] and run.constraint_value.shape == (5, 0)


def test_layout_dtypes_shapes_units(tmp_path):
    rows = 40
    write_blocks(tmp_path / "run.h5", [samples(rows, constraints=True)], constraint_names=NAMES)
    expected = {
        "time": ("float64", (rows,), "s"),
        "position": ("float64", (rows, N_AGENTS, 2), "m"),
        "velocity": ("float64", (rows, N_AGENTS, 2), "m/s"),
        "control_force": ("float64", (rows, N_AGENTS, 2), "N"),
        "energy": ("float64", (rows,), "J"),
        "active_count": ("int32", (rows,), "1"),
        "constraints/value": ("float64", (rows, len(NAMES)), "m"),
        "constraints/multiplier": ("float64", (rows, len(NAMES)), "N"),
        "constraints/active": ("uint8", (rows, len(NAMES)), "1"),
    }
    with h5py.File(tmp_path / "run.h5", "r") as handle:
        for name, (dtype, shape, unit) in expected.items():
            dataset = handle[name]
            assert (dataset.dtype, dataset.shape, dataset.attrs["unit"]) == (np.dtype(dtype), shape, unit), name
            assert dataset.chunks is not None and dataset.maxshape == (None, *shape[1:]), name
        names = handle["constraints/name"]
        assert names.shape == (len(NAMES),) and "unit" in names.attrs
        string = h5py.check_string_dtype(names.dtype)
        assert (string.encoding, string.length) == ("utf-8", None)
        every = []
        handle.visititems(lambda name, item: every.append(name) if isinstance(item, h5py.Dataset) else None)
        assert all("unit" in handle[name].attrs for name in every)


def test_norm_formulations_record_squared_distance_units(tmp_path):
    write_blocks(tmp_path / "run.h5", [samples(2, constraints=True)], constraint_names=NAMES, formulation="4")
    with h5py.File(tmp_path / "run.h5", "r") as handle:
        assert handle["constraints/value"].attrs["unit"] == "m^2"
        assert handle["constraints/multiplier"].attrs["unit"] == "N/m"
        assert handle.attrs["formulation"] == "norm-decentralized"


def test_root_attributes(tmp_path):
    scenario = load_scenario(PAPER)
    before = datetime.now(timezone.utc).replace(microsecond=0)
    with RunWriter(tmp_path / "run.h5", formulation=scenario.formulation, backend="fmu-cs",
                   scenario=scenario.source, parameters=parameters_of(scenario),
                   n_agents=scenario.n_agents, version="9.8.7") as run:
        run.append(**{key: value[:, :2] if value.ndim == 3 else value for key, value in samples(3).items()})
    attrs = read_run(tmp_path / "run.h5").attrs
    assert set(attrs) == {"format", "format_version", "gplc_sym_version", "formulation", "backend",
                          "scenario", "created", "complete"}
    assert (attrs["format"], attrs["format_version"]) == (FORMAT, FORMAT_VERSION) == ("gplc-run", 1)
    assert (attrs["gplc_sym_version"], attrs["formulation"], attrs["backend"]) == (
        "9.8.7", "component-centralized", "fmu-cs")
    assert attrs["scenario"] == scenario.source
    created = datetime.fromisoformat(attrs["created"])
    assert created.utcoffset() == timedelta(0)
    assert before <= created <= datetime.now(timezone.utc)
    assert attrs["complete"] is True


def test_parameters_of_the_paper_case(tmp_path):
    scenario = load_scenario(PAPER)
    parameters = parameters_of(scenario)
    assert {key: parameters[key] for key in ("duration", "step", "output_interval", "omega", "zeta")} == {
        "duration": 4.0, "step": 0.005, "output_interval": 0.005, "omega": 2.0, "zeta": 0.5}
    np.testing.assert_array_equal(parameters["mass"], [10.0, 10.0])
    np.testing.assert_array_equal(parameters["buffer"], [[6.0, 6.0], [6.0, 6.0]])
    assert parameters["buffer_shape"] == "rectangle"
    assert parameters_of(load_scenario(PAPER, formulation=1))["buffer_shape"] == "circle"
    with RunWriter(tmp_path / "run.h5", formulation=scenario.formulation, backend="python",
                   scenario=scenario.source, parameters=parameters, n_agents=2) as run:
        run.close()
    stored = read_run(tmp_path / "run.h5").parameters
    assert set(stored) == set(parameters)
    np.testing.assert_array_equal(stored["buffer"], parameters["buffer"])
    assert stored["duration"] == 4.0 and stored["buffer_shape"] == "rectangle"


def test_refuses_to_overwrite(tmp_path):
    path = tmp_path / "run.h5"
    write_blocks(path, [samples(4)])
    before = path.read_bytes()
    with pytest.raises(ResultExistsError) as info:
        writer(path)
    assert isinstance(info.value, FileExistsError)
    assert str(path) in str(info.value) and "force" in str(info.value)
    assert path.read_bytes() == before


def test_force_overwrites(tmp_path):
    path = tmp_path / "run.h5"
    write_blocks(path, [samples(4)])
    write_blocks(path, [samples(9, seed=5)], force=True)
    assert_same(read_run(path), samples(9, seed=5))


def test_creates_the_parent_directory(tmp_path):
    path = tmp_path / "results" / "deep" / "run.h5"
    write_blocks(path, [samples(2)])
    assert read_run(path).time.shape == (2,)


def test_exception_deletes_the_partial_file(tmp_path):
    path = tmp_path / "run.h5"
    with pytest.raises(RuntimeError, match="solver diverged"):
        with writer(path) as run:
            run.append(**samples(BUFFER_ROWS + 3))
            raise RuntimeError("solver diverged")
    assert not path.exists()


def test_bad_block_shape_is_rejected_without_misaligning(tmp_path):
    path = tmp_path / "run.h5"
    with writer(path) as run:
        bad = {**samples(2), "velocity": np.zeros((2, N_AGENTS + 1, 2))}
        with pytest.raises(ValueError, match="velocity"):
            run.append(**bad)
        run.append(**samples(3))
    assert_same(read_run(path), samples(3))


def test_constraint_blocks_must_match_the_writer(tmp_path):
    with writer(tmp_path / "a.h5") as run:
        with pytest.raises(ValueError, match="constraint_names"):
            run.append(**samples(1, constraints=True))
    with writer(tmp_path / "b.h5", constraint_names=NAMES) as run:
        with pytest.raises(ValueError, match="multiplier, active"):
            run.append(**{**samples(1), "value": np.zeros((1, len(NAMES)))})


def test_append_after_close_is_an_error(tmp_path):
    run = writer(tmp_path / "run.h5")
    run.close()
    run.close()
    with pytest.raises(ValueError, match="closed"):
        run.append(**samples(1))


@pytest.mark.parametrize("keyword, value", [("backend", "matlab"), ("formulation", "sideways")])
def test_bad_backend_or_formulation_touches_nothing(tmp_path, keyword, value):
    with pytest.raises(ValueError, match=value):
        writer(tmp_path / "run.h5", **{keyword: value})
    assert not (tmp_path / "run.h5").exists()


def test_open_writer_leaves_a_readable_incomplete_file(tmp_path):
    path = tmp_path / "run.h5"
    run = writer(path)
    blocks = [samples(BUFFER_ROWS, 1), samples(5, 2)]
    for block in blocks:
        run.append(**block)
    run.flush()
    partial = read_run(path)
    assert partial.attrs["complete"] is False
    assert_same(partial, joined(blocks))
    run.close()
    assert read_run(path).attrs["complete"] is True


def test_killed_writer_leaves_a_readable_incomplete_file(tmp_path):
    """SIGKILL runs no cleanup at all: whatever the last flush wrote must be readable."""
    path = tmp_path / "run.h5"
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(REPO)!r}); sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_results import samples, writer
        run = writer({str(path)!r}, constraint_names={NAMES!r})
        run.append(**samples(300, constraints=True))   # crosses the buffer: written and flushed
        run.append(**samples(2, 9, constraints=True))  # stays in memory, lost by the kill
        print("ready", flush=True)
        time.sleep(60)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    run = read_run(path)
    assert run.attrs["complete"] is False
    assert_same(run, samples(300, constraints=True))
    assert run.constraint_names == NAMES


def test_read_run_rejects_other_hdf5_files(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as handle:
        handle["time"] = np.arange(3.0)
    with pytest.raises(ValueError, match="not a gplc-run") as info:
        read_run(path)
    assert str(path) in str(info.value)


def test_read_run_rejects_a_newer_format_version(tmp_path):
    path = tmp_path / "run.h5"
    write_blocks(path, [samples(1)])
    with h5py.File(path, "r+") as handle:
        handle.attrs["format_version"] = FORMAT_VERSION + 1
    with pytest.raises(ValueError, match="format_version=2"):
        read_run(path)


def test_read_run_rejects_a_file_that_is_not_hdf5(tmp_path):
    path = tmp_path / "run.h5"
    path.write_text("time,x\n0,1\n")
    with pytest.raises(ValueError, match="not a readable HDF5 file") as info:
        read_run(path)
    assert str(path) in str(info.value)


def test_read_run_of_a_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_run(tmp_path / "nowhere.h5")


def test_many_agents_fit_in_the_parameters_attributes(tmp_path):
    n_agents = 6000  # buffer (N, 2) is 96 KB, beyond the 64 KB limit of compact attribute storage
    parameters = {"mass": np.ones(n_agents), "buffer": np.ones((n_agents, 2))}
    with RunWriter(tmp_path / "run.h5", formulation="1", backend="python", scenario="",
                   parameters=parameters, n_agents=n_agents) as run:
        zeros = np.zeros((1, n_agents, 2))
        run.append([0.0], zeros, zeros, zeros, [0.0], [0])
    assert read_run(tmp_path / "run.h5").parameters["buffer"].shape == (n_agents, 2)
