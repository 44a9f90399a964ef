"""The `gplc` command line (SPEC 6). Exit status: 0 success, 2 bad input, 1 anything else.

Bad input (a scenario, an option, a path the user gave) is found before any output is
written and told on stderr in one line, ``gplc COMMAND: error: WHERE: WHAT``, without a
traceback. Anything else is our failure: ``gplc COMMAND: failed: ...``, exit 1, and the
traceback only with ``GPLC_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
import warnings
from pathlib import Path

from . import __version__
from .analysis import SelectionInputError, select
from .results import Interrupted
from .run import BACKENDS
from .scenario import ScenarioError, SystemScenario, formulation_name, load_scenario, output_file_name

BAD_INPUT, FAILURE = 2, 1
PAPER_BACKENDS = ("python", "fmu-cs")
"""The backends `gplc paper` runs its cases on (its sweep reuses one extracted FMU or RK4)."""
FIGURE_SUFFIXES = (".png", ".svg", ".pdf", ".gif")
"""What `gplc plot --out` writes: a figure by matplotlib, or (.gif) an animation of one run."""
ANALYZE_OPTIONS = {"zeta": "--zeta", "speed": "--speed", "buffer": "--buffer", "min_distance": "--min-distance"}
"""select()'s parameter names and the options that give them, to name the culprit of bad input."""


class BadInput(Exception):
    """Raised for anything the user gave that cannot be used; becomes exit status 2.

    ``prog`` is the prefix of the message: argparse's errors carry their subcommand's own.
    """

    def __init__(self, message: str, prog: str | None = None):
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own usage errors are bad input too
        self.print_usage(sys.stderr)
        raise BadInput(message, prog=self.prog)


