"""Faults of `gplc simulate` (SPEC 5, 6), driven through the real command line in subprocesses.

A result file is never lost or half-written under its final name: the run writes a hidden
temporary file beside it (``.NAME.h5.*.tmp``) and renames it into place when complete.
Checked here against what really happens to a process: SIGINT and SIGTERM mid-run (the samples
are kept as RUN.partial.h5, complete = false, a prefix of the complete run), a full disk (a
file-size limit, and a real 200 KB tmpfs when one can be mounted), two runs racing for one
output, a failing run with --force, outputs that are symlinks, directories, FIFOs or devices,
and runs whose state becomes non-finite on every backend.

The slow runs (the long complete references, the FMU builds) happen once per module; the
FMU cache is a temporary folder shared by the module's subprocesses.
"""

from __future__ import annotations

import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pytest

from gplc_sym.results import BUFFER_ROWS, IncompleteRunWarning, partial_path, read_run

ROOT = Path(__file__).resolve().parents[1]
CROSSING6 = ROOT / "experiments" / "scenarios" / "crossing6.toml"
HEADON = ROOT / "experiments" / "paper" / "headon.toml"
TIMEOUT = 240.0
"""Seconds any one subprocess may take: generous, for a loaded 2-core machine."""
LONG_DURATION = {"python": 60.0, "fmu-cs": 240.0}
"""Durations of the run to interrupt: 3000 and 12000 samples, about 6 s and 3 s of work on an idle
machine (the signal goes after the first 512 samples, about 1 s in)."""
SEEN = 512
"""Samples that must be on disk in the temporary file before the run is signalled."""
FSIZE_LIMIT = 200_000
"""RLIMIT_FSIZE of the disk-full child (bytes): crossing6's result is about 250 KB."""
SERIES_EXCLUDED = ("parameters/", "obstacles/", "constraints/name")
"""Datasets of a result file that do not run along time."""
SHORT = ("--set", "duration=4")
"""crossing6 shortened for the runs whose length does not matter."""
MESSAGE = re.compile(r"^gplc simulate: ")
PROGRESS = re.compile(r"^(building FMU \S+|\S+ \((python|fmu-cs|fmu-me)\)): ")


# ---------------------------------------------------------------------------- helpers


def simulate_command(*args) -> list[str]:
    return [sys.executable, "-m", "gplc_sym.cli", "simulate", *map(str, args)]


def gplc(env: dict, *args, timeout: float = TIMEOUT, **kwargs) -> subprocess.CompletedProcess:
    """`gplc simulate ARGS` to the end; stdout and stderr as text."""
    return subprocess.run(simulate_command(*args), env=env, cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, **kwargs)


class Started:
    """`gplc simulate ARGS` running in the background, its output going to files (never a full pipe)."""

    def __init__(self, env: dict, logs: Path, *args, **kwargs):
        logs.mkdir(parents=True, exist_ok=True)
        self.stdout_path, self.stderr_path = logs / "stdout.txt", logs / "stderr.txt"
        with open(self.stdout_path, "w") as out, open(self.stderr_path, "w") as err:
            self.process = subprocess.Popen(simulate_command(*args), env=env, cwd=ROOT, stdout=out, stderr=err,
                                            **kwargs)

    @property
    def stderr(self) -> str:
        return self.stderr_path.read_text()

    def running(self) -> bool:
        return self.process.poll() is None

    def finish(self, timeout: float = TIMEOUT) -> tuple[int, str, str]:
        """(exit status, stdout, stderr) once the process ended."""
        try:
            code = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            pytest.fail(f"gplc simulate did not end within {timeout} s; stderr:\n{self.stderr}")
        return code, self.stdout_path.read_text(), self.stderr

    def kill(self) -> None:
        if self.running():
            self.process.kill()
            self.process.wait()


def temporaries(directory: Path, name: str | None = None) -> list[Path]:
    """The writer's hidden temporary files in `directory` (of the result `name`, or any)."""
    prefix = f".{name}." if name else "."
    return sorted(p for p in directory.iterdir() if p.name.startswith(prefix) and p.name.endswith(".tmp"))


def samples_on_disk(path: Path) -> int | None:
    """Samples in a result file being written by another process; None while it cannot be read."""
    try:
        with h5py.File(path, "r", locking=False) as f:
            return int(f["time"].shape[0])
    except Exception:  # mid-flush metadata, not created yet, gone: look again
        return None


