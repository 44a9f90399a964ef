"""How an FMU is built and cached: the compiler runs while modelDescription.xml is written,
failures leave nothing behind, the cache key covers everything the FMU is made of, and the
O(N) steps (GUID, name runs, default runs) say exactly what the slower ways said."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_toy  # noqa: E402

from gplc_sym.fmu import BuildError, Variable, build_fmu, description, package, products  # noqa: E402
from gplc_sym.fmu.package import Sources, fmu_files, fmu_sources  # noqa: E402

STEP = 0.01
LIBRARY = "binaries/linux64/{}.so"


@pytest.fixture
def scratch(tmp_path, monkeypatch) -> Path:
    """The folder where tempfile (the build's scratch folder) puts everything, to check it is left empty."""
    folder = tmp_path / "scratch"
    folder.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(folder))
    return folder


def _fake_cc(tmp_path: Path, body: str) -> str:
    cc = tmp_path / "fake-cc"
    cc.write_text(f"#!/bin/sh\n{body}\n")
    cc.chmod(0o755)
    return str(cc)


def test_the_overlapped_build_holds_what_a_sequential_build_makes(tmp_path, monkeypatch):
    """Every entry is the file fmu_files gives, or the library that sources/build.sh makes from
    them afterwards; the description reaches the archive in many pieces here."""
    monkeypatch.setattr(description, "CHUNK_LINES", 5)
    info, function = fmu_toy.oscillator("osc_seq", "cs")
    fmu = build_fmu(info, [function], tmp_path / "osc.fmu", step=STEP)
    files = fmu_files(info, [function], step=STEP)
    sequential = tmp_path / "sequential"
    for name, text in files.items():
        (sequential / name).parent.mkdir(parents=True, exist_ok=True)
        (sequential / name).write_text(text, encoding="utf-8")
    subprocess.run(["sh", str(sequential / "sources" / "build.sh")], check=True)
    library = LIBRARY.format(info.identifier)
    with zipfile.ZipFile(fmu) as archive:
        entries = archive.infolist()
        assert [e.filename for e in entries] == \
            ["modelDescription.xml", *sorted(n for n in files if n.startswith("sources/")), library]
        assert len(entries) == len(files) + 1
        for entry in entries:
            assert archive.read(entry) == (sequential / entry.filename).read_bytes(), entry.filename
            assert (entry.date_time, entry.create_system, entry.compress_type) == \
                ((1980, 1, 1, 0, 0, 0), 3, zipfile.ZIP_DEFLATED)
            executable = entry.filename in (library, "sources/build.sh")
            assert entry.external_attr >> 16 == (0o755 if executable else 0o644), entry.filename
    again = build_fmu(info, [function], tmp_path / "again.fmu", step=STEP)
    assert again.read_bytes() == fmu.read_bytes()


def test_a_compiler_failure_during_the_overlap_is_a_clean_build_error(tmp_path, scratch):
    cc = _fake_cc(tmp_path, 'echo "fake-cc: error: boom in $*" >&2\nsleep 0.3\nexit 1')
    info, function = fmu_toy.oscillator("osc_fail", "cs")
    out = tmp_path / "out"
    with pytest.raises(BuildError, match=r"(?s)osc_fail\.so with .*fake-cc.* failed \(exit 1\):.*"
                                         r"fake-cc: error: boom in .*engine\.c"):
        build_fmu(info, [function], out / "osc.fmu", cc=cc, step=STEP)
    assert list(out.iterdir()) == []  # neither the .fmu nor its temporary file
    assert list(scratch.iterdir()) == []


