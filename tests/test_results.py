"""The HDF5 run file (SPEC 5): round trip, layout, overwrite refusal, atomic and interrupted runs."""

import dataclasses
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

from gplc_sym.laws import law_of
from gplc_sym.record import Layout, Samples
from gplc_sym.results import (
    BUFFER_ROWS,
    FORMAT,
    FORMAT_VERSION,
    IncompleteRunWarning,
    Interrupted,
    OutputPathError,
    ResultExistsError,
    RunWriter,
    partial_path,
    read_run,
)
from gplc_sym.scenario import load_scenario

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper" / "headon.toml"
REPO = PAPER.parents[2]
N_AGENTS = 3
NAMES = ["pair(0,1).x", "pair(0,1).y", "pair(0,2).x", "pair(1,2).y"]


def samples(rows: int, seed: int = 0, constraints: bool = False, n_agents: int = N_AGENTS) -> Samples:
    """A random block of every field."""
    rng = np.random.default_rng(seed)
    n_c = len(NAMES) if constraints else 0
    n = 2 * n_agents
    return Samples(time=rng.random(rows), q=rng.normal(size=(rows, n)), qd=rng.normal(size=(rows, n)),
                   control_force=rng.normal(size=(rows, n)), applied_force=rng.normal(size=(rows, n)),
                   energy=rng.normal(size=rows), active_count=rng.integers(0, 7, size=rows),
                   regularized=rng.integers(0, 2, size=rows), dropped_count=rng.integers(0, 3, size=rows),
                   value=rng.normal(size=(rows, n_c)), multiplier=rng.normal(size=(rows, n_c)),
                   active=rng.integers(0, 2, size=(rows, n_c)))


def writer(path: Path, **kwargs) -> RunWriter:
    options = dict(formulation="component-centralized", backend="python", scenario='name = "t"\n',
                   parameters={"duration": 4.0, "step": 0.005, "omega": 2.0, "zeta": 0.5,
                               "mass": np.full(N_AGENTS, 10.0), "buffer": np.full((N_AGENTS, 2), 6.0)},
                   layout=Layout.agents(N_AGENTS), row_units=("m", "N"))
    return RunWriter(path, **{**options, **kwargs})


def write_blocks(path: Path, blocks: list[Samples], **kwargs) -> None:
    with writer(path, **kwargs) as run:
        for block in blocks:
            run.append(block)


def joined(blocks: list[Samples]) -> Samples:
    return Samples.concatenate(blocks)


def assert_same(run, expected: Samples, rows: bool = False) -> None:
    for f in dataclasses.fields(Samples):
        if f.name in ("value", "multiplier", "active") and not rows:
            continue
        np.testing.assert_array_equal(getattr(run.samples, f.name), getattr(expected, f.name), err_msg=f.name)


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
    assert_same(run, joined(blocks), rows=True)
    assert run.constraint_active.dtype == np.uint8


def test_constraint_names_may_be_unicode_and_empty(tmp_path):
    names = ["ω-pair 0–1", ""]
    block = dataclasses.replace(samples(2), value=np.zeros((2, 2)), multiplier=np.zeros((2, 2)), active=np.zeros((2, 2)))
    write_blocks(tmp_path / "run.h5", [block], constraint_names=names)
    assert read_run(tmp_path / "run.h5").constraint_names == names


def test_zero_constraints(tmp_path):
    block = samples(5)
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
        "applied_force": ("float64", (rows, N_AGENTS, 2), "N"),
        "energy": ("float64", (rows,), "J"),
        "active_count": ("int32", (rows,), "1"),
        "regularized": ("uint8", (rows,), "1"),
        "dropped_count": ("int32", (rows,), "1"),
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
    write_blocks(tmp_path / "run.h5", [samples(2, constraints=True)], constraint_names=NAMES,
                 formulation="norm-decentralized", row_units=law_of(load_scenario(PAPER, 4)).row_units)
    with h5py.File(tmp_path / "run.h5", "r") as handle:
        assert handle["constraints/value"].attrs["unit"] == "m^2"
        assert handle["constraints/multiplier"].attrs["unit"] == "N/m"
        assert handle.attrs["formulation"] == "norm-decentralized"


