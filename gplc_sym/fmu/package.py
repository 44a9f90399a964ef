"""Build an FMI 2.0 FMU from a model of the contract: C bundle, config.h, cc, zip.

Everything happens in a scratch directory; the .fmu appears atomically (written next to its
target, then renamed), so a failed or interrupted build never leaves half an FMU behind.
The FMU is a pure function of its inputs: fixed zip timestamps, permissions, compression
levels and order of entries, a GUID derived from the content, so building twice gives the same
bytes.

The binary is built by the `sources/build.sh` shipped inside the FMU, so that script is
exercised by every build and an FMU can always be rebuilt from its sources/ alone. The
compiler needs sources/ only (config.h carries the GUID), so it runs in the background while
modelDescription.xml (70 MB for 10 000 agents) is written and the text files are compressed into
the archive; the library is added last.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import shlex
import shutil
import signal
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
import fmpy
import numpy as np

from ..codegen import generate_bundle
from .contract import ModelInfo, Variable, check_function, check_info, densified, model_name, variable_names
from .description import check_stop_time, checked_description, description_chunks, source_files

HERE = Path(__file__).resolve().parent
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
# The hand-written headers next to SOURCE_FILES: the core's interface and the model contract.
WRAPPER_HEADERS = ("engine.h", "model.h")
DRIVER_HEADERS = {"": (), "crowd": ("crowd.h", "neighbours.h", "groups.h")}
PLATFORM = "linux64"
KIND_MACRO = {"cs": "MODEL_KIND_CS", "me": "MODEL_KIND_ME", "controller": "MODEL_KIND_CONTROLLER"}
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
# Deflate level 6 (zlib's default) for every entry but modelDescription.xml, the one that grows
# with N: at level 1 the 70 MB of 10 000 agents deflate in a third of the time, 8 % larger (3.0 MB).
_ZIP_LEVEL, _DESCRIPTION_LEVEL = 6, 1
NAME_FIELDS = 3  # model.h's MODEL_NAME_FIELDS

# -std=c99: the C the product promises. -O2 -fPIC -shared: a loadable, optimized library.
# -fvisibility=hidden: only what fmi2Functions.h marks FMI2_Export (the fmi2* API) is exported,
#   so the CasADi entry points of two FMUs in one process cannot collide.
# -ffp-contract=off: no fused multiply-add, whatever the compiler's default (clang, arm64), so
#   the FMU's RK4 matches the Python reference to the last bit the arithmetic allows.
# -fno-math-errno: sqrt and friends need not set errno (nothing reads it), so the compiler emits
#   the instruction without a library fallback; results are the same bits.
# -Wall -Wextra -Werror: a warning is a build failure, in the wrapper and in generated code.
# -Wpedantic: no GNU extension slips into what is promised as C99 (fmu_runner.c converts dlsym's
#   result by memcpy for it; CasADi's generated C passes as it is).
_FLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off", "-fno-math-errno",
          "-Wall", "-Wextra", "-Wpedantic", "-Werror")
# CasADi keeps the fixed signature (arg, res, iw, w, mem) for every generated function and
# `<f>_release(int mem)`, used or not; no CodeGenerator option removes the unused ones. The
# exception applies to the bundle only: the hand-written wrapper stays fully strict.
_BUNDLE_FLAGS = ("-Wno-unused-parameter",)
# Defined by the linker, not by our code; older GNU linkers list them in .dynsym.
_LINKER_SYMBOLS = frozenset({"_init", "_fini", "__bss_start", "_edata", "_end"})
# libm for sqrt, sin, ... so the library loads in a process that does not link libm itself.
_LINK_LIBS = ("-lm",)


class BuildError(RuntimeError):
    """The FMU could not be built; the message carries the compiler's or nm's output."""


def compile_flags(*, bundle: bool = False) -> list[str]:
    """Compiler flags of the FMU build; `bundle=True` adds what CasADi's generated C needs."""
    return [*_FLAGS, *(_BUNDLE_FLAGS if bundle else ())]


def fmi_include_dir() -> Path:
    """The FMI 2.0 headers shipped with fmpy (never copied into this repository)."""
    return Path(fmpy.__file__).resolve().parent / "c-code"