def wait_for_temporary(run: Started, out: Path, timeout: float = TIMEOUT) -> Path:
    """The temporary file of the run writing `out`, as soon as it exists."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = temporaries(out.parent, out.name)
        if found:
            return found[0]
        if not run.running():
            pytest.fail(f"gplc simulate ended (status {run.process.returncode}) before its temporary file "
                        f"appeared; stderr:\n{run.stderr}")
        time.sleep(0.02)
    run.kill()
    pytest.fail(f"no temporary file .{out.name}.*.tmp appeared within {timeout} s")


def wait_for_samples(run: Started, out: Path, count: int, timeout: float = TIMEOUT) -> int:
    """Poll the run's temporary file until `count` samples are on disk; return how many were."""
    deadline = time.monotonic() + timeout
    temporary = wait_for_temporary(run, out, timeout)
    while time.monotonic() < deadline:
        n = samples_on_disk(temporary)
        if n is not None and n >= count:
            return n
        if not run.running():
            pytest.fail(f"gplc simulate ended (status {run.process.returncode}) before {count} samples were "
                        f"written; stderr:\n{run.stderr}")
        time.sleep(0.05)
    run.kill()
    pytest.fail(f"fewer than {count} samples in {temporary} after {timeout} s")


def signal_until_stopped(run: Started, temporary: Path, signum: int, seen: int, timeout: float = TIMEOUT) -> int:
    """Send `signum` once; send it again only if the run evidently went on without it (two more
    blocks written after it), as a user presses Ctrl-C again. Returns how many were lost
    (test_a_signal_is_never_lost_in_the_python_law holds the product to none)."""
    lost, baseline = 0, seen
    run.process.send_signal(signum)
    deadline = time.monotonic() + timeout
    while run.running() and time.monotonic() < deadline:
        n = samples_on_disk(temporary)
        if n is not None and n >= baseline + 2 * BUFFER_ROWS:
            lost, baseline = lost + 1, n
            if lost > 10:
                break
            run.process.send_signal(signum)
        time.sleep(0.05)
    return lost


def series(path: Path) -> dict[str, np.ndarray]:
    """Every dataset of a result file that runs along time, by its name in the file."""
    found: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and not name.startswith(SERIES_EXCLUDED):
                found[name] = obj[()]
        f.visititems(visit)
    return found


def everything(path: Path) -> dict[str, object]:
    """Every dataset and attribute of a file (root attribute `created` left out), for equality."""
    content: dict[str, object] = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            for key, value in obj.attrs.items():
                content[f"{name}@{key}"] = value
            if isinstance(obj, h5py.Dataset):
                content[name] = obj[()]
        content.update({f"@{k}": v for k, v in f.attrs.items() if k != "created"})
        f.visititems(visit)
    return content


def same_bits(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.dtype.kind == "O" or b.dtype.kind == "O":
            return a.shape == b.shape and a.tolist() == b.tolist()
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and a == b


def same_run(a: Path, b: Path) -> bool:
    """Whether two result files hold the same run: every dataset bit for bit, every attribute."""
    x, y = everything(a), everything(b)
    return x.keys() == y.keys() and all(same_bits(x[k], y[k]) for k in x)


def read_complete(path: Path):
    """read_run of a file that must be complete: an IncompleteRunWarning is an error here."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", IncompleteRunWarning)
        run = read_run(path)
    assert run.complete is True
    return run


def message_lines(stderr: str) -> list[str]:
    """stderr without the progress lines: what the command says about its outcome."""
    return [line for line in stderr.splitlines() if line.strip() and not PROGRESS.match(line)]


def snapshot(directory: Path) -> dict[str, bytes]:
    """Every regular file of a folder (dot files included) by name, with its bytes."""
    return {p.name: p.read_bytes() for p in directory.iterdir() if p.is_file() and not p.is_symlink()}


# ---------------------------------------------------------------------------- module fixtures


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict:
    """The subprocesses' environment: one FMU cache for the module, Agg, no GPLC_DEBUG."""
    variables = dict(os.environ)
    variables.pop("GPLC_DEBUG", None)
    variables.update(XDG_CACHE_HOME=str(tmp_path_factory.mktemp("faults-xdg-cache")), MPLBACKEND="Agg",
                     PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p))
    return variables


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("faults")


