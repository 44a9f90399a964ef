"""The HDF5 run file (SPEC 5): one file per run, written and read only here.

No data is ever lost or half-written under the final name. The writer fills a temporary file
beside the target, flushing after every block, and only a complete run is renamed into place
(atomically, so two runs racing for one path each leave a whole file, the later one winning).
A run that fails or runs out of disk deletes its temporary file and leaves any earlier file at
the target untouched; an interrupted run (SIGINT, SIGTERM: see `Interrupted`) keeps what it
computed as `RUN.partial.h5` with `complete` = false. A killed run (SIGKILL) leaves only its
hidden temporary file, readable and marked incomplete. Readers warn on an incomplete file.
"""

from __future__ import annotations

import errno
import os
import resource
import stat
import tempfile
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from .record import BY_NAME, FIELDS, OPTIONAL_IN_VERSION_1, ROW_FIELDS, Layout, Samples

FORMAT, FORMAT_VERSION = "gplc-run", 2
READABLE_VERSIONS = (1, 2)
ROOM_MARGIN = 1 << 20
"""Bytes kept free beyond twice a block: HDF5's metadata and chunk index grow with the file."""
BUFFER_ROWS = 256
"""Samples held in memory before one write: a write per sample would dominate a fast run."""
BUFFER_BYTES = 1 << 24
"""...or fewer when they hold more than this (16 MB): 256 samples of 10 000 robots are 225 MB."""
CHUNK_BYTES = 1 << 20
"""Target size of one HDF5 chunk: large enough to compress well, small enough to stay cheap."""


class ResultExistsError(FileExistsError):
    """The result file is already there; runs are not overwritten by accident."""

    def __init__(self, path: str | Path):
        super().__init__(f"{path}: result file exists; pass --force to overwrite it")


class OutputPathError(ValueError):
    """The output path cannot hold a result file (a directory, a device ...): bad input."""


class ResultWriteError(OSError):
    """Writing the result failed (disk full, I/O error); nothing was left under the final name.

    `library_broken`: an HDF5 call failed, after which the HDF5 library may crash the process
    when it shuts down; the command line then ends the process itself (os._exit).
    """

    library_broken = False


class Interrupted(Exception):
    """The run was asked to stop (SIGINT or SIGTERM); what it computed is kept as a partial file."""


PLAIN_FIELDS = ("time", "q", "qd", "energy", "active_count", "regularized", "dropped_count")
"""Fields a Run gives as the samples hold them (the coordinates' fields are reshaped for agents)."""


class IncompleteRunWarning(UserWarning):
    """A result file whose run did not finish: its samples stop early."""


def partial_path(path: str | Path) -> Path:
    """Where an interrupted run keeps its samples: RUN.h5 -> RUN.partial.h5."""
    path = Path(path)
    return path.with_name(f"{path.stem if path.suffix == '.h5' else path.name}.partial.h5")


def check_output_path(path: str | Path, force: bool) -> Path:
    """The file a result at `path` is written to; raise unless it may be written.

    A symlink is followed (the result replaces its target, as `cp` would); anything that is
    not a regular file (a directory, a device, a FIFO) is refused, never deleted.
    """
    path = Path(path)
    target = path.resolve() if path.is_symlink() else path
    if target.exists() or target.is_symlink():
        if not stat.S_ISREG(target.stat().st_mode):
            raise OutputPathError(f"{path}: exists and is not a regular file; give a file name for the result")
        if not force:
            raise ResultExistsError(path)
    if target.parent.exists() and not target.parent.is_dir():
        raise OutputPathError(f"{path}: {target.parent} is not a directory")
    return target