@dataclasses.dataclass(frozen=True)
class Sources:
    """All of an FMU but its modelDescription.xml: the text of sources/ by file name (config.h
    with the GUID among them) and the GUID, from which the description follows."""

    guid: str
    files: dict[str, str]


def build_fmu(info: ModelInfo, functions: Sequence[ca.Function], out: Path, *, cc: str = "cc",
              step: float = 0.005, stop_time: float | None = None, sources: Sources | None = None) -> Path:
    """Build `out` (an .fmu) for `info`; return its path.

    functions: the CasADi Functions of the bundle; exactly one is `<identifier>_model`
    (contract.py), its outputs densified here. step: default RK4 substep of a "cs" model
    (the `step` parameter; SPEC section 3's 0.005 s unless given). stop_time: the
    DefaultExperiment's stopTime (e.g. a scenario's duration); None leaves it out. sources:
    what fmu_sources(info, functions, step=step, stop_time=stop_time) returned, when the caller
    has it already. The archive holds modelDescription.xml and sources/ (sorted), then the library.
    """
    sources = sources or fmu_sources(info, functions, step=step, stop_time=stop_time)
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="gplc-fmu-") as scratch:
        root = Path(scratch) / "fmu"
        (root / "sources").mkdir(parents=True)
        for name, text in sources.files.items():
            (root / "sources" / name).write_text(text, encoding="utf-8")
        with _compiling(root, info.identifier, cc) as compiled, _archive(out) as archive:
            _add(archive, "modelDescription.xml", description_chunks(info, sources.guid, step, stop_time),
                 level=_DESCRIPTION_LEVEL)
            for name in sorted(sources.files):
                _add(archive, f"sources/{name}", [sources.files[name]], executable=name == "build.sh")
            library = compiled()
            _check_exports(library)
            _add(archive, library.relative_to(root).as_posix(), [library.read_bytes()], executable=True)
    return out


def fmu_sources(info: ModelInfo, functions: Sequence[ca.Function], *, step: float = 0.005,
                stop_time: float | None = None) -> Sources:
    """sources/ of the FMU and its GUID, once info, step and stop_time have passed every check."""
    check_info(info, step)
    check_stop_time(info, stop_time)
    functions = _model_functions(info, functions)
    sources = _sources(info, functions)
    guid = _guid(info, step, stop_time, sources)
    sources["config.h"] = _config_h(info, guid, step)
    return Sources(guid, sources)


def fmu_files(info: ModelInfo, functions: Sequence[ca.Function], *, step: float = 0.005,
              stop_time: float | None = None) -> dict[str, str]:
    """Every text file of the FMU by its path in the archive: modelDescription.xml, sources/*."""
    sources = fmu_sources(info, functions, step=step, stop_time=stop_time)
    return {"modelDescription.xml": checked_description(info, sources.guid, step, stop_time),
            **{f"sources/{name}": text for name, text in sources.files.items()}}


def _model_functions(info: ModelInfo, functions: Sequence[ca.Function]) -> list[ca.Function]:
    """The bundle's Functions with the model densified; raise unless exactly one model."""
    name = model_name(info)
    if isinstance(functions, ca.Function):
        raise TypeError(f"functions must be a sequence of casadi.Function, e.g. [{functions.name()}]")
    if info.driver:  # the model is the driver's C; the bundle holds what it calls
        return list(functions)
    models = [f for f in functions if f.name() == name]
    if len(models) != 1:
        raise ValueError(f"model {info.identifier!r}: expected one CasADi Function named {name!r} "
                         f"among {[f.name() for f in functions]}")
    model = densified(models[0])
    check_function(info, model)
    return [model if f.name() == name else f for f in functions]


def _sources(info: ModelInfo, functions: Sequence[ca.Function]) -> dict[str, str]:
    """Every file of sources/ except config.h (which carries the GUID computed from these)."""
    hand_written = (*source_files(info), *WRAPPER_HEADERS, *DRIVER_HEADERS[info.driver])
    sources = {name: (HERE / name).read_text(encoding="utf-8") for name in hand_written}
    if info.driver:
        sources[f"{info.driver}_config.h"] = info.driver_config
    sources.update({name: (fmi_include_dir() / name).read_text(encoding="utf-8") for name in FMI_HEADERS})
    sources["build.sh"] = _build_script(info)
    banner = f"{info.identifier}: CasADi bundle of an FMI 2.0 {info.kind} FMU\n{info.generator}"
    bundle = generate_bundle(functions, info.identifier, banner)
    clashes = sorted(set(bundle) & (set(sources) | {"config.h"}))
    if clashes:
        raise ValueError(f"model {info.identifier!r}: the identifier names the CasADi bundle "
                         f"{', '.join(clashes)}, a file of the FMI wrapper; choose another identifier")
    return {**sources, **bundle}