@pytest.fixture(scope="module")
def long_scenario(work) -> Path:
    """crossing6 (six robots, component-decentralized) made long enough to interrupt."""
    text = CROSSING6.read_text()
    assert "duration = 8.0\n" in text
    path = work / "long.toml"
    path.write_text(text.replace("duration = 8.0\n", f"duration = {LONG_DURATION['python']}\n"))
    return path


def long_args(long_scenario: Path, backend: str) -> list:
    return [long_scenario, "--backend", backend, "--set", f"duration={LONG_DURATION[backend]}"]


@pytest.fixture(scope="module")
def short(work, env) -> dict[str, Path]:
    """Complete 4 s runs of crossing6 on python and fmu-cs (this builds the fmu-cs FMU once), and
    on python with zeta = 0.7: earlier files for the runs below to leave untouched, and the two
    contenders of the races."""
    folder = work / "short"
    jobs = {"python": [], "fmu-cs": ["--backend", "fmu-cs"], "zeta": ["--set", "zeta=0.7"]}
    with ThreadPoolExecutor(2) as pool:
        done = {key: pool.submit(gplc, env, CROSSING6, *SHORT, *args, "--out", folder / f"{key}.h5")
                for key, args in jobs.items()}
    for key, future in done.items():
        result = future.result()
        assert result.returncode == 0, f"crossing6 ({key}): {result.stderr}"
        read_complete(folder / f"{key}.h5")
    return {key: folder / f"{key}.h5" for key in jobs}


@pytest.fixture(scope="module")
def headon(work, env) -> Path:
    """A complete run of the paper's case (python)."""
    out = work / "headon" / "headon.h5"
    result = gplc(env, HEADON, "--out", out)
    assert result.returncode == 0, result.stderr
    read_complete(out)
    return out


class References:
    """The complete long runs, started in the background the first time they are asked for."""

    def __init__(self, work: Path, env: dict, long_scenario: Path):
        self.runs = {}
        for backend in LONG_DURATION:
            out = work / "reference" / f"{backend}.h5"
            self.runs[backend] = (out, Started(env, work / "reference" / backend,
                                               *long_args(long_scenario, backend), "--out", out))

    def get(self, backend: str) -> Path:
        out, run = self.runs[backend]
        code, _, err = run.finish()
        assert code == 0, f"the complete {backend} run failed: {err}"
        return out

    def stop(self) -> None:
        for _, run in self.runs.values():
            run.kill()


@pytest.fixture(scope="module", autouse=True)
def references(work, env, long_scenario, short):
    """Started with the module's first test, so that they run beside the others; used by the
    interrupt tests, which come last."""
    refs = References(work, env, long_scenario)
    yield refs
    refs.stop()


# ---------------------------------------------------------------------------- 2. disk full


def _limit_file_size() -> None:  # preexec_fn: a file-size limit makes writes fail with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (FSIZE_LIMIT, FSIZE_LIMIT))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


@pytest.fixture(scope="module")
def tmpfs(work):
    """A real 200 KB tmpfs (skipped where it cannot be mounted), unmounted at the end."""
    mountpoint = work / "tmpfs"
    mountpoint.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mountpoint)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield mountpoint
    finally:
        if subprocess.run(["umount", str(mountpoint)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(mountpoint)], capture_output=True)


@pytest.fixture(scope="module", params=["file-size-limit", "file-size-limit-new-path", "tmpfs-200k"])
def disk_full(request, work, env, short):
    """A run of crossing6 (--force onto an earlier file, or onto a new path) where the disk fills
    up: (result, out, the folder's files before)."""
    kwargs = {}
    if request.param.startswith("file-size-limit"):
        folder = work / request.param
        folder.mkdir()
        earlier = None if request.param.endswith("new-path") else short["zeta"]
        kwargs = dict(preexec_fn=_limit_file_size)
    else:
        folder = request.getfixturevalue("tmpfs")
        earlier = request.getfixturevalue("headon")  # fits, leaving too little room for crossing6's 250 KB
        assert earlier.stat().st_size < 120_000
    out = folder / "run.h5"
    if earlier:
        shutil.copyfile(earlier, out)
    before = snapshot(folder)
    result = gplc(env, CROSSING6, "--out", out, *(["--force"] if earlier else []), **kwargs)
    return result, out, before