def test_root_attributes(tmp_path):
    scenario = load_scenario(PAPER)
    before = datetime.now(timezone.utc).replace(microsecond=0)
    law = law_of(scenario)
    with RunWriter(tmp_path / "run.h5", formulation=law.formulation, backend="fmu-cs",
                   scenario=scenario.source, parameters=law.parameters,
                   layout=law.layout, version="9.8.7") as run:
        run.append(samples(3, n_agents=2))
    attrs = read_run(tmp_path / "run.h5").attrs
    assert set(attrs) == {"format", "format_version", "gplc_sym_version", "formulation", "backend",
                          "scenario", "created", "complete"}
    assert (attrs["format"], attrs["format_version"]) == (FORMAT, FORMAT_VERSION) == ("gplc-run", 2)
    assert (attrs["gplc_sym_version"], attrs["formulation"], attrs["backend"]) == (
        "9.8.7", "component-centralized", "fmu-cs")
    assert attrs["scenario"] == scenario.source
    created = datetime.fromisoformat(attrs["created"])
    assert created.utcoffset() == timedelta(0)
    assert before <= created <= datetime.now(timezone.utc)
    assert attrs["complete"] is True


def test_parameters_of_the_paper_case(tmp_path):
    scenario = load_scenario(PAPER)
    parameters = law_of(scenario).parameters
    assert {key: parameters[key] for key in ("duration", "step", "output_interval", "omega", "zeta")} == {
        "duration": 4.0, "step": 0.005, "output_interval": 0.005, "omega": 2.0, "zeta": 0.5}
    np.testing.assert_array_equal(parameters["mass"], [10.0, 10.0])
    np.testing.assert_array_equal(parameters["buffer"], [[6.0, 6.0], [6.0, 6.0]])
    assert parameters["buffer_shape"] == "rectangle"
    np.testing.assert_array_equal(parameters["radius"], [3.0, 3.0])
    assert np.isnan(parameters["goal"]).all() and parameters["goal"].shape == (2, 2)
    assert law_of(load_scenario(PAPER, formulation=1)).parameters["buffer_shape"] == "circle"
    with RunWriter(tmp_path / "run.h5", formulation=scenario.formulation, backend="python",
                   scenario=scenario.source, parameters=parameters, layout=Layout.agents(2)) as run:
        run.close()
    stored = read_run(tmp_path / "run.h5").parameters
    assert set(stored) == set(parameters)
    np.testing.assert_array_equal(stored["buffer"], parameters["buffer"])
    np.testing.assert_array_equal(stored["goal"], parameters["goal"])
    assert stored["duration"] == 4.0 and stored["buffer_shape"] == "rectangle"


def test_refuses_to_overwrite(tmp_path):
    path = tmp_path / "run.h5"
    write_blocks(path, [samples(4)])
    before = path.read_bytes()
    with pytest.raises(ResultExistsError) as info:
        writer(path)
    assert isinstance(info.value, FileExistsError)
    assert not list(tmp_path.glob(".*.tmp"))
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


def test_exception_leaves_nothing_and_keeps_an_earlier_file(tmp_path):
    path = tmp_path / "run.h5"
    with pytest.raises(RuntimeError, match="solver diverged"):
        with writer(path) as run:
            run.append(samples(BUFFER_ROWS + 3))
            raise RuntimeError("solver diverged")
    assert list(tmp_path.iterdir()) == []
    write_blocks(path, [samples(4)])
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="solver diverged"):
        with writer(path, force=True) as run:  # a failing --force run
            run.append(samples(BUFFER_ROWS + 3, seed=2))
            raise RuntimeError("solver diverged")
    assert path.read_bytes() == before and list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize("stop", [Interrupted("stopped by SIGTERM"), KeyboardInterrupt()])
def test_interrupted_run_keeps_a_partial_file_and_the_earlier_one(tmp_path, stop):
    path = tmp_path / "run.h5"
    write_blocks(path, [samples(4)])
    before = path.read_bytes()
    blocks = [samples(BUFFER_ROWS + 3, seed=1, constraints=True), samples(5, seed=2, constraints=True)]
    with pytest.raises(type(stop)):
        with writer(path, force=True, constraint_names=NAMES) as run:
            for block in blocks:
                run.append(block)
            raise stop
    assert path.read_bytes() == before
    assert partial_path(path) == tmp_path / "run.partial.h5"
    with pytest.warns(IncompleteRunWarning, match="incomplete"):
        partial = read_run(partial_path(path))
    assert partial.complete is False
    assert_same(partial, joined(blocks), rows=True)  # every sample, every dataset the same length
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5", "run.partial.h5"]


def test_two_writers_racing_for_one_path_each_leave_a_whole_file(tmp_path):
    path = tmp_path / "run.h5"
    first, second = writer(path, force=True), writer(path, force=True)
    first.append(samples(300, seed=1))
    second.append(samples(7, seed=2))
    second.close()
    first.close()
    assert_same(read_run(path), samples(300, seed=1))  # the later rename wins, whole
    assert list(tmp_path.iterdir()) == [path]


