"""Progress of long work (FMU builds, runs, sweeps) on stderr: one reporter for the whole product.

Long work must say how far it is, but what is right depends on where stderr goes:

- **a terminal**: a tqdm bar, redrawn in place, removed when the work ends (the command's
  own summary line is what stays on screen);
- **anything else** (a log file, CI, a pipe, a test's captured stderr): no control characters
  at all (no ``\\r``, no ANSI escapes), only plain lines: one when the work starts, then at most
  one every ``interval`` seconds (default :data:`INTERVAL`) while it advances, saying what, how
  far and the ETA, and one when it ends (``done``, or ``stopped`` if an exception left the
  ``with`` block). A log then reads like this::

      headon (fmu-cs): started, 0/4 s
      headon (fmu-cs): 1.25/4 s (31%), 5.0 s elapsed, ETA 11 s
      headon (fmu-cs): done, 4/4 s in 15.8 s

The API is one function, :func:`progress`, returning a context manager::

    from gplc_sym.progress import progress

    # known amount of work, told as an absolute position (here: simulated time)
    with progress(scenario.duration, f"{scenario.name} ({backend})", "s") as p:
        for block in blocks:
            write(block)
            p.set(block.time[-1])

    # known amount of work, told as increments (here: runs of a sweep)
    with progress(len(cases), "sweep", "runs") as p:
        for result in results:
            p.update()          # one more; p.update(k) for k more

    # indeterminate phase: total None; a start and an end line (a terminal shows the time)
    with progress(None, "building FMU gplc_norm-centralized_n2_cs"):
        build()

``enabled=False`` makes every call a no-op, so callers never need an ``if`` around their
loop (``run_scenario(..., progress=False)`` passes it through). Reports are cheap: ``update``
and ``set`` only compare a clock reading when no line is due, so calling them for every block
is fine. Not thread-safe: report from the thread that does the work.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import TextIO

from tqdm import tqdm

INTERVAL = 5.0
"""Seconds between two plain progress lines: often enough to see work move, rare enough for logs."""

Number = int | float


def progress(total: Number | None, desc: str, unit: str = "", *, enabled: bool = True,
             stream: TextIO | None = None, interval: float = INTERVAL,
             clock: Callable[[], float] = time.monotonic) -> Progress:
    """A progress reporter for ``total`` units of work (None: indeterminate) called ``desc``.

    ``stream`` defaults to ``sys.stderr`` at the time of the call; a terminal gets a bar,
    anything else plain lines. ``clock`` is for tests (any monotonic seconds counter).
    """
    if not enabled:
        return Progress()
    out = sys.stderr if stream is None else stream
    if _is_terminal(out):
        return _Bar(total, desc, unit, out)
    return _Lines(total, desc, unit, out, interval, clock)


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Progress:
    """The reporter interface; this base class reports nothing (``enabled=False``)."""

    def update(self, n: Number = 1) -> None:
        """``n`` more units of work are done."""

    def set(self, done: Number) -> None:
        """``done`` units of work are done in all (an absolute position, e.g. simulated time)."""

    def close(self, failed: bool = False) -> None:
        """The work ended (``failed``: by an exception); a second call does nothing."""

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close(failed=kind is not None)


class _Bar(Progress):
    """A terminal: tqdm's bar on the stream, cleared when the work ends."""

    def __init__(self, total: Number | None, desc: str, unit: str, stream: TextIO):
        if total is None:
            layout = "{desc}: {n:.6g} {unit} [{elapsed}]" if unit else "{desc} ... [{elapsed}]"
        else:
            layout = "{desc}: {percentage:3.0f}%|{bar}| {n:.6g}/{total:.6g} {unit} [{elapsed}<{remaining}]"
        self._bar = tqdm(total=total, desc=desc, unit=unit, file=stream, leave=False, dynamic_ncols=True,
                         bar_format=layout)
        self._closed = False

    def update(self, n: Number = 1) -> None:
        self._bar.update(n)

    def set(self, done: Number) -> None:
        self._bar.update(done - self._bar.n)

    def close(self, failed: bool = False) -> None:
        if not self._closed:
            self._closed = True
            self._bar.close()


class _Lines(Progress):
    """Not a terminal: a plain line at the start, every ``interval`` seconds, and at the end."""

    def __init__(self, total: Number | None, desc: str, unit: str, stream: TextIO, interval: float,
                 clock: Callable[[], float]):
        self.total, self.desc, self.unit = total, desc, unit
        self.stream, self.interval, self.clock = stream, interval, clock
        self.done: Number = 0
        self.start = self.last = clock()
        self._closed = False
        self._say(f"started, {self._amount()}" if total is not None else "started")

    def update(self, n: Number = 1) -> None:
        self.set(self.done + n)

    def set(self, done: Number) -> None:
        self.done = done
        now = self.clock()
        if now - self.last >= self.interval:
            self.last = now
            self._say(self._status(now - self.start))

    def close(self, failed: bool = False) -> None:
        if self._closed:
            return
        self._closed = True
        elapsed = _duration(self.clock() - self.start)
        if self.total is None and not self.done:
            self._say(f"stopped after {elapsed}" if failed else f"done in {elapsed}")
        else:
            self._say(f"stopped at {self._amount()} after {elapsed}" if failed else f"done, {self._amount()} in {elapsed}")

    def _status(self, elapsed: float) -> str:
        """How far, how long so far and, with a total, the percentage and the time still to go."""
        if self.total is None or self.total <= 0:
            return f"{self._amount()}, {_duration(elapsed)} elapsed"
        fraction = min(max(self.done / self.total, 0.0), 1.0)
        eta = _duration(elapsed * (1 - fraction) / fraction) if fraction > 0 else "unknown"
        return f"{self._amount()} ({100 * fraction:.0f}%), {_duration(elapsed)} elapsed, ETA {eta}"

    def _amount(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.total is None:
            return f"{_number(self.done)}{unit}"
        return f"{_number(self.done)}/{_number(self.total)}{unit}"

    def _say(self, text: str) -> None:
        self.stream.write(f"{self.desc}: {text}\n")
        self.stream.flush()


def _number(x: Number) -> str:
    """Counts as integers, amounts such as simulated time with 4 significant digits."""
    return str(int(x)) if float(x).is_integer() else f"{x:.4g}"


def _duration(seconds: float) -> str:
    """``3.2 s``, ``42 s``, ``2 min 05 s``, ``1 h 02 min``: readable at a glance in a log."""
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"