def test_disk_full_leaves_the_earlier_file_and_no_temporary(disk_full):
    result, out, before = disk_full
    assert result.returncode != 0, "the run cannot have succeeded on a full disk"
    assert snapshot(out.parent) == before, "a disk-full run changed the folder (earlier file, temporaries)"
    assert out.exists() == bool(before), "a disk-full run left a file under the final name"
    assert temporaries(out.parent) == []
    assert not partial_path(out).exists()


def test_disk_full_exits_1_not_a_signal(disk_full):
    result, _, _ = disk_full
    assert result.returncode == 1, f"exit status {result.returncode}; stderr:\n{result.stderr}"


def test_disk_full_says_so_in_one_line(disk_full):
    result, out, _ = disk_full
    lines = message_lines(result.stderr)
    assert "Traceback" not in result.stderr
    assert len(lines) == 1, f"expected one message line, got:\n{result.stderr}"
    assert MESSAGE.match(lines[0]) and str(out) in lines[0], lines[0]
    assert re.search(r"no space left|file too large|disk (is )?full", lines[0], re.IGNORECASE), lines[0]


# ---------------------------------------------------------------------------- 3. races for one output


@pytest.mark.parametrize("repeat", range(4))
def test_two_forced_runs_at_once_leave_one_whole_run(work, env, short, repeat):
    folder = work / f"race-{repeat}"
    folder.mkdir()
    out = folder / "run.h5"
    if repeat % 2:  # odd repeats replace an earlier file
        shutil.copyfile(short["fmu-cs"], out)
    contenders = {"python": [], "zeta": ["--set", "zeta=0.7"]}
    runs = {key: Started(env, work / "logs" / f"race-{repeat}-{key}", CROSSING6, *SHORT, *args, "--out", out,
                         "--force")
            for key, args in contenders.items()}
    outcome = {key: run.finish() for key, run in runs.items()}

    codes = {key: code for key, (code, _, _) in outcome.items()}
    assert all(code in (0, 1, 2) for code in codes.values()), codes
    assert 0 in codes.values(), f"neither run succeeded: {outcome}"
    for key, (code, _, err) in outcome.items():
        assert "Traceback" not in err
        if code:  # a loser must say why, naming the output
            assert any(MESSAGE.match(line) and str(out) in line for line in message_lines(err)), err
    read_complete(out)
    winners = [key for key in contenders if same_run(out, short[key])]
    assert len(winners) == 1, "the file is not one of the two runs, entirely"
    assert codes[winners[0]] == 0, f"the file holds the run of {winners[0]}, which failed: {outcome}"
    assert temporaries(folder) == []
    assert not partial_path(out).exists()


def test_a_file_that_appears_during_a_run_is_not_replaced(work, env, short):
    folder = work / "appears"
    folder.mkdir()
    out = folder / "run.h5"
    run = Started(env, work / "logs" / "appears", CROSSING6, "--set", "duration=20", "--out", out)
    try:
        wait_for_temporary(run, out)
        intruder = folder / ".intruder"
        shutil.copyfile(short["fmu-cs"], intruder)
        assert run.running(), "the run ended before the other file appeared: make it longer"
        os.rename(intruder, out)
        expected = out.read_bytes()
        code, _, err = run.finish()
    finally:
        run.kill()
    assert code in (1, 2), f"exit status {code}; stderr:\n{err}"
    assert "Traceback" not in err
    assert any(MESSAGE.match(line) and str(out) in line for line in message_lines(err)), err
    assert out.read_bytes() == expected, "the run replaced a file it was not allowed to replace"
    assert temporaries(folder) == []


def test_two_runs_without_force_at_once_one_wins(work, env, short):
    folder = work / "no-force-race"
    folder.mkdir()
    out = folder / "run.h5"
    contenders = {"python": [], "zeta": ["--set", "zeta=0.7"]}
    runs = {key: Started(env, work / "logs" / f"no-force-race-{key}", CROSSING6, *SHORT, *args, "--out", out)
            for key, args in contenders.items()}
    outcome = {key: run.finish() for key, run in runs.items()}
    codes = sorted(code for code, _, _ in outcome.values())
    assert codes == [0, 2], f"expected one success and one refusal: {outcome}"
    winner = next(key for key, (code, _, _) in outcome.items() if code == 0)
    loser = next(key for key in contenders if key != winner)
    assert any(MESSAGE.match(line) and str(out) in line for line in message_lines(outcome[loser][2]))
    read_complete(out)
    assert same_run(out, short[winner]), "the file is not the successful run's"
    assert temporaries(folder) == []