def _running(pid: int) -> bool:
    """The process exists and is not a zombie waiting for its parent."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def test_an_error_while_the_compiler_runs_stops_it_and_leaves_nothing(tmp_path, scratch, monkeypatch):
    pids = tmp_path / "pids"
    monkeypatch.setenv("FAKE_CC_PIDS", str(pids))
    cc = _fake_cc(tmp_path, 'echo $$ >> "$FAKE_CC_PIDS"\nexec sleep 60')
    info, function = fmu_toy.oscillator("osc_stop", "cs")
    units = len(description.source_files(info)) + 1  # and the CasADi bundle

    def failing_description(*args):
        deadline = time.monotonic() + 20
        while (not pids.exists() or len(pids.read_text().split()) < units) and time.monotonic() < deadline:
            time.sleep(0.01)  # every compiler started
        raise RuntimeError("the description failed")
        yield  # a generator, as description_chunks

    monkeypatch.setattr(package, "description_chunks", failing_description)
    out = tmp_path / "out"
    start = time.monotonic()
    with pytest.raises(RuntimeError, match="the description failed"):
        build_fmu(info, [function], out / "osc.fmu", cc=cc, step=STEP)
    assert time.monotonic() - start < 30  # the 60 s compilers did not run out
    started = [int(pid) for pid in pids.read_text().split()]
    assert len(started) == units
    deadline = time.monotonic() + 10
    while any(map(_running, started)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(map(_running, started))
    assert list(out.iterdir()) == [] and list(scratch.iterdir()) == []


def test_a_cache_hit_never_writes_the_description(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    info, function = fmu_toy.oscillator("osc_cached", "cs")
    built = products.cached_build(info, [function], step=STEP)
    stamp = built.stat().st_mtime_ns

    def unexpected(*args):
        raise AssertionError("a cache hit wrote the description")

    monkeypatch.setattr(package, "description_chunks", unexpected)
    monkeypatch.setattr(package, "checked_description", unexpected)
    monkeypatch.setattr(description, "checked_description", unexpected)
    assert products.cached_build(info, [function], step=STEP) == built
    assert built.stat().st_mtime_ns == stamp


def test_the_cache_key_changes_with_every_source_and_every_writer(tmp_path, monkeypatch):
    info, function = fmu_toy.oscillator("osc_key", "cs")
    sources = fmu_sources(info, [function], step=STEP)
    key = products.cache_key(sources)
    assert products.cache_key(fmu_sources(info, [function], step=STEP)) == key  # deterministic
    keys = {key}
    for name, text in sources.files.items():
        keys.add(products.cache_key(Sources(sources.guid, {**sources.files, name: text + " "})))
    assert len(keys) == 1 + len(sources.files)
    copies = []
    for writer in products.WRITERS:
        copies.append(tmp_path / Path(writer).name)
        copies[-1].write_bytes(Path(writer).read_bytes())
    monkeypatch.setattr(products, "WRITERS", tuple(map(str, copies)))
    assert products.cache_key(sources) == key
    for copy in copies:
        text = copy.read_text()
        copy.write_text(text + "# changed\n")
        keys.add(products.cache_key(sources))
        copy.write_text(text)
    assert len(keys) == 1 + len(sources.files) + len(copies)
    # what only the description says (a variable's description or unit, the stop time)
    # reaches the key through the GUID in config.h
    described = dataclasses.replace(info, outputs=(info.outputs[0], Variable("Q", "quality factor, again")))
    unit = dataclasses.replace(info, outputs=(info.outputs[0], Variable("Q", "quality factor", "1")))
    for other in (fmu_sources(described, [function], step=STEP), fmu_sources(unit, [function], step=STEP),
                  fmu_sources(info, [function], step=STEP, stop_time=2.0)):
        keys.add(products.cache_key(other))
    assert len(keys) == 4 + len(sources.files) + len(copies)


def test_the_guid_tells_every_field_of_every_variable_apart():
    info, function = fmu_toy.oscillator("osc_guid", "cs")
    k, c, *rest = info.parameters
    *first_four, v0 = info.parameters

    def guid(changed=info, step=STEP, stop_time=None) -> str:
        return fmu_sources(changed, [function], step=step, stop_time=stop_time).guid

    variants = [
        dataclasses.replace(info, parameters=(dataclasses.replace(k, name="kk"), c, *rest)),
        dataclasses.replace(info, parameters=(dataclasses.replace(k, unit="kN/m"), c, *rest)),
        dataclasses.replace(info, parameters=(dataclasses.replace(k, start=4.5), c, *rest)),
        # the same text split differently between two descriptions
        dataclasses.replace(info, parameters=(dataclasses.replace(k, description=k.description + c.description[0]),
                                              dataclasses.replace(c, description=c.description[1:]), *rest)),
        # 0.0 and -0.0 are different defaults (v0 starts at 0.0)
        dataclasses.replace(info, parameters=(*first_four, dataclasses.replace(v0, start=-0.0))),
        dataclasses.replace(info, description="another oscillator"),
        dataclasses.replace(info, positive=(0,)),
    ]
    assert v0.start == 0.0
    guids = [guid(), *map(guid, variants), guid(step=0.02), guid(stop_time=1.0)]
    assert len(set(guids)) == len(guids)
    assert guid() == guids[0]


@pytest.mark.parametrize("names", [
    ["agent[0].x", "agent[0].y", "agent[1].x", "agent[12].path[3].t", "omega", "der(agent[7].vx)"],
    ["a1b22c333", "\u00fc7\u00f6", "q[0]", "q[10]", "z", "", "step"],
    ["x"],
])
def test_name_patterns_at_once_equal_those_name_by_name(names):
    at_once, one_by_one = package._patterns_at_once(names), package._patterns_one_by_one(names)
    assert at_once is not None and at_once[0] == one_by_one[0]
    assert np.array_equal(at_once[1], one_by_one[1]) and np.array_equal(at_once[2], one_by_one[2])


@pytest.mark.parametrize("names", [["a07"], ["q[1234567890]"], ["a1b2c3d4"], ["a\n1", "b"], ["a\0011"], []])
def test_names_whose_numbers_do_not_all_count_go_name_by_name(names):
    assert package._patterns_at_once(names) is None
    patterns, counts, values = package._patterns(names)
    assert len(patterns) == len(counts) == len(names) and counts.sum() == len(values)


def test_default_runs_split_where_the_written_value_changes():
    assert package._real_runs([]) == []
    assert package._real_runs([0.0, -0.0, -0.0, 1.5, 1.5, 1.5, 5e-324, 0.1]) == \
        ["{0.0, 1}", "{-0.0, 2}", "{1.5, 3}", "{5e-324, 1}", "{0.1, 1}"]
    values = np.random.default_rng(3).integers(0, 3, 200) / 4.0
    runs = package._real_runs(values)
    assert sum(int(run.split(", ")[1][:-1]) for run in runs) == len(values)
    assert np.array_equal(np.repeat([float(r[1:].split(",")[0]) for r in runs],
                                    [int(r.split(", ")[1][:-1]) for r in runs]), values)