class RunWriter:
    """Writes one run file; use as a context manager, `append` Samples blocks.

    Leaving the block normally completes the run (rename into place); `Interrupted` or
    KeyboardInterrupt keeps a partial file and re-raises; any other exception deletes the
    temporary file and re-raises.
    """

    def __init__(self, path: str | Path, *, formulation: str, backend: str, scenario: str, parameters: dict,
                 layout: Layout, constraint_names: Sequence[str] | None = None,
                 row_units: tuple[str, str] = ("", ""), obstacles: dict | None = None,
                 force: bool = False, version: str = "0.1.0"):
        if not backend:
            raise ValueError("backend must be named")
        self.path = Path(path)
        self.target = check_output_path(self.path, force)
        self.force = force
        self.layout = layout
        self.n_rows = None if constraint_names is None else len(constraint_names)
        self._pending: list[Samples] = []
        self._pending_rows = self._pending_bytes = 0
        self.target.parent.mkdir(parents=True, exist_ok=True)
        fd, temporary = tempfile.mkstemp(dir=self.target.parent, prefix=f".{self.target.name}.", suffix=".tmp")
        os.close(fd)
        self.temporary = Path(temporary)
        try:
            self._ensure_room(0)
            # The 1.8 format stores large attributes densely (the default caps a header message at 64 KiB).
            self._file = h5py.File(self.temporary, "w", libver=("v108", "v108"))
            self._write_header(formulation, backend, scenario, parameters, obstacles, version)
            self._datasets = self._create_series(constraint_names, row_units)
            self._file.flush()
        except BaseException as exc:
            self.discard()
            raise _write_error(self.path, exc) from exc

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, exc_type, exc, traceback) -> bool:
        if exc_type is None:
            self.close()
        elif issubclass(exc_type, (Interrupted, KeyboardInterrupt)):
            self.keep_partial()
        else:
            self.discard()
        return False

    def append(self, block: Samples) -> None:
        """Add a block of samples; held in memory until BUFFER_ROWS or BUFFER_BYTES accumulated."""
        if not self._file.id.valid:
            raise ValueError(f"{self.path}: writer is closed")
        if self.n_rows is None:
            block = block.without_rows()
        block = block.typed()
        self._check_shapes(block)
        self._pending.append(block)
        self._pending_rows += len(block)
        self._pending_bytes += sum(getattr(block, name).nbytes for name in self._datasets)
        if self._pending_rows >= BUFFER_ROWS or self._pending_bytes >= BUFFER_BYTES:
            self.flush()

    def flush(self) -> None:
        """Write the buffered samples and flush the file, so that it is readable if killed now."""
        if not self._pending:
            return
        block, nbytes = Samples.concatenate(self._pending), self._pending_bytes
        self._pending, self._pending_rows, self._pending_bytes = [], 0, 0
        self._ensure_room(nbytes)
        try:
            for name, dataset in self._datasets.items():
                data = self._file_shape(name, getattr(block, name))
                start = dataset.shape[0]
                dataset.resize(start + len(data), axis=0)
                dataset[start:] = data
            self._file.flush()
        except (OSError, RuntimeError) as exc:
            raise _write_error(self.path, exc) from exc

    def _ensure_room(self, nbytes: int) -> None:
        """Refuse a write the disk or the file-size limit cannot take, before HDF5 tries it.

        A write that fails inside HDF5 leaves the library in a state where closing or even
        freeing its objects crashes the process; running out of room is the common cause, so it
        is checked first, with a margin for HDF5's own metadata.
        """
        needed = 2 * nbytes + ROOM_MARGIN
        folder = os.statvfs(self.temporary.parent)
        free = folder.f_bavail * folder.f_frsize
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        size = self.temporary.stat().st_size
        if free < needed or (limit != resource.RLIM_INFINITY and size + needed > limit):
            why = (f"{os.strerror(errno.ENOSPC)}: {free / 1e6:.3g} MB free" if free < needed
                   else f"{os.strerror(errno.EFBIG)}: the file-size limit is {limit / 1e6:.3g} MB")
            raise ResultWriteError(f"{self.path}: writing the result failed ({why}, {needed / 1e6:.3g} MB needed "
                                   f"for the next block); nothing was written there")

    def close(self) -> Path:
        """Write what is left, mark the run complete and move it to its final name."""
        if not self._file.id.valid:
            return self.path
        try:
            self.flush()
            self._ensure_room(0)
            self._file.attrs["complete"] = True
            self._file.close()
            _fsync(self.temporary)
            os.chmod(self.temporary, _mode_for(self.target))
            if self.force:
                os.replace(self.temporary, self.target)
            else:  # a file that appeared meanwhile is not ours to replace
                os.link(self.temporary, self.target)
                self.temporary.unlink()
        except FileExistsError:
            self.discard()
            raise ResultExistsError(self.path) from None
        except BaseException as exc:
            self.discard()
            raise _write_error(self.path, exc) from exc
        return self.path

    def keep_partial(self) -> Path | None:
        """Keep what was computed as RUN.partial.h5 (complete = false); None if that failed too."""
        try:
            self.flush()
            self._file.close()
            destination = partial_path(self.target)
            os.replace(self.temporary, destination)
            return destination
        except (OSError, ResultWriteError):
            self.discard()
            return None

    @property
    def partial(self) -> Path:
        return partial_path(self.target)

    # ------------------------------------------------------------------ layout

    def _write_header(self, formulation: str, backend: str, scenario: str, parameters: dict,
                      obstacles: dict | None, version: str) -> None:
        attrs = self._file.attrs
        attrs.update(format=FORMAT, format_version=FORMAT_VERSION, gplc_sym_version=version,
                     formulation=formulation, backend=backend, scenario=scenario,
                     created=datetime.now(timezone.utc).isoformat(timespec="seconds"), complete=False)
        _write_table(self._file.create_group("parameters"), parameters)
        if obstacles:
            _write_table(self._file.create_group("obstacles"), obstacles)

    def _create_series(self, constraint_names: Sequence[str] | None, row_units: tuple[str, str]) -> dict:
        units = {"value": row_units[0], "multiplier": row_units[1]}
        datasets = {}
        for f in FIELDS:
            if f.width == "row" and constraint_names is None:
                continue
            if f.name == "dropped_count" and not self.layout.is_agents:
                continue  # neighbours are an agent notion (SPEC 8 lists a System's datasets)
            shape = self.layout.row_shape(f, self.n_rows or 0)
            datasets[f.name] = self._create(self.layout.dataset(f), shape, f.dtype,
                                            self.layout.unit(f, units.get(f.name, "")))
        if constraint_names is not None:
            names = self._file.create_dataset("constraints/name", data=list(constraint_names),
                                              dtype=h5py.string_dtype("utf-8"), shape=(len(constraint_names),))
            names.attrs["unit"] = ""  # labels, not quantities
        return datasets

    def _create(self, name: str, row_shape: tuple[int, ...], dtype, unit: str) -> h5py.Dataset:
        """An empty dataset growing along time, chunked to about CHUNK_BYTES and compressed."""
        if all(row_shape):
            row_bytes = int(np.prod(row_shape)) * np.dtype(dtype).itemsize
            rows = max(1, min(BUFFER_ROWS, CHUNK_BYTES // row_bytes))
            options = dict(chunks=(rows, *row_shape), compression="gzip", compression_opts=1, shuffle=True)
        else:
            options = dict(chunks=True)  # a zero-width row cannot be a chunk
        dataset = self._file.create_dataset(name, shape=(0, *row_shape), maxshape=(None, *row_shape),
                                            dtype=dtype, **options)
        dataset.attrs["unit"] = unit
        return dataset

    def _file_shape(self, name: str, data: np.ndarray) -> np.ndarray:
        return data.reshape(len(data), *self._datasets[name].shape[1:])

    def _check_shapes(self, block: Samples) -> None:
        """Every field of the block must fit its dataset (checked before buffering anything)."""
        k = len(block)
        for name, dataset in self._datasets.items():
            data = getattr(block, name)
            if data is None:
                raise ValueError(f"{self.path}: {name} missing from the block")
            if data.shape[0] != k or int(np.prod(data.shape[1:])) != int(np.prod(dataset.shape[1:])):
                raise ValueError(f"{self.path}: {name} block has shape {data.shape}, "
                                 f"expected ({k}, {', '.join(map(str, dataset.shape[1:]))})")

    def discard(self) -> None:
        """Close and delete the temporary file: a run that failed must not look like a result."""
        try:
            if getattr(self, "_file", None) is not None and self._file.id.valid:
                self._file.close()
        except Exception:
            pass
        self.temporary.unlink(missing_ok=True)


TABLE_UNITS = {"mass": "kg", "buffer": "m", "radius": "m", "goal": "m", "goal_tolerance": "m",
               "max_speed": "m/s", "relax_time": "s", "center": "m", "half_size": "m"}
"""Units of the per-agent and per-obstacle datasets; anything else (a System's own parameter,
labels) has the unit ""."""


def _write_table(group: h5py.Group, table: dict) -> None:
    """Scalars and strings as attributes; arrays (per agent, per obstacle) as datasets."""
    for key, value in table.items():
        if isinstance(value, (str, bytes, int, float, bool, np.generic)):
            group.attrs[key] = value
            continue
        if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
            dataset = group.create_dataset(key, data=list(value), dtype=h5py.string_dtype("utf-8"))
        else:
            dataset = group.create_dataset(key, data=np.asarray(value, dtype=np.float64))
        dataset.attrs["unit"] = TABLE_UNITS.get(key, "")


def _read_table(group: h5py.Group) -> dict:
    table = _plain(dict(group.attrs))
    for key, dataset in group.items():
        table[key] = dataset.asstr()[()] if h5py.check_string_dtype(dataset.dtype) else dataset[()]
    return table


def _write_error(path: Path, exc: BaseException) -> BaseException:
    """The error to raise for a failed write: disk trouble gets a plain message."""
    if isinstance(exc, (ResultWriteError, ResultExistsError, OutputPathError, Interrupted, KeyboardInterrupt)):
        return exc
    if isinstance(exc, (OSError, RuntimeError)):  # h5py raises both for a failed write
        reason = getattr(exc, "strerror", None) or _hdf5_reason(str(exc))
        error = ResultWriteError(f"{path}: writing the result failed ({reason}); nothing was written there")
        error.library_broken = "h5py" in type(exc).__module__ or isinstance(exc, RuntimeError)
        return error
    return exc


def _hdf5_reason(text: str) -> str:
    """The system's reason in an HDF5 message ("... error message = 'File too large', ..."), else its first line."""
    marker = "error message = '"
    if marker in text:
        return text.split(marker, 1)[1].split("'", 1)[0]
    return text.splitlines()[0] if text else "unknown error"


def _mode_for(target: Path) -> int:
    """The permissions a new result gets: those of the file it replaces, else what the umask
    allows (the temporary file was made private, 0600, while it was incomplete)."""
    if target.exists():
        return stat.S_IMODE(target.stat().st_mode)
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync(path: Path) -> None:
    """Make the finished file durable before it takes the final name."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# ---------------------------------------------------------------------- reading


@dataclass
class Run:
    """A whole run in memory, as `read_run` returns it: the samples and what describes them."""

    samples: Samples
    layout: Layout
    attrs: dict
    parameters: dict
    constraint_names: list[str] | None = None
    obstacles: dict = field(default_factory=dict)
    path: str = ""

    def _coords(self, data: np.ndarray | None) -> np.ndarray | None:
        if data is None:
            return None
        return data.reshape(len(data), self.layout.n_agents, 2) if self.layout.is_agents else data

    def __getattr__(self, name: str):
        """time, q, qd, energy, active_count, regularized, dropped_count: the samples' own fields."""
        if name in PLAIN_FIELDS:
            return getattr(self.samples, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def position(self) -> np.ndarray:
        """(n, N, 2) of an agent run; a System run has no positions."""
        if not self.layout.is_agents:
            raise AttributeError(f"{self.path}: a system run has coordinates q, not agent positions")
        return self._coords(self.samples.q)

    @property
    def velocity(self) -> np.ndarray:
        if not self.layout.is_agents:
            raise AttributeError(f"{self.path}: a system run has velocities qd, not agent velocities")
        return self._coords(self.samples.qd)

    @property
    def control_force(self) -> np.ndarray:
        return self._coords(self.samples.control_force)

    @property
    def applied_force(self) -> np.ndarray | None:
        return self._coords(self.samples.applied_force)

    def _rows(self, name: str) -> np.ndarray | None:
        return getattr(self.samples, name) if self.constraint_names is not None else None

    constraint_value = property(lambda self: self._rows("value"))
    constraint_multiplier = property(lambda self: self._rows("multiplier"))
    constraint_active = property(lambda self: self._rows("active"))

    @property
    def complete(self) -> bool:
        return bool(self.attrs.get("complete"))


def read_run(path: str | Path, warn: bool = True) -> Run:
    """Read a whole run file (format_version 1 or 2); anything else is a ValueError.

    An incomplete file (an interrupted or killed run) is read, with an IncompleteRunWarning.
    """
    try:
        handle = h5py.File(path, "r")
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 file: {exc}") from None
    with handle:
        attrs = _plain(dict(handle.attrs))
        if attrs.get("format") != FORMAT or attrs.get("format_version") not in READABLE_VERSIONS:
            found = f"format={attrs.get('format')!r}, format_version={attrs.get('format_version')!r}"
            raise ValueError(f"{path}: not a {FORMAT} file of version "
                             f"{' or '.join(map(str, READABLE_VERSIONS))} ({found})")
        try:
            run = _read_datasets(handle, attrs, str(path))
        except KeyError as exc:
            raise ValueError(f"{path}: damaged {FORMAT} file: {exc}") from None
    if warn and not run.complete:
        warnings.warn(f"{path}: incomplete run (complete = false): it stops at t = "
                      f"{run.time[-1] if len(run.time) else 0:.6g} s", IncompleteRunWarning, stacklevel=2)
    return run


def _read_datasets(handle: h5py.File, attrs: dict, path: str) -> Run:
    agents = "position" in handle
    coordinates = handle["position" if agents else "q"]
    layout = (Layout.agents(coordinates.shape[1]) if agents else Layout(coordinates.shape[1]))
    rows = "constraints" in handle
    n = coordinates.shape[0]
    data = {}
    for f in FIELDS:
        name = layout.dataset(f)
        if name in handle:
            array = handle[name][()]
            data[f.name] = array.reshape(n, layout.n_coordinates) if f.width == "coord" else array
        elif f.width == "row":
            data[f.name] = np.zeros((n, 0), dtype=f.dtype)
        elif f.name in OPTIONAL_IN_VERSION_1:
            data[f.name] = None
        else:
            raise KeyError(name)
    lengths = {len(v) for v in data.values() if v is not None}
    if len(lengths) > 1:
        raise KeyError(f"datasets of different lengths {sorted(lengths)}")
    return Run(Samples(**data), layout, attrs, _read_table(handle["parameters"]),
               list(handle["constraints/name"].asstr()[()]) if rows else None,
               _read_table(handle["obstacles"]) if "obstacles" in handle else {}, path)


def _plain(attrs: dict) -> dict:
    """numpy scalars from HDF5 attributes as Python values, so that `attrs["complete"] is True`."""
    return {key: value.item() if isinstance(value, np.generic) else value for key, value in attrs.items()}


__all__ = ["FORMAT", "FORMAT_VERSION", "BUFFER_ROWS", "BY_NAME", "ROW_FIELDS", "Run", "RunWriter", "read_run",
           "ResultExistsError", "ResultWriteError", "OutputPathError", "Interrupted", "IncompleteRunWarning",
           "partial_path", "check_output_path"]