def test_without_force_a_file_that_appeared_meanwhile_is_kept(tmp_path):
    path = tmp_path / "run.h5"
    late = writer(path)
    late.append(samples(3, seed=1))
    write_blocks(path, [samples(5, seed=2)])
    with pytest.raises(ResultExistsError):
        late.close()
    assert_same(read_run(path), samples(5, seed=2))
    assert list(tmp_path.iterdir()) == [path]


def test_a_symlink_output_writes_its_target(tmp_path):
    target, link = tmp_path / "data" / "target.h5", tmp_path / "link.h5"
    target.parent.mkdir()
    write_blocks(target, [samples(2)])
    link.symlink_to(target)
    write_blocks(link, [samples(6, seed=3)], force=True)
    assert link.is_symlink() and link.resolve() == target.resolve()
    assert_same(read_run(target), samples(6, seed=3))


@pytest.mark.parametrize("make", [lambda p: p.mkdir(), lambda p: os.mkfifo(p)])
def test_an_output_that_is_not_a_regular_file_is_refused_untouched(tmp_path, make):
    path = tmp_path / "out.h5"
    make(path)
    with pytest.raises(OutputPathError, match="not a regular file"):
        writer(path, force=True)
    assert path.exists() and not path.is_file()
    assert list(tmp_path.iterdir()) == [path]


def test_a_character_device_is_never_replaced(tmp_path):
    with pytest.raises(OutputPathError, match="not a regular file"):
        writer(Path("/dev/null"), force=True)
    assert Path("/dev/null").is_char_device()


def test_bad_block_shape_is_rejected_without_misaligning(tmp_path):
    path = tmp_path / "run.h5"
    with writer(path) as run:
        bad = dataclasses.replace(samples(2), qd=np.zeros((2, 2 * N_AGENTS + 2)))
        with pytest.raises(ValueError, match="qd"):
            run.append(bad)
        run.append(samples(3))
    assert_same(read_run(path), samples(3))


def test_rows_are_dropped_when_not_recorded_and_checked_when_they_are(tmp_path):
    write_blocks(tmp_path / "a.h5", [samples(1, constraints=True)])
    assert read_run(tmp_path / "a.h5").constraint_names is None
    with writer(tmp_path / "b.h5", constraint_names=NAMES) as run:
        with pytest.raises(ValueError, match="value"):
            run.append(samples(1))


def test_append_after_close_is_an_error(tmp_path):
    run = writer(tmp_path / "run.h5")
    run.close()
    run.close()
    with pytest.raises(ValueError, match="closed"):
        run.append(samples(1))


def test_an_unnamed_backend_touches_nothing(tmp_path):
    with pytest.raises(ValueError, match="backend"):
        writer(tmp_path / "run.h5", backend="")
    assert list(tmp_path.iterdir()) == []


def test_open_writer_writes_beside_the_target_until_complete(tmp_path):
    path = tmp_path / "run.h5"
    run = writer(path)
    blocks = [samples(BUFFER_ROWS, 1), samples(5, 2)]
    for block in blocks:
        run.append(block)
    run.flush()
    assert not path.exists()
    with pytest.warns(IncompleteRunWarning):
        partial = read_run(run.temporary)
    assert partial.attrs["complete"] is False
    assert_same(partial, joined(blocks))
    run.close()
    assert read_run(path).attrs["complete"] is True and list(tmp_path.iterdir()) == [path]


def test_killed_writer_leaves_a_readable_incomplete_file(tmp_path):
    """SIGKILL runs no cleanup at all: whatever the last flush wrote must be readable."""
    path = tmp_path / "run.h5"
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(REPO)!r}); sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_results import samples, writer
        run = writer({str(path)!r}, constraint_names={NAMES!r})
        run.append(samples(300, constraints=True))   # crosses the buffer: written and flushed
        run.append(samples(2, 9, constraints=True))  # stays in memory, lost by the kill
        print(run.temporary, flush=True)
        time.sleep(60)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        temporary = Path(child.stdout.readline().strip())
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    assert not path.exists()  # nothing under the final name
    with pytest.warns(IncompleteRunWarning):
        run = read_run(temporary)
    assert run.attrs["complete"] is False
    assert_same(run, samples(300, constraints=True), rows=True)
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
    with pytest.raises(ValueError, match="format_version=3"):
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
    with RunWriter(tmp_path / "run.h5", formulation="norm-centralized", backend="python", scenario="",
                   parameters=parameters, layout=Layout.agents(n_agents)) as run:
        run.append(samples(1, n_agents=n_agents))
    assert read_run(tmp_path / "run.h5").parameters["buffer"].shape == (n_agents, 2)