def _guid(info: ModelInfo, step: float, stop_time: float | None, sources: dict[str, str]) -> str:
    """A GUID that changes whenever anything the FMU is made of changes, and only then."""
    digest = hashlib.sha256()
    for chunk in _fingerprint(info, step, stop_time):
        digest.update(chunk)
    for name in sorted(sources):
        digest.update(f"\0{name}\0{sources[name]}".encode())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "gplc-sym:" + digest.hexdigest())) + "}"


def _fingerprint(info: ModelInfo, step: float, stop_time: float | None) -> Iterator[bytes]:
    """Every field of `info` by name, then step and stop_time, as bytes that tell any two
    apart: the repr of plain values (str, int, float, None, tuples); a tuple of Variables as
    the repr of its length and units, then its names and its descriptions (each: their lengths
    as 8-byte integers, then their text), then its starts' doubles. Column by column: 0.08 s
    for the 260 000 Variables of 10 000 agents, where their repr took 0.3 s."""
    for field in dataclasses.fields(info):
        value = getattr(info, field.name)
        if isinstance(value, tuple) and value and isinstance(value[0], Variable):
            yield repr((field.name, len(value), [v.unit for v in value])).encode()
            for texts in ([v.name for v in value], [v.description or "" for v in value]):
                yield np.fromiter(map(len, texts), dtype=np.int64, count=len(texts)).tobytes()
                yield "".join(texts).encode()
            yield np.array([v.start for v in value], dtype=np.float64).tobytes()
        else:
            yield repr((field.name, value)).encode()
    yield repr((step, stop_time)).encode()


def _c_string(text: str) -> str:
    """A C string literal; '?' escaped so that no trigraph can form under -std=c99, \\001 (a
    name run's field, model.h) as an octal escape of three digits."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("?", "\\?").replace("\001", "\\001")
    return f'"{escaped}"'


_EMPTY_RUN = {"ModelRealRun": "{0.0, 0}", "ModelIntRun": "{0, 1, 0}", "ModelNameRun": '{"", 0, 1, 0, 0, {0}, {0}}'}


def _c_runs(declaration: str, runs: list[str]) -> str:
    """`static const <declaration>[] = {runs};`, one line per run; a run of count 0 when empty
    (C99 has no empty arrays; model.h)."""
    body = ",\n    ".join(runs) if runs else _EMPTY_RUN[declaration.split()[0]]
    return f"static const {declaration}[] = {{\n    {body}\n}};\n"


def _real_runs(values: Sequence[float]) -> list[str]:
    """{value, count} of each stretch of equal values (equal as written: 0.0 and -0.0 differ).
    Found on the doubles' bits, which are equal exactly when their reprs are (the values are
    finite, contract.check_info), so only each run's first value is written out."""
    values = np.asarray(values, dtype=np.float64)
    if len(values) == 0:
        return []
    bits = values.view(np.int64)
    firsts = np.flatnonzero(np.concatenate([[True], bits[1:] != bits[:-1]]))
    counts = np.diff(np.append(firsts, len(values)))
    return [f"{{{float(values[i])!r}, {count}}}" for i, count in zip(firsts.tolist(), counts.tolist())]


def _progressions(points: np.ndarray) -> list[tuple[list[int], list[int], int]]:
    """Cut rows of integers (points, one per row) into arithmetic progressions, greedily from
    the front: (first, step, count) each, a lone point with step 0. O(n + runs log n): a run
    ends at the first change of the difference between rows."""
    if len(points) == 0:
        return []
    points = np.asarray(points, dtype=np.int64).reshape(len(points), -1)
    diff = np.diff(points, axis=0)
    changes = np.flatnonzero((diff[1:] != diff[:-1]).any(axis=1)) + 1  # diff[m] != diff[m - 1]
    runs, i, n = [], 0, len(points)
    while i < n:
        if i == n - 1:
            runs.append((points[i].tolist(), [0] * points.shape[1], 1))
            break
        k = int(np.searchsorted(changes, i + 1))
        end = int(changes[k]) if k < len(changes) else n - 1  # the run's last point
        runs.append((points[i].tolist(), diff[i].tolist(), end - i + 1))
        i = end + 1
    return runs


