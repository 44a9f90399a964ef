"""fmpy runs of the closed-loop FMUs into the run record (backends `fmu-cs`, `fmu-me`).

An FMU is extracted and instantiated once per process and reset between runs (a sweep sets
parameters per run, never rebuilds): instantiating per run costs more than the run itself, and
a fresh logger callback per instance is what crashes fmpy (DESIGN pitfalls), so every instance
shares one process-wide logger that keeps the FMU's error messages for the SimulationError.

Samples stream, so a long run is written as it is computed and an interrupted one keeps what
it did: a Co-Simulation FMU is stepped here, through fmpy's FMI 2.0 binding, one output interval
per fmi2DoStep (the communication points fmpy.simulate_fmu takes); Model Exchange runs in
fmpy.simulate_fmu (CVODE) in a worker thread that hands its recorded rows over in blocks.
Only Model Exchange needs fmpy's model of modelDescription.xml (6 s and 1 GB at 10 000 agents);
the other kinds read back the GUID and value references the product wrote (description.read_written).
"""

from __future__ import annotations

import atexit
import math
import queue
import shutil
import sys
import threading
from collections import deque
from ctypes import POINTER
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Real, fmi2ValueReference)

from ..laws import Law
from ..record import Samples, block_samples
from ..simulate import SimulationError
from .contract import STEP_NAME
from .description import read_written
from .variables import NOISE_STEP, law_output_names, naming

# ME runs: tight tolerances so the FMU is the accurate reference against the fixed-step RK4.
ME_TOLERANCE = 1e-10
ME_MAX_STEP = 1e-3


class FMUError(SimulationError):
    """An FMU refused a value or failed inside a run; the message carries the FMU's own log."""


_FIRST: list[str] = []
_MESSAGES: deque[str] = deque(maxlen=4)
"""The first FMU message of a run (what went wrong) and the last few (where it ended up)."""


def _log(component, instance, status, category, message) -> None:
    """The one logger of the backends' instances: keep the FMU's messages for the error we raise.

    Our wrapper formats its messages itself (a literal % arrives as %%), so no variadic
    formatting proxy is needed: fmpy's proxy is one process-wide slot, and registering a logger
    through it would steal every other instance's messages.
    """
    text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
    text = text.replace("%%", "%")
    if not _FIRST:
        _FIRST.append(text)
    else:
        _MESSAGES.append(text)


_CALLBACKS = fmi2CallbackFunctions(logger=fmi2CallbackLoggerTYPE(_log),
                                   allocateMemory=fmi2CallbackAllocateMemoryTYPE(calloc),
                                   freeMemory=fmi2CallbackFreeMemoryTYPE(free))


def fmu_messages() -> str:
    """The FMU messages logged since the last call: the first and the last few (then forgotten)."""
    text = "; ".join([*_FIRST, *_MESSAGES])
    _FIRST.clear()
    _MESSAGES.clear()
    return text


@dataclass
class LoadedFMU:
    """An extracted FMU with one live instance."""

    path: Path
    unzipdir: str
    value_reference: dict[str, int]
    instance: object
    kind: str
    model_description: object = None  # fmpy's, for Model Exchange only
    used: bool = False

    def fresh(self):
        """The instance, reset if a previous run used it."""
        if self.used:
            self.instance.reset()
        self.used = True
        fmu_messages()
        return self.instance

    def refs(self, names: list[str]) -> list[int]:
        """The value references of `names`; a KeyError naming the FMU and the missing ones."""
        missing = [n for n in names if n not in self.value_reference]
        if missing:
            raise KeyError(f"{self.path.name} has no variables {missing}")
        return [self.value_reference[n] for n in names]

    def started(self, values: dict[str, float], stop_time: float | None = None):
        """The instance, reset, with `values` set and initialized at t = 0."""
        fmu = self.fresh()
        fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
        fmu.setReal(self.refs(list(values)), list(values.values()))
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        return fmu


_LOADED: dict[Path, LoadedFMU] = {}