# ---------------------------------------------------------------------------- 4. a failing --force run


@pytest.fixture(scope="module")
def blows_up_late(work) -> Path:
    """crossing6 with robot 0 at 2.5e307 m/s: its x overflows at t = 7.195 s, after a first block was written."""
    path = work / "late.toml"
    path.write_text(CROSSING6.read_text().replace("velocity = [-7.9600, -0.7987]", "velocity = [2.5e307, 0.0]", 1))
    return path


@pytest.mark.parametrize("case", ["headon-mass-1e308", "crossing6-overflow-at-7.195s"])
def test_a_failing_forced_run_leaves_the_previous_file(work, env, headon, short, blows_up_late, case):
    folder = work / f"failing-{case}"
    folder.mkdir()
    out = folder / "run.h5"
    if case.startswith("headon"):
        shutil.copyfile(headon, out)
        args, when = [HEADON, "--set", "mass=1e308"], 0.0  # the control is non-finite at once
    else:
        shutil.copyfile(short["python"], out)
        args, when = [blows_up_late], 7.195
    before = snapshot(folder)
    result = gplc(env, *args, "--out", out, "--force")
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    lines = message_lines(result.stderr)
    failed = [line for line in lines if MESSAGE.match(line)]
    assert len(failed) == 1, result.stderr
    assert_names_time_and_agent(failed[0], when, agent=True)
    assert snapshot(folder) == before, "a failed --force run changed the earlier file or left files"
    read_complete(out)


def assert_names_time_and_agent(line: str, when: float, agent: bool) -> None:
    times = [float(t) for t in re.findall(r"\bt\s*=\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)", line)]
    assert times, f"the message names no time: {line}"
    assert any(abs(t - when) <= 0.05 for t in times), f"expected t = {when} s: {line}"
    if agent:
        assert re.search(r"\bagent\s*\[?\s*0\b", line), f"the message names no agent (agent 0): {line}"


# ---------------------------------------------------------------------------- 5. symlinks, folders, FIFOs, devices


def test_a_symlink_output_updates_its_target_and_stays_a_link(work, env, headon, short):
    folder = work / "symlink"
    folder.mkdir()
    shutil.copyfile(short["python"], folder / "real.h5")
    link = folder / "link.h5"
    link.symlink_to("real.h5")
    result = gplc(env, HEADON, "--out", link, "--force")
    assert result.returncode == 0, result.stderr
    assert link.is_symlink() and os.readlink(link) == "real.h5"
    assert same_run(folder / "real.h5", headon), "the link's target does not hold the new run"
    assert sorted(p.name for p in folder.iterdir()) == ["link.h5", "real.h5"]


NOT_FILES = ("directory", "fifo", "dev-null", "symlink-to-directory")


@pytest.fixture(scope="module")
def not_files(work, env):
    """gplc simulate --out X --force for each X that is not a regular file, two at a time:
    {kind: (result, X, lstat mode of X before)}; and the folder's listing."""
    folder = work / "not-files"
    folder.mkdir()
    (folder / "dir.h5").mkdir()
    (folder / "dir.h5" / "keep.txt").write_text("keep me")
    os.mkfifo(folder / "fifo.h5")
    (folder / "link-to-dir.h5").symlink_to("dir.h5")
    paths = {"directory": folder / "dir.h5", "fifo": folder / "fifo.h5", "dev-null": Path("/dev/null"),
             "symlink-to-directory": folder / "link-to-dir.h5"}
    listing = sorted(p.name for p in folder.iterdir())
    modes = {kind: os.lstat(path).st_mode for kind, path in paths.items()}
    with ThreadPoolExecutor(2) as pool:
        futures = {kind: pool.submit(gplc, env, HEADON, "--out", path, "--force", timeout=120)
                   for kind, path in paths.items()}
    return {kind: (future.result(), paths[kind], modes[kind]) for kind, future in futures.items()}, folder, listing


@pytest.mark.parametrize("kind", NOT_FILES)
def test_an_output_that_is_not_a_regular_file_is_bad_input_even_with_force(not_files, kind):
    runs, folder, listing = not_files
    result, out, mode = runs[kind]
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = message_lines(result.stderr)
    assert len(lines) == 1 and MESSAGE.match(lines[0]) and str(out) in lines[0], result.stderr
    assert os.lstat(out).st_mode == mode, f"{out} was replaced"
    assert sorted(p.name for p in folder.iterdir()) == listing, "files appeared or went in the folder"
    assert (folder / "dir.h5" / "keep.txt").read_text() == "keep me"
    assert os.readlink(folder / "link-to-dir.h5") == "dir.h5"
    assert not [p for p in Path("/dev").iterdir() if p.name.startswith(".null.")]