def _int_runs(values: Sequence[int]) -> list[str]:
    return [f"{{{first[0]}, {step[0]}, {count}}}" for first, step, count in _progressions(np.array(values))]


_NUMBER = re.compile(r"[0-9]+")
_FIELD = re.compile(r"0|[1-9][0-9]{0,8}")
"""A number in a variable's name that its name run may count (no leading zero, < 10^9)."""


def _name_runs(names: Sequence[str]) -> list[str]:
    """model_variable_name (model.h): the names grouped by their pattern (each counted number
    replaced by \\001, the first NAME_FIELDS of them), each group cut into runs along which the
    value reference and every number advance in steps."""
    patterns, counts, values = _patterns(names)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    ids: dict[str, int] = {}
    group = np.array([ids.setdefault(p, len(ids)) for p in patterns], dtype=np.int64)
    order = np.argsort(group, kind="stable")  # by group, then by value reference
    cuts = np.flatnonzero(np.diff(group[order])) + 1
    runs = []
    for pattern, vrs in zip(ids, np.split(order, cuts)):
        points = np.column_stack([vrs, *(values[start[vrs] + j] for j in range(counts[vrs[0]]))])
        for (first_vr, *first), (vr_step, *step), count in _progressions(points):
            runs.append((first_vr, f"{{{_c_string(pattern)}, {first_vr}, {max(vr_step, 1)}, {count}, {len(first)}, "
                                   f"{{{', '.join(map(str, first or [0]))}}}, {{{', '.join(map(str, step or [0]))}}}}}"))
    return [text for _, text in sorted(runs)]


