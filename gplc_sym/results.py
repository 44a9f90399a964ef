"""The HDF5 run file (SPEC section 5): one file per run, written and read only here.

The writer appends blocks of samples as the simulation produces them and flushes the file after
every write, so a run that is killed leaves a readable file whose root attribute ``complete``
is False. A run that fails with an exception inside ``with RunWriter(...)`` leaves no file, so
a result file on disk is either a finished run or visibly an interrupted one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from .formulations import NORM_BASED, formulation_name

FORMAT, FORMAT_VERSION = "gplc-run", 1
BACKENDS = ("python", "fmu-cs", "fmu-me")
BUFFER_ROWS = 256
"""Samples held in memory before one write: a write per sample would dominate a fast run."""

SERIES = {  # dataset: (dtype, unit)
    "time": (np.float64, "s"),
    "position": (np.float64, "m"),
    "velocity": (np.float64, "m/s"),
    "control_force": (np.float64, "N"),
    "energy": (np.float64, "J"),
    "active_count": (np.int32, "1"),
}
CONSTRAINT_SERIES = ("value", "multiplier", "active")


class ResultExistsError(FileExistsError):
    """The result file is already there; runs are not overwritten by accident."""

    def __init__(self, path: str | Path):
        super().__init__(f"{path}: result file exists; pass force=True (--force) to overwrite")


@dataclass
class Run:
    """A whole run in memory, as :func:`read_run` returns it."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    control_force: np.ndarray
    energy: np.ndarray
    active_count: np.ndarray
    attrs: dict
    parameters: dict
    constraint_names: list[str] | None = None
    constraint_value: np.ndarray | None = None
    constraint_multiplier: np.ndarray | None = None
    constraint_active: np.ndarray | None = None


def parameters_of(scenario) -> dict:
    """The ``parameters`` group of a run of ``scenario`` (a gplc_sym.scenario.Scenario).

    Mass and buffer are per agent, as run (defaults already applied); ``buffer_shape`` says how
    to read ``buffer``: circles of radius r_x for norm-based formulations, rectangles otherwise.
    """
    return {
        "duration": scenario.duration,
        "step": scenario.step,
        "output_interval": scenario.output_interval,
        "omega": scenario.omega,
        "zeta": scenario.zeta,
        "mass": np.array([agent.mass for agent in scenario.agents], dtype=np.float64),
        "buffer": np.array([agent.buffer for agent in scenario.agents], dtype=np.float64).reshape(-1, 2),
        "buffer_shape": "circle" if _norm_based(scenario.formulation) else "rectangle",
    }