# ---------------------------------------------------------------------------- 6. non-finite state


NON_FINITE = {
    # robot 0 at 1e308 m/s with a 1e200 m buffer: the law is non-finite at t = 0
    "at-start": ("velocity = [1e308, 0.0]\nbuffer = 1e200", 8.0, 0.0, True),
    # robot 0 at 2.5e307 m/s: its x overflows at t = 7.195 s, mid-run
    "mid-run": ("velocity = [2.5e307, 0.0]", 8.0, 7.195, True),
    # a 1e200 m buffer: forces of 1e201 N at 1e200 m/s, the energy (a state, SPEC 3) overflows at once
    "energy": ("velocity = [-7.9600, -0.7987]\nbuffer = 1e200", 8.0, 0.005, False),
}
XFAIL_NON_FINITE = {
    ("mid-run", "fmu-me"): "product bug: fmu-me stops at t = 0 (CVode's first Jacobian) with fmpy's "
                           "'fmi2SetContinuousStates failed', naming no time (and the agent only when the FMU's "
                           "log, cut to its last 8 lines, still holds it), and fmpy's callback tracebacks on stderr",
}
BACKENDS = ("python", "fmu-cs", "fmu-me")


@pytest.fixture(scope="module")
def non_finite_runs(work, env, short):
    """Every case on every backend, two at a time; fmu-me's FMU is built by the first case."""
    folder = work / "non-finite"
    folder.mkdir()
    text = CROSSING6.read_text()

    def job(case: str, backend: str):
        scenario = folder / f"{case}.toml"
        out = folder / f"{case}-{backend}" / "run.h5"
        out.parent.mkdir()
        return gplc(env, scenario, "--backend", backend, "--out", out), out

    for case, (change, duration, _, _) in NON_FINITE.items():
        modified = text.replace("velocity = [-7.9600, -0.7987]", change, 1)
        assert modified != text
        (folder / f"{case}.toml").write_text(modified.replace("duration = 8.0\n", f"duration = {duration}\n"))
    first = job("at-start", "fmu-me")
    with ThreadPoolExecutor(2) as pool:
        futures = {(case, backend): pool.submit(job, case, backend)
                   for case in NON_FINITE for backend in BACKENDS if (case, backend) != ("at-start", "fmu-me")}
    return {("at-start", "fmu-me"): first, **{key: future.result() for key, future in futures.items()}}


@pytest.mark.parametrize("case, backend", [
    pytest.param(case, backend, marks=[pytest.mark.xfail(strict=True, reason=XFAIL_NON_FINITE[case, backend])]
                 if (case, backend) in XFAIL_NON_FINITE else [], id=f"{case}-{backend}")
    for case in NON_FINITE for backend in BACKENDS])
def test_a_non_finite_state_stops_the_run_naming_time_and_agent(non_finite_runs, case, backend):
    result, out = non_finite_runs[case, backend]
    _, _, when, agent = NON_FINITE[case]
    assert sorted(out.parent.iterdir()) == [], "a failed run left a file"
    assert result.returncode == 1, f"exit status {result.returncode}; stderr:\n{result.stderr}"
    assert "Traceback" not in result.stderr, result.stderr
    failed = [line for line in message_lines(result.stderr) if MESSAGE.match(line)]
    assert len(failed) == 1, result.stderr
    assert_names_time_and_agent(failed[0], when, agent)


# ---------------------------------------------------------------------------- 1. SIGINT, SIGTERM (last: they
# wait for the long complete runs, which run in the background meanwhile)