def _patterns(names: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Each name's pattern, how many numbers it counts, and all counted numbers in order
    (_name_runs): all names at once when every number counts (the 260 000 names of 10 000
    agents), name by name otherwise."""
    return _patterns_at_once(names) or _patterns_one_by_one(names)


def _patterns_at_once(names: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray] | None:
    """_patterns of all names on their UTF-8 bytes with numpy (0.09 s for the 260 000 names of
    10 000 agents, where the regular expressions' two passes took 0.2 s); None unless every
    number counts: at most NAME_FIELDS per name, each a _FIELD, and no name holds a newline or
    \001. An ASCII digit's byte occurs in UTF-8 only as that digit."""
    joined = "\n".join(names)
    if not names or "\001" in joined or joined.count("\n") != len(names) - 1:
        return None
    text = np.frombuffer(joined.encode(), dtype=np.uint8)
    digit = (text >= ord("0")) & (text <= ord("9"))
    begin = np.flatnonzero(digit & ~np.concatenate([[False], digit[:-1]]))
    length = np.flatnonzero(digit & ~np.concatenate([digit[1:], [False]])) + 1 - begin
    if ((length > 9) | ((text[begin] == ord("0")) & (length > 1))).any():  # not a _FIELD
        return None
    counts = np.bincount(np.searchsorted(np.flatnonzero(text == ord("\n")), begin), minlength=len(names))
    if counts.max() > NAME_FIELDS:
        return None
    values = np.zeros(len(begin), dtype=np.int64)
    for k in range(int(length.max(initial=0))):  # the numbers' digits, most significant first
        more = length > k
        values[more] = 10 * values[more] + text[begin[more] + k] - ord("0")
    kept = ~digit
    kept[begin] = True
    pattern = text.copy()
    pattern[begin] = 1
    return pattern[kept].tobytes().decode().split("\n"), counts, values


def _patterns_one_by_one(names: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """_patterns of any names: numbers beyond the fields, or with a leading zero, stay as written."""
    patterns, counts, numbers = [], [], []
    for name in names:
        pieces, counted = _NUMBER.split(name), []
        for k, number in enumerate(_NUMBER.findall(name)):
            field = len(counted) < NAME_FIELDS and _FIELD.fullmatch(number) is not None
            counted += [number] if field else []
            pieces[k] += "\001" if field else number
        patterns.append("".join(pieces))
        counts.append(len(counted))
        numbers += counted
    return patterns, np.array(counts, dtype=np.int64), np.array([int(n) for n in numbers], dtype=np.int64)


def _config_h(info: ModelInfo, guid: str, step: float) -> str:
    """The per-model half of the wrapper contract (model.h documents every name)."""
    model = f"gplc_{info.driver}_model" if info.driver else model_name(info)
    macros = {
        "MODEL_IDENTIFIER": _c_string(info.identifier),
        "MODEL_GUID": _c_string(guid),
        "MODEL_KIND": KIND_MACRO[info.kind],
        "MODEL_NP": str(len(info.parameters)),
        "MODEL_NX": str(len(info.states)),
        "MODEL_NU": str(len(info.inputs)),
        "MODEL_NY": str(len(info.outputs)),
        "MODEL_NZ": str(info.n_event_indicators),
        "MODEL_NM": str(info.n_relations),
        "MODEL_NW": str(info.n_noise),
        "MODEL_NOISE_SEED": str(info.noise_seed if info.n_noise > 0 else -1),
        "MODEL_NOISE_STEP": str(info.noise_step if info.n_noise > 0 else -1),
        **({"MODEL_STEP_DEFAULT": repr(float(step))} if info.kind == "cs" else {}),
        "MODEL_EVAL": model,
        **{f"MODEL_{role.upper()}": f"{model}_{role}" for role in ("work", "checkout", "release",
                                                                   "incref", "decref")},
        **({"MODEL_FAILURE": f"gplc_{info.driver}_failure"} if info.driver else {}),
    }
    return (
        f"/* config.h - the model-specific half of the FMI 2.0 wrapper for {info.identifier}.\n"
        f" * Generated by {info.generator.replace('*/', '* /')}; see model.h for every name. */\n"
        "#ifndef GPLC_CONFIG_H\n#define GPLC_CONFIG_H\n\n"
        f'#include "{info.identifier}.h"\n'
        + (f'#include "{info.driver}.h"\n' if info.driver else "") + "\n"
        + "".join(f"#define {name} {value}\n" for name, value in macros.items())
        + "\n"
        + _c_runs("ModelRealRun model_parameter_default", _real_runs([p.start for p in info.parameters]))
        + _c_runs("ModelIntRun model_positive", _int_runs(info.positive))
        + _c_runs("ModelIntRun model_state_start", _int_runs(info.state_start))
        + _c_runs("ModelRealRun model_input_start", _real_runs([u.start for u in info.inputs]))
        + _c_runs("ModelNameRun model_variable_name", _name_runs(variable_names(info)))
        + "\n#endif\n"
    )


def _build_script(info: ModelInfo) -> str:
    """sources/build.sh: rebuilds binaries/linux64/<identifier>.so from sources/ alone."""
    identifier = info.identifier
    flags = shlex.join(compile_flags())
    bundle_flags = shlex.join(compile_flags(bundle=True))
    library = f"../binaries/{PLATFORM}/{identifier}.so"
    # The hand-written sources compile strictly, the CasADi bundle with its one extra flag.
    units = [(name, flags) for name in source_files(info)] + [(f"{identifier}.c", bundle_flags)]
    objects = " ".join(f'"$OBJ/{Path(name).stem}.o"' for name, _ in units)
    return (
        "#!/bin/sh\n"
        f"# Rebuilds binaries/{PLATFORM}/{identifier}.so from this folder alone: sh sources/build.sh\n"
        "# CC selects the compiler (default cc). The flags are explained in gplc_sym/fmu/package.py.\n"
        "set -eu\n"
        'cd "$(dirname "$0")"\n'
        'CC="${CC:-cc}"\n'
        'OBJ="$(mktemp -d)"\n'
        "trap 'rm -rf \"$OBJ\"' EXIT\n"
        "# the units compile side by side; all are waited for, then any failure stops the script\n"
        'pids=""\n'
        + "".join(f'$CC {unit_flags} -c {name} -o "$OBJ/{Path(name).stem}.o" &\npids="$pids $!"\n'
                  for name, unit_flags in units)
        + 'failed=0\nfor pid in $pids; do wait "$pid" || failed=1; done\n[ "$failed" = 0 ]\n'
        + f"mkdir -p ../binaries/{PLATFORM}\n"
        f'$CC -shared -o {library} {objects} {shlex.join(_LINK_LIBS)}\n'
    )


@contextmanager
def _compiling(root: Path, identifier: str, cc: str) -> Iterator[Callable[[], Path]]:
    """Start sources/build.sh with `cc` in the background; yield a function that waits for it and
    returns the library, or raises BuildError with the compiler's output.

    The script and every compiler it starts form one process group, stopped as a whole when the
    block is left before the build ends (an error, Ctrl-C). Their output and temporary files
    (TMPDIR) go to the scratch folder around `root`, so nothing outlives the build.
    """
    scratch = root.parent
    env = {**os.environ, "CC": cc, "TMPDIR": str(scratch)}
    with open(scratch / "build.out", "wb") as stdout, open(scratch / "build.err", "wb") as stderr:
        process = subprocess.Popen(["sh", str(root / "sources" / "build.sh")], env=env, stdout=stdout,
                                   stderr=stderr, start_new_session=True)
    try:
        yield lambda: _compiled(process, root, identifier, cc)
    finally:
        _stop(process)


def _compiled(process: subprocess.Popen, root: Path, identifier: str, cc: str) -> Path:
    """Wait for build.sh; return the library or raise with the compiler's output."""
    status = process.wait()
    library = root / "binaries" / PLATFORM / f"{identifier}.so"
    if status != 0 or not library.is_file():
        output = "".join((root.parent / name).read_text(errors="replace") for name in ("build.err", "build.out"))
        raise BuildError(f"building {identifier}.so with {cc!r} failed (exit {status}):\n{output}")
    return library


def _stop(process: subprocess.Popen) -> None:
    """End build.sh's process group unless it has finished, and wait for the script."""
    if process.poll() is None:
        try:
            os.killpg(process.pid, signal.SIGTERM)
        except ProcessLookupError:  # it finished meanwhile
            pass
    process.wait()


def _check_exports(library: Path) -> None:
    """Raise unless the library exports fmi2* functions and nothing else."""
    nm = shutil.which("nm")
    if nm is None:
        raise BuildError("nm (binutils) is needed to check the exported symbols")
    result = subprocess.run([nm, "-D", "--defined-only", str(library)], capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"nm -D {library.name} failed:\n{result.stderr}")
    symbols = [line.split()[-1] for line in result.stdout.splitlines() if line.strip()]
    foreign = sorted(s for s in symbols if not s.startswith("fmi2") and s not in _LINKER_SYMBOLS)
    if foreign or not symbols:
        raise BuildError(f"{library.name} must export only fmi2* symbols; also exports: {', '.join(foreign)}")


@contextmanager
def _archive(out: Path) -> Iterator[zipfile.ZipFile]:
    """A zip archive written next to `out` and renamed onto it once complete: removed instead
    when the block fails, so `out` is never half an FMU."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as stream, zipfile.ZipFile(stream, "w") as archive:
            yield archive
        os.chmod(temporary, 0o644)
        os.replace(temporary, out)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _add(archive: zipfile.ZipFile, name: str, chunks: Iterable[str | bytes], *, executable: bool = False,
         level: int = _ZIP_LEVEL) -> None:
    """One entry from its consecutive chunks, reproducibly: a fixed date, Unix permissions,
    deflated at `level`."""
    entry = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
    entry.compress_type = zipfile.ZIP_DEFLATED
    entry._compresslevel = level  # what writestr(compresslevel=...) sets; an alias of compress_level from 3.13
    entry.create_system = 3
    entry.external_attr = (0o755 if executable else 0o644) << 16
    with archive.open(entry, "w") as stream:
        for chunk in chunks:
            stream.write(chunk.encode("utf-8") if isinstance(chunk, str) else chunk)


def build_runner(out_dir: Path, *, cc: str = "cc") -> Path:
    """Compile fmu_runner.c (a Python-free FMU driver, see its header) into `out_dir`."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runner = out_dir / "fmu_runner"
    command = [cc, *compile_flags(), "-I", str(fmi_include_dir()), str(HERE / "fmu_runner.c"),
               "-o", str(runner), "-ldl"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"building fmu_runner with {cc!r} failed:\n{result.stderr}")
    return runner
