"""One straight path from a scenario to its HDF5 result, for every backend and every law.

scenario -> Law (laws.py) -> a backend's stream of Samples blocks -> RunWriter (results.py).
The backends are registered here, where they are dispatched: each is a function
(law, scenario) -> Iterator[Samples].

A run asked to stop (SIGINT, SIGTERM) keeps what it computed as RUN.partial.h5: the signal
only records the request, the backend ends after its current sample and the run stops between
blocks, never in the middle of writing one, so every dataset of the partial file has the same
length and no stop is lost.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from . import __version__
from .laws import Law, law_of
from .progress import progress as reporter
from .record import Samples
from .results import Interrupted, RunWriter
from .simulate import rk4

Backend = Callable[[Law, object, Callable[[], bool]], Iterator[Samples]]
"""(law, scenario, stop) -> sample blocks; a backend ends early, after a whole sample, once
stop() is true (SIGINT/SIGTERM), so what it computed can be kept."""


def _python(law: Law, scenario, stop: Callable[[], bool]) -> Iterator[Samples]:
    return rk4(law, scenario.n_steps, scenario.step, scenario.output_every, stop=stop)


def _fmu(kind: str) -> Backend:
    def backend(law: Law, scenario, stop: Callable[[], bool]) -> Iterator[Samples]:
        from .fmu.products import cached_fmu
        from .fmu.simulate import fmu_samples
        return fmu_samples(law, scenario, kind, cached_fmu(law, kind), stop=stop)
    return backend


def _cosim(law: Law, scenario, stop: Callable[[], bool]) -> Iterator[Samples]:
    from .cosim import cosim_samples
    return cosim_samples(law, scenario, scenario.output_interval, stop=stop)


BACKENDS: dict[str, Backend] = {
    "python": _python,
    "fmu-cs": _fmu("cs"),
    "fmu-me": _fmu("me"),
    "fmu-cosim": _cosim,
}
"""Every backend by the name files and the command line use. fmu-cosim: the controller FMU and
the plant FMU co-simulated with a communication step of the scenario's output_interval."""


def _never() -> bool:
    return False


def samples_for(scenario, backend: str, stop: Callable[[], bool] = _never) -> tuple[Law, Iterator[Samples]]:
    """The law of the scenario and the sample blocks of its run on `backend`."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    law = law_of(scenario)
    return law, BACKENDS[backend](law, scenario, stop)


CONSTRAINTS_BY_DEFAULT = 4096
"""Candidate rows up to which a run records its constraints group unless told (SPEC 5)."""


def run_scenario(scenario, out: Path, backend: str = "python", force: bool = False,
                 progress: bool = False, constraints: bool | None = None) -> Path:
    """Simulate `scenario` with `backend` and write the result file `out` (SPEC 5).

    `progress` reports simulated time on stderr (gplc_sym.progress; the command line turns it on). On
    SIGINT or SIGTERM the samples so far are kept in RUN.partial.h5 and Interrupted is raised.
    `constraints`: record the constraints group (True), omit it (False), or record it while the
    law has at most CONSTRAINTS_BY_DEFAULT candidate rows (None).
    """
    stop = Stop()
    with stop_requests(stop):  # from the start: a stop while the file is being created is kept too
        law, blocks = samples_for(scenario, backend, stop.requested)
        writer = RunWriter(out, formulation=law.formulation, backend=backend, scenario=scenario.source,
                           parameters=law.parameters, layout=law.layout,
                           constraint_names=law.names if _records_rows(law, constraints) else None,
                           row_units=law.row_units, obstacles=law.obstacles, force=force, version=__version__)
        reached = None
        try:
            with reporter(scenario.duration, f"{scenario.name} ({backend})", "s", enabled=progress) as bar:
                for block in blocks:
                    writer.append(block)
                    reached = float(block.time[-1])
                    bar.set(reached)
                    stop.check()
                stop.check()  # a backend that ended early was asked to
        except (Interrupted, KeyboardInterrupt) as exc:
            if reached is None:
                writer.discard()
                where = "no sample was computed, nothing was written"
            else:
                kept = writer.keep_partial()
                where = (f"the samples up to t = {reached:.6g} s are kept in {kept}" if kept
                         else "the partial file could not be written")
            raise Interrupted(f"{exc or 'interrupted by SIGINT'}; {where}") from None
        except BaseException:
            writer.discard()
            raise
        return writer.close()


def _records_rows(law: Law, constraints: bool | None) -> bool:
    return len(law.names) <= CONSTRAINTS_BY_DEFAULT if constraints is None else constraints


class Stop:
    """A SIGINT/SIGTERM, recorded by the handler and acted on where the run chooses.

    The handler never raises: an exception raised from a signal handler lands wherever the
    main thread is, and inside a CasADi call it is swallowed, so the stop would be lost.
    """

    def __init__(self) -> None:
        self.reason: Interrupted | None = None

    def handler(self, signum, frame) -> None:
        self.reason = Interrupted(f"stopped by {signal.Signals(signum).name}")

    def requested(self) -> bool:
        return self.reason is not None

    def check(self) -> None:
        if self.reason is not None:
            raise self.reason


@contextmanager
def stop_requests(stop: Stop):
    """Let SIGINT and SIGTERM request `stop` while a run goes on (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {s: signal.signal(s, stop.handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)