class RunWriter:
    """Writes one run file; use as a context manager, ``append`` blocks, ``close`` at the end."""

    def __init__(
        self,
        path: str | Path,
        *,
        formulation: str,
        backend: str,
        scenario: str,
        parameters: dict,
        n_agents: int,
        constraint_names: Sequence[str] | None = None,
        force: bool = False,
        version: str = "0.1.0",
    ):
        self.path = Path(path)
        formulation = formulation_name(formulation)
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; accepted: {', '.join(BACKENDS)}")
        if self.path.exists() and not force:
            raise ResultExistsError(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.n_agents = n_agents
        self.n_constraints = None if constraint_names is None else len(constraint_names)
        self._datasets: dict[str, h5py.Dataset] = {}
        self._pending: dict[str, list[np.ndarray]] = {}
        self._pending_rows = 0
        # The 1.8 format stores large attributes (mass and buffer of thousands of agents) densely;
        # the default earliest format caps an object header message at 64 KiB.
        self._file = h5py.File(self.path, "w", libver=("v108", "v108"))
        try:
            self._write_header(formulation, backend, scenario, parameters, version)
            self._create_series(formulation, constraint_names)
            self._file.flush()
        except BaseException:
            self._discard()
            raise

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, exc_type, exc, traceback) -> bool:
        if exc_type is None:
            self.close()
        else:
            self._discard()
        return False

    def append(self, time, position, velocity, control_force, energy, active_count,
               value=None, multiplier=None, active=None) -> None:
        """Add k samples; every argument is a block whose leading axis has length k.

        Samples are held in memory until BUFFER_ROWS have accumulated (or ``flush``/``close``).
        """
        if not self._file.id.valid:
            raise ValueError(f"{self.path}: writer is closed")
        blocks = {"time": time, "position": position, "velocity": velocity,
                  "control_force": control_force, "energy": energy, "active_count": active_count}
        blocks.update(self._constraint_blocks(value, multiplier, active))
        arrays = {name: np.asarray(block, dtype=self._datasets[name].dtype) for name, block in blocks.items()}
        rows = arrays["time"].shape[0] if arrays["time"].ndim else 0
        for name, array in arrays.items():  # check all before buffering any, or rows would misalign
            expected = (rows, *self._datasets[name].shape[1:])
            if array.shape != expected:
                raise ValueError(f"{self.path}: {name} block has shape {array.shape}, expected {expected}")
        for name, array in arrays.items():
            self._pending.setdefault(name, []).append(array)
        self._pending_rows += rows
        if self._pending_rows >= BUFFER_ROWS:
            self.flush()

    def flush(self) -> None:
        """Write the buffered samples and flush the file, so that it is readable if killed now."""
        for name, arrays in self._pending.items():
            dataset = self._datasets[name]
            block = np.concatenate(arrays)
            start = dataset.shape[0]
            dataset.resize(start + len(block), axis=0)
            dataset[start:] = block
        self._pending.clear()
        self._pending_rows = 0
        self._file.flush()

    def close(self) -> None:
        """Write what is left, mark the run complete and close; closing twice is harmless."""
        if not self._file.id.valid:
            return
        self.flush()
        self._file.attrs["complete"] = True
        self._file.close()

    def _write_header(self, formulation: str, backend: str, scenario: str, parameters: dict,
                      version: str) -> None:
        attrs = self._file.attrs
        attrs["format"] = FORMAT
        attrs["format_version"] = FORMAT_VERSION
        attrs["gplc_sym_version"] = version
        attrs["formulation"] = formulation
        attrs["backend"] = backend
        attrs["scenario"] = scenario
        attrs["created"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        attrs["complete"] = False
        group = self._file.create_group("parameters")
        for key, value in parameters.items():
            group.attrs[key] = value

    def _create_series(self, formulation: str, constraint_names: Sequence[str] | None) -> None:
        row = {"time": (), "energy": (), "active_count": ()}
        for name, (dtype, unit) in SERIES.items():
            self._create(name, row.get(name, (self.n_agents, 2)), dtype, unit)
        if constraint_names is None:
            return
        names = self._file.create_dataset("constraints/name", data=list(constraint_names),
                                          dtype=h5py.string_dtype("utf-8"), shape=(len(constraint_names),))
        names.attrs["unit"] = ""  # labels, not quantities
        value_unit, multiplier_unit = ("m^2", "N/m") if _norm_based(formulation) else ("m", "N")
        units = {"value": value_unit, "multiplier": multiplier_unit, "active": "1"}
        dtypes = {"value": np.float64, "multiplier": np.float64, "active": np.uint8}
        for name in CONSTRAINT_SERIES:
            self._create(name, (len(constraint_names),), dtypes[name], units[name], "constraints/")

    def _create(self, name: str, row_shape: tuple[int, ...], dtype, unit: str, group: str = "") -> None:
        """An empty, growable dataset; chunks of BUFFER_ROWS rows match the write size."""
        chunks = (BUFFER_ROWS, *row_shape) if all(row_shape) else True  # a zero-width row cannot be a chunk
        dataset = self._file.create_dataset(group + name, shape=(0, *row_shape), maxshape=(None, *row_shape),
                                            dtype=dtype, chunks=chunks)
        dataset.attrs["unit"] = unit
        self._datasets[name] = dataset

    def _discard(self) -> None:
        """Close and delete the file: a run that failed must not look like a result."""
        self._file.close()
        self.path.unlink(missing_ok=True)

    def _constraint_blocks(self, value, multiplier, active) -> dict:
        given = {"value": value, "multiplier": multiplier, "active": active}
        if self.n_constraints is None:
            if any(block is not None for block in given.values()):
                raise ValueError(f"{self.path}: constraint blocks given, "
                                 "but the writer was made without constraint_names")
            return {}
        missing = [name for name, block in given.items() if block is None]
        if missing:
            raise ValueError(f"{self.path}: constraint blocks missing: {', '.join(missing)}")
        return given


def read_run(path: str | Path) -> Run:
    """Read a whole run file; a file that is not a gplc-run of this version is a ValueError."""
    try:
        handle = h5py.File(path, "r")
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 file: {exc}") from None
    with handle:
        attrs = _plain(dict(handle.attrs))
        if attrs.get("format") != FORMAT or attrs.get("format_version") != FORMAT_VERSION:
            found = f"format={attrs.get('format')!r}, format_version={attrs.get('format_version')!r}"
            raise ValueError(f"{path}: not a {FORMAT} file version {FORMAT_VERSION} ({found})")
        try:
            return _read_datasets(handle, attrs)
        except KeyError as exc:
            raise ValueError(f"{path}: damaged {FORMAT} file: {exc}") from None


def _read_datasets(handle: h5py.File, attrs: dict) -> Run:
    run = Run(**{name: handle[name][()] for name in SERIES}, attrs=attrs,
              parameters=_plain(dict(handle["parameters"].attrs)))
    if "constraints" in handle:
        group = handle["constraints"]
        run.constraint_names = list(group["name"].asstr()[()])
        run.constraint_value = group["value"][()]
        run.constraint_multiplier = group["multiplier"][()]
        run.constraint_active = group["active"][()]
    return run


def _plain(attrs: dict) -> dict:
    """numpy scalars from HDF5 attributes as Python values, so that ``attrs["complete"] is True``."""
    return {key: value.item() if isinstance(value, np.generic) else value for key, value in attrs.items()}


def _norm_based(formulation: str) -> bool:
    return formulation_name(formulation) in NORM_BASED