def _formulation(value: str) -> str:
    try:
        return formulation_name(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None
    if not (x > 0 and math.isfinite(x)):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {value!r}")
    return x


def _non_negative(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None
    if not (x >= 0 and math.isfinite(x)):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {value!r}")
    return x


class _PaperDefaultBackend:
    """``gplc_sym.paper.DEFAULT_BACKEND``, imported only when `gplc paper` shows or uses it, so
    that every other command (and its --help) works without importing the reproduction."""

    def __str__(self) -> str:
        from .paper import DEFAULT_BACKEND
        return DEFAULT_BACKEND


def _describe(scenario) -> str:
    """What a summary line says about the scenario's size."""
    if isinstance(scenario, SystemScenario):
        return f"System {scenario.system.name} with {scenario.n} coordinates"
    return f"{scenario.n_agents} agents"


def _writable(out: Path, force: bool, what: str) -> None:
    """Refuse, as bad input, an output the command may not write: before any work is done."""
    if out.is_dir():
        raise BadInput(f"{out}: is a folder; give a file name for the {what}")
    if out.exists():
        if not out.is_file():
            raise BadInput(f"{out}: exists and is not a regular file; give a file name for the {what}")
        if not force:
            raise BadInput(f"{out}: exists; pass --force to replace it")
    parent = out.parent
    while not parent.exists() and parent != parent.parent:  # the nearest existing ancestor must be a folder
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise BadInput(f"{out}: {parent} is not a folder")


def cmd_simulate(args) -> int:
    from .laws import stiffness_warnings
    from .results import read_run
    from .run import run_scenario
    scenario = load_scenario(args.scenario, args.formulation, args.set or ())
    out = Path(args.out) if args.out else Path(output_file_name(scenario.name, scenario.formulation, args.backend))
    _writable(out, args.force, "result")
    for message in stiffness_warnings(scenario):
        _warn(message)
    start = time.perf_counter()
    run_scenario(scenario, out, args.backend, force=args.force, progress=True, constraints=args.constraints)
    print(f"{out}: {scenario.name}, {scenario.formulation}, {_describe(scenario)}, "
          f"{scenario.n_steps} steps, backend {args.backend}, {time.perf_counter() - start:.2f} s")
    regularized = read_run(out).regularized
    if regularized is not None and regularized.any():
        _warn(f"{out}: the law regularized in {int(regularized.sum())} of {regularized.size} samples "
              "(dependent or conflicting active rows: the step is the least-squares compromise; "
              "see the dataset `regularized`)")
    return 0


def cmd_metrics(args) -> int:
    from .metrics import format_metrics, metrics_of
    run = _read_run(args.run)
    try:
        measured = metrics_of(run, source=args.run)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    print(json.dumps(measured) if args.json else format_metrics(measured))
    return 0


def _warn(message: str) -> None:
    print(f"gplc: warning: {message}", file=sys.stderr)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Library warnings (an incomplete run file ...) as one plain line, like every message."""
    _warn(str(message))


def cmd_build(args) -> int:
    from .fmu.products import build_for_scenario
    scenario = load_scenario(args.scenario, args.formulation, args.set or ())
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise BadInput(f"{out_dir}: --out must be a folder, and this is a file")
    start = time.perf_counter()
    path = build_for_scenario(scenario, args.kind, out_dir, force=args.force)
    print(f"{path}: {args.kind} FMU of {scenario.name} ({scenario.formulation}, {_describe(scenario)}), "
          f"built in {time.perf_counter() - start:.2f} s")
    return 0


def cmd_analyze(args) -> int:
    try:
        sel = select(args.formulation, args.zeta, args.speed, args.buffer, args.min_distance)
    except SelectionInputError as exc:
        given = [f"{ANALYZE_OPTIONS[name]} {getattr(args, name)!r}" for name in exc.inputs
                 if getattr(args, name) is not None]
        raise BadInput(f"{', '.join(given) or '--min-distance'}: {exc}") from None
    if args.json:
        print(json.dumps(sel.as_dict()))
    else:
        print(f"formulation   {sel.formulation}\nzeta          {sel.zeta:g}\n"
              f"speed V       {sel.speed:g} m/s (closing speed {2 * sel.speed:g} m/s)\n"
              f"buffer r      {sel.buffer:g} m (d = {2 * sel.buffer:g} m)\n"
              f"F(zeta)       {sel.overshoot_factor:.7g}\n"
              f"omega_crit    {sel.omega_crit:.7g} rad/s  (minimum distance 0)\n"
              f"omega_min     {sel.omega_min:.7g} rad/s  (minimum distance {sel.min_distance:g} m)")
    return 0


def cmd_paper(args) -> int:
    from .paper import reproduce
    try:
        reproduce(Path(args.out), quick=args.quick, backend=str(args.backend), force=args.force)
    except FileNotFoundError as exc:
        raise BadInput(str(exc)) from None
    return 0


def cmd_sweep(args) -> int:
    from .sweep import load_sweep, sweep_command
    if args.workers is not None and args.workers < 1:
        raise BadInput(f"--workers {args.workers}: expected a number of worker processes >= 1")
    if args.workers is not None and args.scheduler is not None:
        raise BadInput(f"--workers {args.workers}: the cluster at --scheduler {args.scheduler} has its own "
                       f"workers; give one of the two")
    sweep = load_sweep(args.sweep)  # every combination checked: bad input before any run
    out = Path(args.out) if args.out else Path(Path(args.sweep).stem)
    stats = sweep_command(sweep, out, args.scheduler, args.workers)  # DIR checked before the cluster starts
    print(stats.line())
    if stats.failed:
        _warn(f"{stats.failed} of {stats.executed} runs failed; {stats.summary} has each one's status and message")
    return 0


def cmd_plot(args) -> int:
    out = Path(args.out)
    suffix = out.suffix.lower()
    if args.out.endswith(("/", os.sep)) or out.is_dir():
        raise BadInput(f"--out {args.out}: is a folder; give a figure file ({', '.join(FIGURE_SUFFIXES)})")
    if suffix not in FIGURE_SUFFIXES:
        raise BadInput(f"--out {args.out}: unknown figure type {out.suffix or '(no suffix)'!r}; "
                       f"expected one of {', '.join(FIGURE_SUFFIXES)}")
    if suffix == ".gif" and len(args.runs) != 1:
        raise BadInput(f"--out {args.out}: an animation shows one run; give one RUN.h5, got {len(args.runs)}")
    _writable(out, args.force, "figure")
    runs = [_read_run(path) for path in args.runs]
    for path, run in zip(args.runs, runs):
        if len(run.time) == 0:
            raise BadInput(f"{path}: the run has no samples to plot")
    if len({run.layout.is_agents for run in runs}) > 1:
        systems = [path for path, run in zip(args.runs, runs) if not run.layout.is_agents]
        raise BadInput(f"{', '.join(systems)}: a System run (SPEC 8) cannot share a figure with agent runs; "
                       f"plot them separately")
    from . import plots
    if suffix == ".gif":  # agents in the plane, or a System's coordinates with a moving time cursor
        frames, fps = plots.gif_timing(runs[0])
        draw = lambda temporary: plots.animate_run(runs[0], Path(args.runs[0]).name, temporary, frames, fps)
    else:
        draw = lambda temporary: plots.runs_figure(runs, temporary)
    _replace_when_done(out, draw)
    print(out)
    return 0


def _read_run(path: str):
    from .results import read_run
    try:
        return read_run(path)
    except FileNotFoundError:
        raise BadInput(f"{path}: no such file") from None
    except ValueError as exc:  # read_run's message already names the file
        raise BadInput(str(exc)) from None
    except OSError as exc:  # h5py: not an HDF5 file, a folder, unreadable
        raise BadInput(f"{path}: not a readable run file (HDF5): {exc}") from None


def _replace_when_done(out: Path, write) -> None:
    """Write through a temporary file beside ``out``, renamed into place only once complete, so
    a failed or interrupted plot never leaves half a figure or destroys the previous one."""
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.stem}.{os.getpid()}.tmp{out.suffix.lower()}")
    try:
        write(temporary)
        os.replace(temporary, out)
    finally:
        temporary.unlink(missing_ok=True)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gplc", description="Constraint-defined control of multi-agent robots (GPLC).")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="simulate a scenario into an HDF5 result file")
    s.add_argument("scenario", help="scenario file (TOML)")
    s.add_argument("--formulation", type=_formulation, help="override the scenario's formulation (name or 1-4)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    s.add_argument("--backend", choices=list(BACKENDS), default="python", help="default: %(default)s")
    s.add_argument("--out", help="result file (default: NAME_FORMULATION_BACKEND.h5)")
    s.add_argument("--force", action="store_true", help="replace an existing result file")
    rows = s.add_mutually_exclusive_group()
    rows.add_argument("--constraints", dest="constraints", action="store_true", default=None,
                      help="record every candidate row's value, multiplier and activity "
                           "(default: only while there are at most 4096 rows)")
    rows.add_argument("--no-constraints", dest="constraints", action="store_false",
                      help="omit the constraints group")
    s.set_defaults(func=cmd_simulate)

    b = sub.add_parser("build", help="build an FMU (FMI 2.0) of a scenario's control law")
    b.add_argument("scenario", help="scenario file (TOML); its values become the FMU's defaults")
    b.add_argument("--formulation", type=_formulation, help="override the scenario's formulation (name or 1-4)")
    b.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    b.add_argument("--kind", choices=("cs", "me", "controller", "plant"), default="cs",
                   help="cs: closed loop for co-simulation (default); me: model exchange; "
                        "controller: the law alone; plant: double-integrator agents with force inputs")
    b.add_argument("--out", default=".", help="output folder (default: current folder)")
    b.add_argument("--force", action="store_true", help="replace an existing FMU")
    b.set_defaults(func=cmd_build)

    a = sub.add_parser("analyze", help="analytic omega_crit and omega_min for a head-on pair (eq. 24-26)")
    a.add_argument("--formulation", type=_formulation, required=True,
                   help="formulation, a name or 1-4 (required, no default)")
    a.add_argument("--zeta", type=_positive, required=True, help="damping ratio zeta > 0 (required, no default)")
    a.add_argument("--speed", type=_positive, default=10.0,
                   help="per-robot speed V [m/s], closing speed 2V (default: %(default)s, the paper's)")
    a.add_argument("--buffer", type=_positive, default=6.0,
                   help="buffer r [m], d = 2r (default: %(default)s, the paper's)")
    a.add_argument("--min-distance", type=_non_negative, default=None,
                   help="minimum distance D [m] the pair may come to, below 2r (default: the buffer r)")
    a.add_argument("--json", action="store_true", help="print one JSON object (default: text)")
    a.set_defaults(func=cmd_analyze)

    r = sub.add_parser("paper", help="reproduce Section 4 of the paper: runs, figures, GIFs, parameter map, report")
    r.add_argument("--out", default="results/paper", help="output folder (default: %(default)s)")
    r.add_argument("--quick", action="store_true", help="small parameter map and short GIFs (for tests)")
    r.add_argument("--backend", choices=PAPER_BACKENDS, default=_PaperDefaultBackend(),
                   help="simulation backend (default: %(default)s)")
    r.add_argument("--force", action="store_true", help="replace the files of an earlier reproduction")
    r.set_defaults(func=cmd_paper)

    m = sub.add_parser("metrics", help="measures of an agent run: distances, collisions, arrivals, makespan")
    m.add_argument("run", metavar="RUN.h5", help="result file (HDF5)")
    m.add_argument("--json", action="store_true", help="print one JSON object (default: text)")
    m.set_defaults(func=cmd_metrics)

    w = sub.add_parser("sweep", help="run every combination of a sweep file on a Dask cluster into DIR/summary.h5")
    w.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (TOML): scenario, backend, keep_runs, [grid], [random]")
    w.add_argument("--out", metavar="DIR", help="output folder (default: the sweep file's name, in the current folder)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster)")
    w.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: the cores)")
    w.set_defaults(func=cmd_sweep)

    g = sub.add_parser("plot", help="plot trajectories, energy and control forces of run files, or animate one")
    g.add_argument("runs", nargs="+", metavar="RUN.h5", help="result files (HDF5)")
    g.add_argument("--out", required=True, metavar="FIGURE",
                   help="file to write: .png, .svg or .pdf (a figure of every run) or .gif (an animation of one run)")
    g.add_argument("--force", action="store_true", help="replace an existing figure")
    g.set_defaults(func=cmd_plot)
    return p


def main(argv: list[str] | None = None) -> int:
    prog = "gplc"
    warnings.showwarning = _show_warning
    try:
        try:
            args = parser().parse_args(argv)
        except SystemExit as exc:  # --help and --version print and stop: a success
            return exc.code if isinstance(exc.code, int) else 0
        prog = f"gplc {args.command}"
        return args.func(args)
    except (BadInput, ScenarioError, FileExistsError) as exc:  # FileExistsError: ours, on user files
        print(f"{getattr(exc, 'prog', None) or prog}: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    except Interrupted as exc:  # SIGINT/SIGTERM during a run: its message says where the samples went
        print(f"{prog}: interrupted: {exc}", file=sys.stderr)
        return FAILURE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return FAILURE
    except Exception as exc:  # anything else is our failure, not the user's
        if os.environ.get("GPLC_DEBUG") == "1":
            traceback.print_exc()
        print(f"{prog}: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        if getattr(exc, "library_broken", False):  # HDF5 would crash at shutdown: end here
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(FAILURE)
        return FAILURE


if __name__ == "__main__":
    sys.exit(main())