@pytest.mark.parametrize("signum, backend, earlier", [
    (signal.SIGINT, "python", False),
    (signal.SIGTERM, "python", True),
    (signal.SIGINT, "fmu-cs", True),
    (signal.SIGTERM, "fmu-cs", False),
], ids=["SIGINT-python", "SIGTERM-python-over-earlier-file", "SIGINT-fmu-cs-over-earlier-file", "SIGTERM-fmu-cs"])
def test_interrupted_run_keeps_its_samples_as_partial_file(work, env, long_scenario, short, references,
                                                           signum, backend, earlier):
    folder = work / f"interrupt-{signum.name}-{backend}"
    folder.mkdir()
    out = folder / "run.h5"
    args = [*long_args(long_scenario, backend), "--out", out]
    if earlier:  # an earlier complete run at the path, to be left exactly as it was
        shutil.copyfile(short[backend], out)
        before = out.read_bytes()
        args.append("--force")
    run = Started(env, work / "logs" / folder.name, *args)
    try:
        seen = wait_for_samples(run, out, SEEN)
        lost = signal_until_stopped(run, temporaries(folder, out.name)[0], signum, seen)
        code, _, err = run.finish()
    finally:
        run.kill()

    partial = folder / "run.partial.h5"
    assert partial_path(out) == partial
    assert code == 1, f"exit status {code} ({lost} {signum.name} lost); stderr:\n{err}"
    if backend != "python":  # python loses some: test_a_signal_is_never_lost_in_the_python_law
        assert lost == 0, f"{lost} {signum.name} went unnoticed by a {backend} run"
    assert "Traceback" not in err
    assert str(partial) in err, f"stderr does not say where the samples are kept:\n{err}"
    with pytest.warns(IncompleteRunWarning, match="incomplete"):
        kept = read_run(partial)
    assert kept.complete is False
    with h5py.File(partial, "r") as f:
        assert not f.attrs["complete"]
        assert f.attrs["backend"] == backend
    data = series(partial)
    lengths = {name: len(array) for name, array in data.items()}
    assert len(set(lengths.values())) == 1, f"datasets of different lengths: {lengths}"
    n = lengths["time"]
    assert n >= seen, f"the partial file has {n} samples, {seen} were on disk before the signal"
    assert f"t = {kept.time[-1]:.6g} s" in err, "stderr names another time than the partial file's last sample"

    complete = references.get(backend)
    full = series(complete)
    assert data.keys() == full.keys()
    assert n < len(full["time"]), "the run was not interrupted"
    for name, array in data.items():
        assert same_bits(array, full[name][:n]), f"{name}: the partial samples differ from the complete run's"
    with h5py.File(partial, "r") as p, h5py.File(complete, "r") as c:
        for key in ("scenario", "formulation", "backend", "format", "format_version"):
            assert p.attrs[key] == c.attrs[key], key
    reference = read_run(complete).parameters
    assert reference.keys() == kept.parameters.keys()
    assert all(same_bits(reference[key], kept.parameters[key]) for key in reference)

    if earlier:
        assert out.read_bytes() == before, "the earlier result file was changed by an interrupted run"
    else:
        assert not out.exists() and not out.is_symlink(), "an interrupted run left a file under the final name"
    assert temporaries(folder) == [], "an interrupted run left its temporary file behind"


LOST_SIGNALS = r"""
import os, random, signal, sys, time
from pathlib import Path
from gplc_sym.results import Interrupted
from gplc_sym.run import run_scenario
from gplc_sym.scenario import load_scenario

scenario = load_scenario(sys.argv[1], None, ["duration=20"])
folder = Path(sys.argv[2])
random.seed(0)
for trial in range(int(sys.argv[3])):
    signum = (signal.SIGINT, signal.SIGTERM)[trial % 2]
    out = folder / f"run{trial}.h5"
    delay = random.uniform(0.02, 0.1)
    killer = os.fork()
    if killer == 0:  # another process signals once the run writes, at whatever point it is then
        try:
            while not any(p.name.startswith(f".{out.name}.") for p in folder.iterdir()):
                time.sleep(0.001)
            time.sleep(delay)
            os.kill(os.getppid(), signum)
        finally:
            os._exit(0)
    try:
        run_scenario(scenario, out, "python")  # what gplc simulate runs; 20 s of headon: about 1.5 s
    except Interrupted:
        pass
    else:
        print(f"trial {trial}: {signum.name} lost, the run completed")
        sys.exit(3)
    finally:
        os.waitpid(killer, 0)
print("every signal stopped the run")
"""


def test_a_signal_is_never_lost_in_the_python_law(env, tmp_path):
    """20 python runs (run_scenario, as gplc simulate calls it), each signalled once by another
    process 20-100 ms after it started writing: every one must stop with Interrupted."""
    result = subprocess.run([sys.executable, "-c", LOST_SIGNALS, str(HEADON), str(tmp_path), "20"], env=env,
                            cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