def load(path: Path, kind: str) -> LoadedFMU:
    """Extract and instantiate `path` (an FMU the product built) once per process."""
    path = Path(path)
    if path not in _LOADED:
        unzipdir = fmpy.extract(str(path))
        atexit.register(shutil.rmtree, unzipdir, ignore_errors=True)
        if kind == "me":
            md = fmpy.read_model_description(unzipdir)
            guid, identifier = md.guid, md.modelExchange.modelIdentifier
            refs = {v.name: v.valueReference for v in md.modelVariables}
        else:
            md = None
            written = read_written((Path(unzipdir) / "modelDescription.xml").read_text(encoding="utf-8"))
            guid, identifier, refs = written.guid, written.identifier, written.value_reference
        instance = (FMU2Model if kind == "me" else FMU2Slave)(guid=guid, unzipDirectory=unzipdir,
                                                              modelIdentifier=identifier, instanceName=path.stem)
        instance.instantiate(callbacks=_CALLBACKS)
        _LOADED[path] = LoadedFMU(path, unzipdir, refs, instance, kind, md)
    return _LOADED[path]


def start_values(law: Law, kind: str, step: float | None = None) -> dict[str, float]:
    """A run's values for the FMU's parameters: the law's, the initial state, the RK4 substep."""
    names = naming(law.is_agents)
    values = {v.name: v.start for v in names.parameters(law.controller.system.parameter_slices(), law.p)}
    if kind != "controller":
        values.update({v.name: v.start for v in names.initial_state(law.q0, law.qd0)})
    if kind == "cs" and step is not None:
        values[STEP_NAME] = step
    if law.seed is not None and kind != "cs":  # the step a noisy law's draws are held over
        values[NOISE_STEP] = law.parameters["step"]
    return values


def output_names(law: Law) -> list[str]:
    """What a closed-loop run records: the states, the forces, then the law's outputs."""
    names = naming(law.is_agents)
    return [v.name for v in names.states(law.n) + names.forces(law.n)] + law_output_names(len(law.names))


def to_samples(rows: np.ndarray, law: Law) -> Samples:
    """Recorded rows (columns: time, then output_names(law)) as one Samples block."""
    rows = np.asarray(rows, float).reshape(-1, 1 + len(output_names(law)))
    n, m = law.n, len(law.names)
    cols = iter(np.split(rows[:, 1:], np.cumsum([n, n, 1, n, n, 1, 1, 1, m, m]), axis=1))
    q, qd, energy, f_c, f, count, reg, dropped, lam, g, active = (next(cols) for _ in range(11))
    return Samples(time=rows[:, 0], q=q, qd=qd, control_force=f_c, applied_force=f, energy=energy[:, 0],
                   active_count=count[:, 0].round().astype(np.int32), regularized=(reg[:, 0] > 0.5).astype(np.uint8),
                   dropped_count=dropped[:, 0].round().astype(np.int32), value=g, multiplier=lam,
                   active=(active > 0.5).astype(np.uint8))


def fmu_samples(law: Law, scenario, kind: str, path: Path, stop: Callable[[], bool] = lambda: False
                ) -> Iterator[Samples]:
    """The sample blocks of a run of the closed-loop FMU at `path` (kind "cs" or "me")."""
    loaded = load(path, kind)
    if kind == "cs":
        blocks = _stepped(loaded, law, scenario, stop, block_samples(law.n))
    else:
        kwargs = dict(stop_time=scenario.duration, output_interval=scenario.output_interval,
                      start_values=start_values(law, kind, scenario.step),
                      # a dict: fmpy tests each model variable for membership, a list makes that O(N^2)
                      output=dict.fromkeys(output_names(law)), model_description=loaded.model_description,
                      fmu_instance=loaded.fresh(), solver="CVode", relative_tolerance=ME_TOLERANCE,
                      step_size=ME_MAX_STEP, record_events=False)
        blocks = _streamed(loaded, kwargs, stop, block_samples(law.n))
    for rows in blocks:
        block = to_samples(rows, law)
        _check_finite(block, law, loaded)
        yield block


def _stepped(loaded: LoadedFMU, law: Law, scenario, stop: Callable[[], bool], block: int) -> Iterator[np.ndarray]:
    """A Co-Simulation run, one fmi2DoStep per output interval from t = 0 to the duration, its
    rows (time, outputs) handed over in arrays of `block` rows: fmpy.simulate_fmu's
    communication points (t_k = k * interval, the last one clipped to the duration), so the
    same results. fmi2GetReal writes each row straight into the array (fmpy's getReal makes a
    list of Python floats: 3.5 MB per sample of 10 000 robots)."""
    names = output_names(law)
    outputs = (fmi2ValueReference * len(names))(*loaded.refs(names))
    interval, stop_time, t, steps = scenario.output_interval, scenario.duration, 0.0, 0
    rows, filled = np.empty((block, 1 + len(names))), 0

    def sample() -> None:
        nonlocal filled
        rows[filled, 0] = t
        fmu.fmi2GetReal(fmu.component, outputs, len(names), rows[filled, 1:].ctypes.data_as(POINTER(fmi2Real)))
        filled += 1

    try:
        fmu = loaded.started(start_values(law, "cs", scenario.step), stop_time)
        sample()
        while not (t > stop_time or math.isclose(t, stop_time)):
            regular = (steps + 1) * interval
            point = stop_time if regular > stop_time and not math.isclose(regular, stop_time) else regular
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=point - t)
            t = point
            steps += math.isclose(t, regular)
            sample()
            if filled == block:
                yield rows
                rows, filled = np.empty_like(rows), 0
            if stop():
                break
        fmu.terminate()
    except FMICallException as exc:
        detail = fmu_messages()
        raise FMUError(f"{loaded.path.name}: failed after t = {t:.6g} s: {exc}"
                       + (f" ({detail})" if detail else "")) from exc
    if filled:
        yield rows[:filled]


def _streamed(loaded: LoadedFMU, kwargs: dict, stop: Callable[[], bool], block: int) -> Iterator[list]:
    """fmpy.simulate_fmu in a worker thread, its recorded rows handed over in blocks of `block`.

    Leaving the iterator early (an error downstream), or stop() turning true, stops the
    simulation at its next step and joins the thread; the rows so far are handed over.
    """
    blocks: queue.Queue = queue.Queue(maxsize=4)
    halt = threading.Event()
    reached = [0.0]

    def step_finished(time, recorder) -> bool:
        reached[0] = time
        if len(recorder.rows) >= block:
            taken = recorder.rows[:]
            del recorder.rows[:len(taken)]
            blocks.put(("rows", taken))
        return not (halt.is_set() or stop())

    def work() -> None:
        try:
            rest = fmpy.simulate_fmu(loaded.unzipdir, step_finished=step_finished, **kwargs)
            blocks.put(("rows", [tuple(r) for r in rest]))
            blocks.put(("done", None))
        except Exception as exc:  # fmpy raises FMICallException and plain Exception
            blocks.put(("error", exc))

    thread = threading.Thread(target=work, name=f"fmpy {loaded.path.name}", daemon=True)
    hook = sys.unraisablehook
    # fmpy's solver callbacks raise inside ctypes after an FMU error; Python would print each as
    # "Exception ignored ...": the FMU's own message is what we report
    sys.unraisablehook = lambda unraisable: _MESSAGES.append(str(unraisable.exc_value))
    thread.start()
    try:
        while True:
            try:
                what, item = blocks.get(timeout=0.2)  # a timeout keeps the main thread interruptible
            except queue.Empty:
                continue
            if what == "done":
                return
            if what == "error":
                detail = fmu_messages()
                raise FMUError(f"{loaded.path.name}: failed after t = {reached[0]:.6g} s: {item}"
                               + (f" ({detail})" if detail else "")) from item
            if item:
                yield item
    finally:
        halt.set()
        sys.unraisablehook = hook
        while thread.is_alive():  # drain so a blocked put cannot keep the thread waiting
            try:
                blocks.get(timeout=0.05)
            except queue.Empty:
                pass
        thread.join()


def _check_finite(block: Samples, law: Law, loaded: LoadedFMU) -> None:
    state = np.hstack([block.q, block.qd])
    bad = ~np.isfinite(state)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise FMUError(f"{loaded.path.name}: the state became non-finite at t = {block.time[k]:.6g} s "
                       f"for {law.layout.coordinate_label(int(i) % law.n)}")
    if not (np.isfinite(block.control_force).all() and np.isfinite(block.energy).all()):
        raise FMUError(f"{loaded.path.name}: non-finite control force or energy in the result")
